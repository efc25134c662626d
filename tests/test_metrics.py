import math

import numpy as np
import pytest

from agn_lite.grasp import Grasp, GraspRectangle
from agn_lite.metrics import (
    angle_difference,
    angle_error,
    best_iou,
    iou,
    is_correct,
    jaccard_key,
    match_table,
    point_correct,
)


def box(x0, y0, x1, y1):
    return GraspRectangle([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])


def test_identical_rectangles_have_iou_one():
    r = Grasp(10, 10, 0.7, 30, 12).to_rectangle()
    assert iou(r, r) == pytest.approx(1.0)


def test_hand_computed_overlap():
    # Two 4x2 boxes overlapping in a 2x2 square: 4 / (8 + 8 - 4) = 1/3.
    assert iou(box(0, 0, 4, 2), box(2, 0, 6, 2)) == pytest.approx(1 / 3)
    assert iou(box(0, 0, 1, 1), box(2, 2, 3, 3)) == 0.0


def test_square_rotated_90_degrees_overlaps_fully_but_fails_the_angle_test():
    square = Grasp(50, 50, 0.0, 20, 20)
    turned = Grasp(50, 50, math.pi / 2, 20, 20)
    assert iou(square, turned) == pytest.approx(1.0)
    assert not is_correct(square, [turned.to_rectangle()])


def test_angle_difference_wraps_modulo_pi():
    assert math.degrees(angle_difference(math.radians(89), math.radians(-89))) == pytest.approx(2)
    assert math.degrees(angle_difference(0, math.pi)) == pytest.approx(0, abs=1e-9)
    assert math.degrees(angle_difference(0, math.radians(90))) == pytest.approx(90)


def test_jaccard_threshold_is_strict():
    # Two 5x1 boxes sharing 2x1: IoU = 2 / 8 = 0.25 exactly, which fails at 0.25.
    a, b = box(0, 0, 5, 1), box(3, 0, 8, 1)
    assert iou(a, b) == 0.25
    assert not is_correct(a, [b], jaccard=0.25)
    assert is_correct(a, [b], jaccard=0.2499)


def test_angle_tolerance_is_inclusive_and_wraps():
    gt = Grasp(50, 50, math.radians(-80), 40, 20).to_rectangle()
    assert is_correct(Grasp(50, 50, math.radians(80), 40, 20), [gt], angle_tol_deg=20 + 1e-9)
    assert not is_correct(Grasp(50, 50, math.radians(80), 40, 20), [gt], angle_tol_deg=19.9)


def test_both_conditions_must_hold_for_the_same_ground_truth():
    pred = Grasp(50, 50, 0.0, 40, 20)
    good_iou_bad_angle = Grasp(50, 50, math.radians(60), 40, 20).to_rectangle()
    good_angle_no_overlap = Grasp(150, 50, 0.0, 40, 20).to_rectangle()
    assert not is_correct(pred, [good_iou_bad_angle, good_angle_no_overlap])
    ious, angles = match_table(pred, [good_iou_bad_angle, good_angle_no_overlap])
    assert ious[0] > 0.25 and angles[0] == pytest.approx(60) and ious[1] == 0 and angles[1] == pytest.approx(0)


def test_top_k_is_correct_if_any_prediction_is():
    gt = [Grasp(50, 50, 0.0, 40, 20).to_rectangle()]
    assert is_correct([Grasp(0, 0, 0, 10, 5), Grasp(50, 52, 0.05, 38, 19)], gt)
    assert not is_correct([], gt) and not is_correct([Grasp(50, 50, 0, 40, 20)], [])


def test_best_iou_is_the_metric_in_one_number():
    gt = [box(0, 0, 10, 10), box(0, 0, 10, 2)]
    assert best_iou(box(0, 0, 10, 6), gt) == pytest.approx(0.6)  # the better of IoU 0.6 and 1 / 3
    assert best_iou([box(20, 20, 30, 30), box(0, 0, 10, 6)], gt) == pytest.approx(0.6)  # top-k: the best of them
    for j in (0.25, 0.5, 0.6, 0.7):
        assert is_correct(box(0, 0, 10, 6), gt, jaccard=j) == (0.6 > j)


def test_threshold_keys_keep_two_decimals_and_never_merge():
    assert [jaccard_key(j) for j in (0.25, 0.3, 0.45)] == ["0.25", "0.30", "0.45"]
    assert jaccard_key(0.251) != jaccard_key(0.254)


def test_point_metric_ignores_angle():
    gt = [Grasp(50, 50, 0.0, 40, 20).to_rectangle()]
    assert point_correct(Grasp(55, 50, math.pi / 2, 10, 5), gt, max_distance=5)
    assert not point_correct(Grasp(56, 50, 0, 40, 20), gt, max_distance=5)
    assert not point_correct([], gt)


def _signed_area(poly):
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * (np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def clipped_iou(a, b):
    """Independent IoU: clip one rectangle by the other (Sutherland-Hodgman, both convex), shoelace areas."""
    clip, kept = b.corners, list(a.corners)
    sign = np.sign(_signed_area(clip))  # which side of each edge is inside, whichever way the corners turn
    for p, q in zip(clip, np.roll(clip, -1, axis=0)):
        side = [sign * ((q[0] - p[0]) * (v[1] - p[1]) - (q[1] - p[1]) * (v[0] - p[0])) for v in kept]
        points, kept = kept, []
        for j in range(len(points)):
            (prev, s_prev), (cur, s_cur) = (points[j - 1], side[j - 1]), (points[j], side[j])
            if (s_cur >= 0) != (s_prev >= 0):  # the edge crosses the clipping line: keep the crossing
                kept.append(prev + (cur - prev) * s_prev / (s_prev - s_cur))
            if s_cur >= 0:
                kept.append(cur)
    inter = abs(_signed_area(np.array(kept))) if len(kept) >= 3 else 0.0
    union = abs(_signed_area(a.corners)) + abs(_signed_area(b.corners)) - inter
    return inter / union


def test_iou_agrees_with_an_independent_polygon_clipping():
    rng = np.random.default_rng(0)
    overlaps = []
    for _ in range(25):
        a = Grasp(*rng.uniform(40, 60, 2), rng.uniform(-1.6, 1.6), *rng.uniform(10, 40, 2)).to_rectangle()
        b = Grasp(*rng.uniform(40, 60, 2), rng.uniform(-1.6, 1.6), *rng.uniform(10, 40, 2)).to_rectangle()
        exact = iou(a, b)
        assert exact == pytest.approx(clipped_iou(a, b), abs=1e-9)
        overlaps.append(exact)
    assert min(overlaps) < 0.05 and max(overlaps) > 0.5  # disjoint, partial and large overlaps all met
    # the clipping itself, on cases worked out by hand: half shifted, crossed at 90 deg (both 1/3), apart
    a = Grasp(50, 50, 0.0, 40, 20).to_rectangle()
    assert clipped_iou(a, Grasp(70, 50, 0.0, 40, 20).to_rectangle()) == pytest.approx(1 / 3)
    assert clipped_iou(a, Grasp(50, 50, math.pi / 2, 40, 20).to_rectangle()) == pytest.approx(1 / 3)
    assert clipped_iou(a, Grasp(200, 50, 0.0, 40, 20).to_rectangle()) == 0.0


def test_angle_error_is_to_the_nearest_label_modulo_180():
    # A grasp at 89 deg against labels at -89 deg (2 deg away modulo 180) beside it and at
    # 89 deg far off: the error is to the label nearest its centre.
    near, far = Grasp(52, 50, math.radians(-89), 40, 20), Grasp(200, 50, math.radians(89), 40, 20)
    error = angle_error(Grasp(50, 50, math.radians(89), 40, 20), [far.to_rectangle(), near.to_rectangle()])
    assert error == pytest.approx(2.0)
