"""The rectangle metric and the point metric (notebook 05).

A predicted grasp is correct for an image when, for at least one ground-truth
rectangle of that image,

1. the angle difference, taken modulo pi, is at most ``angle_tol_deg`` (30 deg), and
2. the Jaccard index (IoU) of the two rectangles is **strictly** greater than
   ``jaccard`` (0.25): an IoU of exactly 0.25 fails.

Both tests must hold for the *same* ground-truth rectangle. The angle test uses the
difference modulo pi because a parallel gripper turned by pi is the same grasp:
89 deg and -89 deg are 2 deg apart (GG-CNN once forgot the modulo and reported 0%).
IoU is exact polygon geometry (shapely) by default; ``method="raster"`` counts pixels
as the reference codebases do, for comparability.
"""

from __future__ import annotations

import math

import numpy as np

from .checks import between
from .errors import InputError
from .grasp import as_rectangle, polygon_mask, wrap_angle
from .paper import JACCARDS

ANGLE_TOLERANCE_DEG = 30.0  # the rectangle metric's angle test


def jaccard_key(jaccard: float) -> str:
    """The text key of a threshold in results: ``"0.25"``, ``"0.30"`` (two decimals, as Table I), ``"0.251"``.

    More digits where two would change the value: keyed by ``f"{j:.2f}"`` alone, 0.251 and
    0.254 both became "0.25" (one result overwrote the other) and 0.004 printed as 0.00.
    """
    short = f"{jaccard:.2f}"
    return short if float(short) == jaccard else repr(float(jaccard))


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


def iou(a, b, method: str = "exact") -> float:
    """Jaccard index (intersection over union) of two rectangles or grasps.

    ``method="exact"``: polygon areas with shapely. ``method="raster"``: pixels whose
    centre lies inside each polygon, counted on a common integer grid, like the legacy
    evaluation code. A rectangle without area overlaps nothing: IoU 0 with either method.
    Introduced in notebook 05.
    """
    if method not in ("exact", "raster"):
        raise InputError(f"method must be 'exact' or 'raster', got {method!r}")
    a, b = as_rectangle(a), as_rectangle(b)
    if a.area == 0 or b.area == 0:  # the raster would count the pixels on a degenerate line
        return 0.0
    if method == "exact":
        pa, pb = a.polygon(), b.polygon()
        union = pa.union(pb).area
        return float(pa.intersection(pb).area / union) if union > 0 else 0.0
    corners = np.concatenate([a.corners, b.corners])
    origin = np.floor(corners.min(axis=0))
    shape = tuple((np.ceil(corners.max(axis=0) - origin) + 1).astype(int)[::-1])  # (rows, cols)
    ma, mb = polygon_mask(a.corners - origin, shape), polygon_mask(b.corners - origin, shape)
    union = np.count_nonzero(ma | mb)
    return float(np.count_nonzero(ma & mb) / union) if union else 0.0


def angle_difference(a: float, b: float) -> float:
    """The smallest difference between two grasp angles (radians), modulo pi, in [0, pi/2]."""
    return float(abs(wrap_angle(a - b)))


def match_table(pred, ground_truths, method: str = "exact") -> tuple[np.ndarray, np.ndarray]:
    """IoU and angle difference (degrees) of one predicted grasp against every ground truth.

    The two arrays behind :func:`is_correct`; notebook 05 shows them to explain why
    an image passes or fails.
    """
    pred = as_rectangle(pred)
    ious = np.array([iou(pred, gt, method) for gt in ground_truths], dtype=float)
    angles = np.array([math.degrees(angle_difference(pred.angle, gt.angle)) for gt in ground_truths])
    return ious, angles


def best_iou(pred, ground_truths, angle_tol_deg: float = ANGLE_TOLERANCE_DEG, method: str = "exact") -> float:
    """The highest IoU over all (prediction, ground truth) pairs that pass the angle test; 0 if none.

    The rectangle metric in one number: an image is correct at threshold J exactly
    when ``best_iou > J``. ``pred`` may be one grasp or a top-k list.
    """
    best = 0.0
    for p in _as_list(pred):
        ious, angles = match_table(p, ground_truths, method)
        best = max(best, float(np.max(ious, initial=0.0, where=angles <= angle_tol_deg)))
    return best


def is_correct(
    pred, ground_truths, jaccard: float = 0.25, angle_tol_deg: float = ANGLE_TOLERANCE_DEG, method: str = "exact"
) -> bool:
    """The rectangle metric for one image.

    ``pred`` is a :class:`Grasp`/:class:`GraspRectangle` or a list of them (top-k:
    correct if any is). No prediction, or no ground truth, is incorrect.
    Introduced in notebook 05.
    """
    return best_iou(pred, ground_truths, angle_tol_deg, method) > jaccard


def accuracy(
    predictions, ground_truths, jaccards=JACCARDS, angle_tol_deg: float = ANGLE_TOLERANCE_DEG, method: str = "exact"
) -> dict[float, float]:
    """Fraction of images whose prediction is correct, for each Jaccard threshold.

    ``predictions[i]`` (a grasp or a list of grasps) is judged against
    ``ground_truths[i]`` (a list of rectangles). Returns ``{jaccard: accuracy}``: the
    layout of the paper's Table I. IoUs are computed once per image, not once per
    threshold. Introduced in notebook 05.
    """
    if len(predictions) != len(ground_truths):
        raise InputError(f"{len(predictions)} predictions for {len(ground_truths)} images")
    if not predictions:
        raise InputError("accuracy of an empty set of images is undefined")
    bests = np.array([best_iou(p, g, angle_tol_deg, method) for p, g in zip(predictions, ground_truths)])
    return {float(j): float(np.mean(bests > j)) for j in jaccards}


def point_correct(pred, ground_truths, max_distance: float = 20.0) -> bool:
    """The older point metric: some predicted centre lies within ``max_distance`` px of a ground-truth centre.

    It ignores angle and width entirely, which is why the field moved to the
    rectangle metric; notebook 05 compares the two.
    """
    return any(
        np.hypot(*(as_rectangle(p).center - gt.center)) <= max_distance for p in _as_list(pred) for gt in ground_truths
    )


def point_accuracy(predictions, ground_truths, max_distance: float = 20.0) -> float:
    """Fraction of images that pass :func:`point_correct`."""
    if not predictions:
        raise InputError("accuracy of an empty set of images is undefined")
    return float(np.mean([point_correct(p, g, max_distance) for p, g in zip(predictions, ground_truths)]))
