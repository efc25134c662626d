"""Self-checks: notebook 05."""

from __future__ import annotations

import math

import numpy as np

from ...grasp import Grasp
from .selfcheck import Case, Exercise, Mistake, Verdict, check

#: The two rectangles of notebook 05's IoU exercise: 60 x 30 px boxes, the second 20 px to the right.
IOU_EXERCISE = (Grasp(100, 100, 0.0, 60, 30).to_rectangle(), Grasp(120, 100, 0.0, 60, 30).to_rectangle())

IOU = Exercise(
    hint="both boxes are 60 x 30 px; they overlap on 40 x 30 px. IoU = overlap / (area A + area B - overlap).",
    success="1200 / (1800 + 1800 - 1200) = 0.5.",
    cases=(Case((), 0.5),),
    refused="expected a number, got {got!r}. {hint}",
    right=lambda v, e, a: abs(v - e) < 0.01,
    mistakes=(
        Mistake(
            lambda v, e, a: abs(v - 2 / 3) < 0.01,
            "1200 / 1800 divides by one box's area; the union is both areas minus the overlap.",
        ),
        Mistake(
            lambda v, e, a: abs(v - 1 / 3) < 0.01,
            "1200 / 3600 counts the overlap twice in the denominator: subtract it once.",
        ),
        Mistake(lambda v, e, a: abs(v - 50) < 1, "give the IoU as a fraction (0 to 1), not a percentage."),
    ),
    otherwise="{value:.3f} is not it. {hint}",
    function=False,
)


def check_iou(answer) -> Verdict:
    """Notebook 05: the Jaccard index of the two rectangles in :data:`IOU_EXERCISE`, worked out by hand."""
    return check(answer, IOU)


def _box(x: float, angle_deg: float = 0.0):
    """A 60 x 30 px rectangle centred at (x, 100)."""
    return Grasp(x, 100, math.radians(angle_deg), 60, 30).to_rectangle()


def _metric_cases():
    """``(name, (pred, truths, jaccard, angle_tol_deg), expected)``: the rectangle metric's edge cases."""
    box = _box
    return [
        ("a perfect match", (box(100), [box(100)], 0.25, 30.0), True),
        ("an IoU of exactly 0.25 (it must be strictly greater)", (box(136), [box(100)], 0.25, 30.0), False),
        ("a 40 deg angle error with a 30 deg tolerance", (box(100, 40), [box(100)], 0.25, 30.0), False),
        (
            "prediction at 89 deg, ground truth at -89 deg (2 deg apart modulo 180)",
            (box(100, 89), [box(100, -89)], 0.25, 30.0),
            True,
        ),
        (
            (
                "one ground truth overlapping but turned 60 deg, another aligned but far away: no single ground "
                "truth passes both tests"
            ),
            (box(100), [box(100, 60), box(200)], 0.25, 30.0),
            False,
        ),
        ("the second of two ground truths matching", (box(100), [box(300), box(105)], 0.25, 30.0), True),
        ("no ground truth at all", (box(100), [], 0.25, 30.0), False),
        ("a stricter Jaccard threshold of 0.6 with IoU 0.5", (box(120), [box(100)], 0.6, 30.0), False),
    ]


IS_CORRECT = Exercise(
    hint=(
        "for each ground truth compute iou(pred, gt) and the angle difference modulo pi "
        "(agn_lite.metrics.angle_difference, in radians); the image is correct if ONE ground truth has "
        "IoU > jaccard AND angle difference <= the tolerance."
    ),
    success="your metric agrees with agn_lite.metrics.is_correct on every edge case.",
    cases=tuple(Case(args, expected, name) for name, args, expected in _metric_cases()),
    read=lambda got, e: bool(got) if isinstance(got, (bool, np.bool_)) else None,
    refused="return True or False, got {type}.",
    right=lambda v, e, a: v == e,
    otherwise="for {name} the answer is {expected}, yours is {value}.",
)


def check_is_correct(answer) -> Verdict:
    """Notebook 05: ``answer(pred, truths, jaccard, angle_tol_deg)`` implements the rectangle metric (a bool)."""
    return check(answer, IS_CORRECT)
