"""Self-checks: notebook 02."""

from __future__ import annotations

import numpy as np

from ...grasp import wrap_angle
from .selfcheck import Case, Exercise, Mistake, Verdict, check, first_wrong

# Both checkers try single numbers first (their mistakes are easiest to explain there),
# then whole maps: a function built on math.atan2 or min/max works on one number only.

_MAP_THETAS = np.radians([[0.0, 45.0, -60.0], [80.0, -80.0, 15.0]])


def _on_maps(use: str) -> dict:
    """The messages of the array case of the two checkers of notebook 02."""
    return {
        "refused": "given whole maps (arrays of shape {shape}), return an array of that shape, one value per "
        "pixel; got {type}. {hint}",
        "raised": "your function works on single numbers but raised {error_type} on numpy arrays ({error}). The "
        f"maps are whole arrays: use {use}.",
    }


ANGLE_DECODING = Exercise(
    hint="theta = 0.5 * atan2(sin 2theta, cos 2theta): use np.arctan2 (it keeps the quadrant), then halve.",
    success="atan2 sees both sin and cos, so every angle in [-90, 90) deg comes back.",
    cases=(
        *(
            Case((float(np.cos(2 * t)), float(np.sin(2 * t))), float(t))
            for t in np.radians([0.0, 30.0, 60.0, 89.0, -89.0, -45.0, -10.0])
        ),
        Case(
            (np.cos(2 * _MAP_THETAS), np.sin(2 * _MAP_THETAS)),
            _MAP_THETAS,
            **_on_maps("np.arctan2, which works elementwise (math.atan2 takes one number)"),
        ),
    ),
    refused="expected one number, got {type}. {hint}",
    right=lambda v, e, a: np.all(np.abs(v - e) < 1e-4),
    mistakes=(
        Mistake(
            lambda v, e, a: np.all((np.abs(v - 2 * e) < 1e-4) | (np.abs(wrap_angle(v / 2 - e)) < 1e-4)),
            "for theta = {true:.0f} deg you got {deg:.0f} deg: that is 2 theta. Halve it.",
        ),
        Mistake(
            lambda v, e, a: np.all(np.abs(wrap_angle(v - e)) < 1e-4),
            "for theta = {true:.0f} deg you got {deg:.0f} deg: right grasp, but keep it in [-90, 90) deg.",
        ),
    ),
    otherwise="for theta = {true:.0f} deg you got {deg:.1f} deg. {hint}",
    fields=lambda v, e, a: first_wrong(v, e, 1e-4, true=np.degrees(e), deg=np.degrees(v)),
)


def check_angle_decoding(answer) -> Verdict:
    """Notebook 02: ``answer(cos2, sin2)`` decodes theta (radians, [-pi/2, pi/2)), from numbers or whole maps."""
    return check(answer, ANGLE_DECODING)


_MAP_WIDTHS = np.array([[0.0, 30.0, 75.0], [150.0, 240.0, 12.0]])

WIDTH_ENCODING = Exercise(
    hint="divide the opening in pixels by agn_lite.maps.WIDTH_SCALE (150 px) and clip to [0, 1] (np.clip).",
    success="widths are learned as width / 150, in [0, 1].",
    cases=(
        *(Case((w,), min(max(w / 150.0, 0.0), 1.0)) for w in (0.0, 30.0, 75.0, 150.0, 240.0)),
        Case(
            (_MAP_WIDTHS,),
            np.clip(_MAP_WIDTHS / 150.0, 0.0, 1.0),
            **_on_maps("np.clip, which works elementwise (min, max and if compare one number)"),
        ),
    ),
    refused="expected one number, got {type}. {hint}",
    right=lambda v, e, a: np.all(np.abs(v - e) < 1e-6),
    mistakes=(
        Mistake(
            lambda v, e, a: np.all(np.abs(v - a[0] / 150.0) < 1e-6),
            "a {w:.0f} px opening gives {value:.2f}: clip the target to [0, 1] (the maps' range).",
        ),
    ),
    otherwise="a {w:.0f} px opening should give {expected:.3f}, got {value:.3f}. {hint}",
    fields=lambda v, e, a: first_wrong(v, e, 1e-6, w=a[0], value=v, expected=e),
)


def check_width_encoding(answer) -> Verdict:
    """Notebook 02: ``answer(width_px)`` returns ``width / 150`` clipped to [0, 1], for numbers or whole maps."""
    return check(answer, WIDTH_ENCODING)
