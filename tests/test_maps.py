import math

import numpy as np
import pytest

from agn_lite.grasp import Grasp, load_cornell_rectangles, polygon_mask
from agn_lite.maps import MIN_WIDTH, WIDTH_SCALE, decode, decode_grasps, detect_grasps, draw_maps, encode
from agn_lite.metrics import angle_difference, is_correct


def test_quality_covers_the_centre_third_of_the_opening():
    # Edges at half pixels, so no pixel centre lies on one: the opening's third is 20 x 30 px.
    r = Grasp(100.5, 100.5, 0.0, width=60, length=30).to_rectangle()
    q, angle, width = draw_maps([r], (200, 200))
    assert q.sum() == 20 * 30
    ys, xs = np.nonzero(q)
    assert (xs.min(), xs.max(), ys.min(), ys.max()) == (91, 110, 86, 115)
    assert np.all(width[q > 0] == pytest.approx(60)) and np.all(angle[q > 0] == 0)
    assert draw_maps([r], (200, 200), shrink=1.0)[0].sum() == 60 * 30


def test_last_rectangle_wins_where_rectangles_overlap():
    a = Grasp(50, 50, 0.0, 30, 30).to_rectangle()
    b = Grasp(50, 50, 0.5, 45, 30).to_rectangle()
    _, angle, width = draw_maps([a, b], (100, 100))
    assert angle[50, 50] == pytest.approx(0.5) and width[50, 50] == pytest.approx(45)


def test_maps_are_each_rectangle_drawn_in_turn(cornell_dir):
    # Independent of draw_maps' vectorised geometry: one rectangle at a time, through Grasp and polygon_mask.
    for label in sorted(cornell_dir.glob("pcd*cpos.txt"))[:20]:
        rects = load_cornell_rectangles(label)
        expected = [np.zeros((480, 640), np.float32) for _ in range(3)]
        for r in rects:
            inside = polygon_mask(r.scaled_width(1 / 3).corners, (480, 640))
            for target, value in zip(expected, (1.0, r.to_grasp().angle, r.width)):
                target[inside] = value
        for shape_as in (rects, np.stack([r.corners for r in rects])):  # rectangles or their corners
            for got, want in zip(draw_maps(shape_as, (480, 640)), expected):
                np.testing.assert_array_equal(got, want)


def test_width_encoding_round_trips_through_one_constant():
    widths = np.array([[0.0, 30.0, 75.0, 150.0, 300.0]], np.float32)
    encoded = encode(np.zeros_like(widths), np.zeros_like(widths), widths)
    np.testing.assert_allclose(encoded[3], [[0, 0.2, 0.5, 1, 1]])  # clipped at 150 px
    _, _, back = decode(*encoded, sigma_quality=0, sigma_angle=0, sigma_width=0)
    np.testing.assert_allclose(back, np.clip(widths, MIN_WIDTH, WIDTH_SCALE), rtol=1e-6)  # no opening below 1 px


def test_angle_encoding_is_the_same_for_theta_and_theta_plus_pi():
    angles = np.array([[0.3, 0.3 + math.pi, -1.5, -1.5 + math.pi]], np.float32)
    enc = encode(np.zeros_like(angles), angles, np.zeros_like(angles))
    np.testing.assert_allclose(enc[1:3, :, 0], enc[1:3, :, 1], atol=1e-6)
    _, decoded, _ = decode(*enc, sigma_quality=0, sigma_angle=0, sigma_width=0)
    assert angle_difference(decoded[0, 2], -1.5) < 1e-5


def test_smoothing_is_done_on_cos_sin_not_on_the_angle():
    # Left half +89 deg, right half -89 deg: the same grasp orientation, 2 deg apart.
    angle = np.full((40, 40), math.radians(89), np.float32)
    angle[:, 20:] = math.radians(-89)
    enc = encode(np.ones_like(angle), angle, np.zeros_like(angle))
    _, decoded, _ = decode(*enc, sigma_angle=3)
    assert math.degrees(np.abs(decoded[:, 18:22]).min()) > 85  # never the meaningless 0 deg average


def test_detect_two_peaks_best_first_and_suppress_neighbours():
    q = np.zeros((100, 100), np.float32)
    q[20, 20], q[70, 80], q[25, 25] = 0.6, 0.9, 0.5
    angle, width = np.full_like(q, 0.25), np.full_like(q, 40)
    grasps = detect_grasps(q, angle, width, n=5, min_distance=10)
    assert [(g.x, g.y) for g in grasps] == [(80, 70), (20, 20)]  # (25, 25) is within 10 px of a better peak
    assert grasps[0].quality == pytest.approx(0.9) and grasps[0].length == pytest.approx(20)
    assert detect_grasps(q, angle, width, threshold=0.9) == []  # strictly above the threshold
    twins = np.zeros_like(q)
    twins[50, 50] = twins[50, 56] = 0.7  # equal, apart: each the maximum of its square, so the distance rule decides
    assert [(g.x, g.y) for g in detect_grasps(twins, angle, width, n=5, min_distance=10)] == [(50, 50)]


def test_plateau_gives_one_grasp_at_its_centre():
    r = Grasp(60, 40, 0.0, 60, 21).to_rectangle()
    q, a, w = draw_maps([r], (80, 120))
    (g,) = detect_grasps(q, a, w, n=3)
    assert abs(g.x - 60) <= 1 and abs(g.y - 40) <= 1


def test_every_real_rectangle_set_round_trips_through_detection(cornell_dir):
    for label in sorted(cornell_dir.glob("pcd*cpos.txt")):
        rects = load_cornell_rectangles(label)
        maps = draw_maps(rects, (480, 640))
        for q, angle, width in (maps, decode(*encode(*maps))):
            assert is_correct(detect_grasps(q, angle, width), rects), label.name


def test_quirk_a_perfect_centre_can_fail_with_the_half_width_jaw(cornell_dir):
    # pcd0134 has a 14 px opening with a 29 px jaw: even a grasp exactly at its centre,
    # with the protocol's jaw = width / 2, overlaps it by IoU 0.246 < 0.25.
    thin = min(load_cornell_rectangles(cornell_dir / "pcd0134cpos.txt"), key=lambda r: r.width / r.length)
    g = thin.to_grasp()
    exact = Grasp(g.x, g.y, g.angle, g.width, g.width / 2)
    assert not is_correct(exact, [thin])
    assert is_correct(Grasp(g.x, g.y, g.angle, g.width, g.length), [thin])


def test_decoded_angles_keep_the_convention():
    # cos 2theta = -1, sin 2theta = +0: atan2 gives +pi, half of it +pi/2, outside [-pi/2, pi/2).
    q, cos2, sin2, width = np.ones((3, 3)), -np.ones((3, 3)), np.zeros((3, 3)), np.full((3, 3), 0.2)
    _, angle, _ = decode(q, cos2, sin2, width, sigma_angle=0)
    half = np.float32(np.pi / 2)  # the maps are float32: the convention's ends in float32
    assert angle.dtype == np.float32 and np.all((angle >= -half) & (angle < half))
    assert np.allclose(angle, -np.pi / 2)  # the same grasp, written the convention's way


@pytest.mark.parametrize("seed", range(4))
def test_decoding_at_the_peaks_gives_the_grasps_of_the_full_maps(seed):
    # decode_grasps smooths angle and width only at the peaks; the grasps must be those of
    # decode + detect_grasps, peaks at the borders and corners included (where the blur mirrors).
    rng = np.random.default_rng(seed)
    for trial in range(25):
        h, w = rng.integers(20, 200, 2)
        output = rng.normal(size=(4, h, w)).astype(np.float32)
        binary = trial % 3 == 0  # flat tops, as the targets have, else noise with sharp spikes
        output[0] = 0 if binary else 0.1 * output[0]
        for y, x in [(0, 0), (h - 1, w - 1), (0, w // 2), (h // 2, 0), (rng.integers(h), rng.integers(w))]:
            if binary:
                output[0, max(y - 3, 0) : y + 4, max(x - 3, 0) : x + 4] = 1
            else:
                output[0, y, x] = rng.uniform(8, 16)  # still above the threshold once smoothed
        full = detect_grasps(*decode(*output), n=6, min_distance=5)
        at_peaks = decode_grasps(*output, n=6, min_distance=5)
        if not binary:  # peaks on the borders among them (a plateau's centre is inside it)
            assert min(g.x for g in full) == 0 and max(g.y for g in full) == h - 1
        assert [(g.x, g.y, g.quality) for g in at_peaks] == [(g.x, g.y, g.quality) for g in full]
        for a, b in zip(at_peaks, full):  # float32 vs float64 sums: a rounding apart
            assert a.angle == pytest.approx(b.angle, abs=1e-5) and a.width == pytest.approx(b.width, abs=1e-4)
