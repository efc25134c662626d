import math
import warnings

import cv2
import numpy as np
import pytest
import shapely

from agn_lite.errors import InputError
from agn_lite.grasp import (
    Grasp,
    GraspRectangle,
    last_inside,
    load_cornell_rectangles,
    load_jacquard_grasps,
    polygon_mask,
    save_cornell_rectangles,
    wrap_angle,
)
from agn_lite.metrics import angle_difference

EDGE_ANGLES = [0.0, 0.3, -1.2, math.pi / 2 - 1e-9, -math.pi / 2, -math.pi / 2 + 1e-9, math.pi / 2, 3.0]


def test_horizontal_grasp_corners_follow_the_cornell_order():
    r = Grasp(100, 50, 0.0, width=40, length=20).to_rectangle()
    # p0 top-left, p1 top-right (the opening), p2 bottom-right (the jaw), y pointing down.
    np.testing.assert_allclose(r.corners, [[80, 40], [120, 40], [120, 60], [80, 60]])
    assert r.width == pytest.approx(40) and r.length == pytest.approx(20)


def test_angle_is_counter_clockwise_on_screen():
    # An opening edge going up and to the right on screen (dy < 0) has a positive angle.
    r = GraspRectangle([[0, 10], [10, 0], [20, 10], [10, 20]])
    assert r.angle == pytest.approx(math.pi / 4)


@pytest.mark.parametrize("angle", EDGE_ANGLES)
def test_grasp_rectangle_round_trip_including_the_wrap(angle):
    g = Grasp(30.5, 40.25, angle, width=33, length=12, quality=0.7)
    back = g.to_rectangle().to_grasp(quality=0.7)
    assert -math.pi / 2 <= back.angle < math.pi / 2
    assert angle_difference(back.angle, angle) < 1e-9
    assert (back.x, back.y, back.width, back.length) == pytest.approx((30.5, 40.25, 33, 12))
    np.testing.assert_allclose(back.to_rectangle().corners, g.to_rectangle().corners, atol=1e-6)


def test_angle_is_normalised_to_half_open_interval():
    assert Grasp(0, 0, math.pi / 2, 1, 1).angle == pytest.approx(-math.pi / 2)
    assert wrap_angle(math.pi) == pytest.approx(0)
    assert wrap_angle(-math.pi / 2) == pytest.approx(-math.pi / 2)


def test_rectangle_rotated_by_pi_is_the_same_grasp():
    r = Grasp(10, 20, 0.4, 30, 10).to_rectangle()
    turned = GraspRectangle(np.roll(r.corners, 2, axis=0))  # p2 p3 p0 p1: the gripper turned by pi
    a, b = r.to_grasp(), turned.to_grasp()
    assert a.angle == pytest.approx(b.angle)
    assert (a.x, a.y, a.width, a.length) == pytest.approx((b.x, b.y, b.width, b.length))


def test_rectangle_needs_four_corners():
    with pytest.raises(ValueError, match="4 corners"):
        GraspRectangle(np.zeros((3, 2)))


def test_corners_must_go_around_a_convex_quadrilateral():
    with pytest.raises(InputError, match="out of order"):
        GraspRectangle([[0, 0], [10, 10], [10, 0], [0, 10]])  # crossing edges (a bow tie)
    with pytest.raises(InputError, match="out of order"):
        GraspRectangle([[0, 0], [10, 0], [5, 2], [5, 10]])  # a dent
    assert GraspRectangle([[0, 0], [0, 10], [10, 10], [10, 0]]).area == 100  # either direction
    assert GraspRectangle([[0, 0], [10, 0], [10, 0], [0, 0]]).area == 0  # no area: allowed here


def test_polygon_mask_is_the_pixel_centres_inside_or_on_the_edge():
    rng = np.random.default_rng(0)
    for _ in range(30):
        r = Grasp(*rng.uniform(0, 64, 2), rng.uniform(-1.6, 1.6), *rng.uniform(1, 40, 2)).to_rectangle()
        ys, xs = np.mgrid[0:64, 0:64]
        np.testing.assert_array_equal(polygon_mask(r.corners, (64, 64)), shapely.intersects_xy(r.polygon(), xs, ys))
    # Why not cv2.fillPoly: it also fills pixels an edge only grazes.
    r = Grasp(10, 10, 0.3, 11, 7).to_rectangle()
    filled = cv2.fillPoly(np.zeros((20, 20), np.uint8), [np.round(r.corners).astype(np.int32)], 1)
    assert filled.sum() > polygon_mask(r.corners, (20, 20)).sum()


def test_last_inside_is_the_last_polygon_holding_each_pixel():
    # Overlapping rectangles, a few beyond the border; a small chunk splits them into several passes.
    rng = np.random.default_rng(1)
    rects = [
        Grasp(*rng.uniform(-5, 45, 2), rng.uniform(-1.6, 1.6), *rng.uniform(1, 30, 2)).to_rectangle() for _ in range(25)
    ]
    ys, xs = np.mgrid[0:40, 0:48]
    expected = np.full((40, 48), -1)
    for k, r in enumerate(rects):  # independent: shapely's point-in-polygon (boundary included), last one wins
        expected[shapely.intersects_xy(r.polygon(), xs, ys)] = k
    corners = np.stack([r.corners for r in rects])
    for chunk in (1 << 20, 5000):
        np.testing.assert_array_equal(last_inside(corners, (40, 48), chunk=chunk), expected)
    assert (last_inside(corners[:0], (40, 48)) == -1).all()
    assert (last_inside(corners + 1000, (40, 48)) == -1).all()  # all outside the image


def write(tmp_path, name, text, newline="\r\n"):
    path = tmp_path / name
    path.write_bytes(text.replace("\n", newline).encode())
    return path


def test_crlf_file_loads_and_save_round_trips(tmp_path):
    path = write(tmp_path, "pcd0001cpos.txt", "253 319.7 \n309 324 \n307 350 \n251 345.7\n")
    (r,) = load_cornell_rectangles(path)
    np.testing.assert_allclose(r.corners, [[253, 319.7], [309, 324], [307, 350], [251, 345.7]])
    out = tmp_path / "copy.txt"
    save_cornell_rectangles(out, [r])
    assert b"\r\n" in out.read_bytes()
    np.testing.assert_allclose(load_cornell_rectangles(out)[0].corners, r.corners)


def test_nan_rectangles_are_dropped_and_counted(tmp_path):
    text = "1 1\n5 1\n5 3\n1 3\nNaN NaN\n2 2\n3 3\n4 4\n"
    path = write(tmp_path, "pcd0002cpos.txt", text)
    rects, dropped = load_cornell_rectangles(path, return_dropped=True)
    assert len(rects) == 1 and dropped == {"non-finite corners": 1}
    with pytest.warns(UserWarning, match="dropped 1 rectangle"):
        assert len(load_cornell_rectangles(path)) == 1


def test_empty_label_file_means_no_rectangles(tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert load_cornell_rectangles(write(tmp_path, "pcd0003cneg.txt", "")) == []


def test_line_count_not_multiple_of_four_names_file(tmp_path):
    path = write(tmp_path, "pcd0004cpos.txt", "1 1\n2 2\n3 3\n4 4\n5 5\n")
    with pytest.raises(InputError, match=r"pcd0004cpos\.txt.*5 coordinate lines.*line 5"):
        load_cornell_rectangles(path)


def test_non_numeric_text_names_file_and_line(tmp_path):
    path = write(tmp_path, "pcd0005cpos.txt", "1 1\n2 two\n3 3\n4 4\n")
    with pytest.raises(InputError, match=r"pcd0005cpos\.txt, line 2"):
        load_cornell_rectangles(path)


def test_missing_label_file_is_a_clear_error(tmp_path):
    with pytest.raises(InputError, match="not found"):
        load_cornell_rectangles(tmp_path / "nope.txt")


def test_jacquard_angle_is_negated_into_our_convention(tmp_path):
    path = write(tmp_path, "x_grasps.txt", "100;50;30;40;20\n", newline="\n")
    (r,) = load_jacquard_grasps(path)
    g = r.to_grasp()
    assert math.degrees(g.angle) == pytest.approx(-30)
    assert (g.x, g.y, g.width, g.length) == pytest.approx((100, 50, 40, 20))
    # Jacquard's +30 deg is clockwise on screen: the opening edge goes down-right (dy > 0).
    dx, dy = r.corners[1] - r.corners[0]
    assert dx > 0 and dy > 0


def test_malformed_jacquard_line(tmp_path):
    with pytest.raises(InputError, match="line 1: expected 5 numbers"):
        load_jacquard_grasps(write(tmp_path, "x_grasps.txt", "1;2;3\n", newline="\n"))


def test_all_real_label_files_load(cornell_dir):
    counts = [len(load_cornell_rectangles(p)) for p in sorted(cornell_dir.glob("pcd*cpos.txt"))]
    assert len(counts) == 60 and sum(counts) == 291 and min(counts) >= 2 and max(counts) <= 10
    for r in load_cornell_rectangles(cornell_dir / "pcd0100cpos.txt"):
        assert 20 < r.width < 150  # p0p1 is the opening: wider than the jaw on this object
