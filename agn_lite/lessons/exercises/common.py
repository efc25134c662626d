"""Self-checks: shared helpers."""

from __future__ import annotations

import math

from ...grasp import wrap_angle


def _turn_deg(radians) -> float:
    """How far apart two grasp angles are, modulo 180 deg, for an angle difference in radians."""
    return abs(math.degrees(float(wrap_angle(radians))))
