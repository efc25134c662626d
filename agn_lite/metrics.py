"""The rectangle metric and the point metric (notebook 05).

A predicted grasp is correct when one ground-truth rectangle passes both tests: angle
difference modulo pi at most 30 deg (89 and -89 deg are 2 deg apart; GG-CNN once forgot
the modulo and reported 0%), and Jaccard index (IoU, exact polygon geometry with shapely)
**strictly** above the threshold, 0.25: an IoU of exactly 0.25 fails.
"""

from __future__ import annotations

import math

import numpy as np

from .checks import between
from .errors import InputError
from .grasp import as_rectangle, wrap_angle
from .paper import JACCARDS

ANGLE_TOLERANCE_DEG = 30.0  # the rectangle metric's angle test


def jaccard_key(jaccard: float) -> str:
    """A threshold's key in results: ``"0.25"``, ``"0.30"`` (two decimals, as Table I), more digits if needed.

    ``"0.251"``, not "0.25": two decimals alone merged 0.251 and 0.254 into one key.
    """
    short = f"{jaccard:.2f}"
    return short if float(short) == jaccard else repr(float(jaccard))


#: The key of the threshold every table leads with: ``"0.25"``.
STANDARD_KEY = jaccard_key(JACCARDS[0])


def jaccard_thresholds(jaccards, name: str = "jaccards") -> list[float]:
    """``jaccards`` as a list of floats, each strictly between 0 and 1 and none given twice."""
    values = [between(j, name, 0, 1) for j in jaccards]
    if not values:
        raise InputError(f"{name}: expected at least one threshold, got none")
    for i, j in enumerate(values):
        if j in values[:i]:
            raise InputError(f"{name}: {jaccard_key(j)} is given twice: expected each threshold once")
    return values


def _as_list(pred) -> list:
    """Predictions as a list: ``None`` (no grasp found) is an empty one."""
    if pred is None:
        return []
    return list(pred) if isinstance(pred, (list, tuple)) else [pred]


def iou(a, b) -> float:
    """Jaccard index (intersection over union) of two rectangles or grasps; 0 if either has no area."""
    a, b = as_rectangle(a), as_rectangle(b)
    if a.area == 0 or b.area == 0:
        return 0.0
    pa, pb = a.polygon(), b.polygon()
    return float(pa.intersection(pb).area / pa.union(pb).area)


def angle_difference(a: float, b: float) -> float:
    """The smallest difference between two grasp angles (radians), modulo pi, in [0, pi/2]."""
    return float(abs(wrap_angle(a - b)))


def angle_error(pred, ground_truths) -> float:
    """Angle difference (degrees, modulo 180: 0 to 90) of a grasp to the ground truth whose centre is nearest its own.

    Where a miss was in the right place, this says whether it was turned the wrong way.
    """
    pred = as_rectangle(pred)
    nearest = min(ground_truths, key=lambda gt: float(np.hypot(*(gt.center - pred.center))))
    return math.degrees(angle_difference(pred.angle, nearest.angle))


def match_table(pred, ground_truths) -> tuple[np.ndarray, np.ndarray]:
    """IoU and angle difference (degrees) of one predicted grasp against every ground truth."""
    pred = as_rectangle(pred)
    ious = np.array([iou(pred, gt) for gt in ground_truths], dtype=float)
    angles = np.array([math.degrees(angle_difference(pred.angle, gt.angle)) for gt in ground_truths])
    return ious, angles


def best_iou(pred, ground_truths, angle_tol_deg: float = ANGLE_TOLERANCE_DEG) -> float:
    """The highest IoU of a (prediction, ground truth) pair that passes the angle test; 0 if none.

    The metric in one number: correct at threshold J exactly when ``best_iou > J``.
    ``pred`` may be one grasp or a top-k list.
    """
    best = 0.0
    for p in _as_list(pred):
        ious, angles = match_table(p, ground_truths)
        best = max(best, float(np.max(ious, initial=0.0, where=angles <= angle_tol_deg)))
    return best


def is_correct(pred, ground_truths, jaccard: float = JACCARDS[0], angle_tol_deg: float = ANGLE_TOLERANCE_DEG) -> bool:
    """The rectangle metric for one image; ``pred`` a grasp or a top-k list (correct if any is).

    No prediction, or no ground truth, is incorrect.
    """
    return best_iou(pred, ground_truths, angle_tol_deg) > jaccard


def point_correct(pred, ground_truths, max_distance: float = 20.0) -> bool:
    """The older point metric: a predicted centre within ``max_distance`` px of a ground-truth centre.

    It ignores angle and width, which is why the field moved to the rectangle metric.
    """
    return any(
        np.hypot(*(as_rectangle(p).center - gt.center)) <= max_distance for p in _as_list(pred) for gt in ground_truths
    )
