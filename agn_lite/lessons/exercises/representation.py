"""Self-checks: notebook 01."""

from __future__ import annotations

import math

import numpy as np

from ...camera import intrinsics, pixel_to_camera
from ...grasp import Grasp, wrap_angle
from .common import _turn_deg
from .selfcheck import Case, Exercise, Mistake, Verdict, check


def _corners(angle: float, shift: int = 0) -> np.ndarray:
    """A 60 x 25 px rectangle at ``angle``; ``shift`` 2 lists it from p2 (p0 -> p1 then points the other way)."""
    return np.roll(Grasp(320, 240, angle, 60, 25).to_rectangle().corners, shift, axis=0)


ANGLE_FROM_CORNERS = Exercise(
    hint=(
        "the angle of the edge p0 -> p1 (the opening) is atan2(-dy, dx): the minus because image y "
        "points down; wrap it into [-pi/2, pi/2) with agn_lite.grasp.wrap_angle."
    ),
    success="the angle of p0 -> p1, counter-clockwise on screen.",
    cases=tuple(
        Case((_corners(a, shift),), float(wrap_angle(a)))
        for shift, degrees in ((0, (0.0, 25.0, -40.0, 65.0, 89.0, -89.0)), (2, (30.0, -70.0)))
        for a in np.radians(degrees)
    ),
    refused="expected one number (radians), got {type}. {hint}",
    right=lambda v, e, a: _turn_deg(v - e) < 0.5 and -90 <= math.degrees(v) < 90,
    mistakes=(
        Mistake(
            lambda v, e, a: _turn_deg(v - e) < 0.5,
            "{deg:.1f} deg is the right grasp, but angles are kept in [-90, 90) deg (theta and theta + pi are one "
            "grasp): wrap it with agn_lite.grasp.wrap_angle.",
        ),
        Mistake(
            lambda v, e, a: abs(float(wrap_angle(math.radians(v) - e))) < 1e-3,
            "you returned degrees; the kit works in radians (use math.atan2, not math.degrees).",
        ),
        Mistake(
            lambda v, e, a: _turn_deg(v + e) < 0.5,
            "for a grasp at {true:.0f} deg you got {deg:.0f} deg: the sign is flipped. Image y points down, so "
            "counter-clockwise on screen is atan2(-dy, dx).",
        ),
        Mistake(
            lambda v, e, a: abs(_turn_deg(v - e) - 90) < 0.5,
            "for a grasp at {true:.0f} deg you got {deg:.0f} deg, 90 deg off: you measured the jaw (p1 -> p2). "
            "The opening direction is the edge p0 -> p1.",
        ),
    ),
    otherwise="for a grasp at {true:.0f} deg you got {deg:.1f} deg. {hint}",
    fields=lambda v, e, a: {"deg": math.degrees(v), "true": math.degrees(e)},
)


def check_angle_from_corners(answer) -> Verdict:
    """Notebook 01: ``answer(corners)`` returns a rectangle's grasp angle (radians) from its (4, 2) corners."""
    return check(answer, ANGLE_FROM_CORNERS)


_K = intrinsics(600.0, 520.0, 310.0, 250.0)


def _xy(v, *xy) -> bool:
    return np.allclose(v[:2], xy, atol=1e-6)


PIXEL_TO_CAMERA = Exercise(
    hint=(
        "X = (u - cx) * z / fx, Y = (v - cy) * z / fy, Z = z, with fx = K[0, 0], fy = K[1, 1], "
        "cx = K[0, 2], cy = K[1, 2]."
    ),
    success="that is the pinhole back-projection t_CI of Eq. 1.",
    cases=tuple(
        Case((u, v, z, _K), pixel_to_camera(u, v, z, _K))
        for u, v, z in ((400, 300, 1.0), (100, 420, 0.75), (310, 250, 1.2))
    ),
    refused="expected 3 numbers [X, Y, Z], got {got!r}. {hint}",
    right=lambda v, e, a: np.allclose(v, e, atol=1e-6),
    mistakes=(  # args (u, v, z, K); fx = K[0, 0], fy = K[1, 1], cx = K[0, 2], cy = K[1, 2]
        Mistake(
            lambda v, e, a: _xy(v * a[2], *e[:2]),
            "pixel ({u}, {v}) at {z} m: X and Y must be multiplied by the depth z. {hint}",
        ),
        Mistake(lambda v, e, a: _xy(v, e[1], e[0]), "X and Y are swapped: u is the column (x), v the row (y)."),
        Mistake(
            lambda v, e, a: _xy(v, (a[0] - a[3][0, 2]) * a[2] / a[3][1, 1], (a[1] - a[3][1, 2]) * a[2] / a[3][0, 0]),
            "fx and fy are swapped: X uses fx = K[0, 0], Y uses fy = K[1, 1].",
        ),
        Mistake(
            lambda v, e, a: _xy(v, a[0] * a[2] / a[3][0, 0], a[1] * a[2] / a[3][1, 1]),
            "measure u and v from the principal point: subtract cx and cy first.",
        ),
    ),
    otherwise="pixel ({u}, {v}) at {z} m should be {want}, got {have}.",
    fields=lambda v, e, a: dict(zip("uvz", a), want=np.round(e, 4).tolist(), have=np.round(v, 4).tolist()),
)


def check_pixel_to_camera(answer) -> Verdict:
    """Notebook 01: ``answer(u, v, depth, K)`` back-projects a pixel to ``[X, Y, Z]`` in metres."""
    return check(answer, PIXEL_TO_CAMERA)
