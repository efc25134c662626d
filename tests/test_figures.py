"""Every figure of agn_lite.lessons.figures, drawn on the Agg backend: what it drew, not just that it ran."""

import inspect
import math
from types import SimpleNamespace

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pytest
import torch
from matplotlib.colors import to_rgba

from agn_lite.grasp import Grasp
from agn_lite.lessons import figures
from agn_lite.lessons.figures.metric import thumbnails
from agn_lite.maps import draw_maps, encode
from agn_lite.models import AGN
from agn_lite.paper import TABLE_I


@pytest.fixture(autouse=True)
def close_figures():
    yield
    plt.close("all")


def lines_of(ax, colour):
    return [line for line in ax.lines if line.get_color() == colour]


def pieces(line) -> list[np.ndarray]:
    """The polylines of a matplotlib line, whose pieces NaN points separate (as plot_rectangles draws)."""
    xy = np.column_stack([line.get_xdata(), line.get_ydata()]).astype(float)
    ends = [*np.flatnonzero(np.isnan(xy[:, 0])), len(xy)]
    return [xy[start + 1 : end] for start, end in zip([-1, *ends], ends) if end > start + 1]


def rectangles_of(ax, colour) -> int:
    """How many rectangles are drawn in ``colour`` on ``ax``: the closed outlines (5 points, first = last),
    each with its two jaw plates (2 points each)."""
    parts = [p for line in lines_of(ax, colour) for p in pieces(line)]
    outlines = sum(len(p) == 5 and np.allclose(p[0], p[-1]) for p in parts)
    jaws = sum(len(p) == 2 for p in parts)
    assert jaws == 2 * outlines, f"{outlines} outline(s) in {colour} but {jaws} jaw plate(s)"
    return outlines


def image_data():
    """Three 224 x 224 images, one label each, with their network inputs."""
    rng = np.random.default_rng(0)
    images = [rng.integers(0, 255, (224, 224, 3), dtype=np.uint8) for _ in range(3)]
    truths = [[Grasp(100 + 10 * k, 110, 0.3 * k, 50, 25).to_rectangle()] for k in range(3)]
    inputs = [np.ascontiguousarray(im.transpose(2, 0, 1), np.float32) / 255 - 0.5 for im in images]
    return SimpleNamespace(images=images, truths=truths, inputs=inputs, ids=["0100", "0101", "0102"])


@pytest.fixture(scope="module")
def agn():
    torch.manual_seed(0)
    return AGN().eval()


# --- notebook 01 --------------------------------------------------------------------------


def test_draw_ranked_grasps_draws_the_best_boldest_and_numbers_them():
    rgb = np.zeros((200, 300, 3), np.uint8)
    best, second = Grasp(220, 120, 0.0, 40, 20, quality=0.9), Grasp(80, 120, 0.0, 40, 20, quality=0.5)
    out = figures.draw_ranked_grasps(rgb, [best, second])
    assert rgb.max() == 0 and out.shape == rgb.shape  # the input is left alone

    def ink(x0, x1, y0, y1):  # pixels drawn in a window of the picture
        return int(out[y0:y1, x0:x1].any(axis=2).sum())

    assert ink(150, 300, 108, 200) > ink(0, 150, 108, 200)  # the same rectangle, drawn bolder for the best
    assert ink(150, 300, 0, 106) > 0 and ink(0, 150, 0, 106) > 0  # a number above each
    assert np.array_equal(figures.draw_ranked_grasps(rgb, []), rgb)


def test_draw_grasps_paints_the_rectangle_into_a_copy():
    rgb = np.zeros((100, 120, 3), np.uint8)
    out = figures.draw_grasps(rgb, [Grasp(60, 50, 0.0, 40, 20)])
    assert rgb.max() == 0 and out.shape == rgb.shape  # the input is left alone
    painted = np.argwhere((out == figures.PRED_RGB).all(axis=2))
    assert len(painted) > 100
    assert painted[:, 1].min() == pytest.approx(40, abs=2) and painted[:, 1].max() == pytest.approx(80, abs=2)
    assert painted[:, 0].min() == pytest.approx(40, abs=2) and painted[:, 0].max() == pytest.approx(60, abs=2)
    jaw, opening = out[50, 38:43], out[38:43, 60]  # across the jaw p1 -> p2 (thick) and an opening edge (thin)
    assert (jaw == figures.PRED_RGB).all(axis=1).sum() == 5
    assert opening[2] / np.linalg.norm(opening[2]) == pytest.approx(
        np.divide(figures.PRED_RGB, np.linalg.norm(figures.PRED_RGB)), abs=0.01
    )


def test_plot_rectangles_draws_every_outline_and_jaw_in_two_lines():
    _, ax = plt.subplots()
    rects = [Grasp(50, 50, 0.0, 40, 20), Grasp(80, 60, 1.0, 30, 10).to_rectangle()]
    figures.plot_rectangles(ax, rects, color="red", label="labels", linewidth=2)
    outline, jaws = ax.lines  # two lines however many rectangles
    corners = [rects[0].to_rectangle().corners, rects[1].corners]
    assert len(pieces(outline)) == 2 and rectangles_of(ax, "red") == 2
    for piece, c in zip(pieces(outline), corners):
        assert piece == pytest.approx(c[[0, 1, 2, 3, 0]])
    # the jaw plates are the edges p1-p2 and p3-p0, drawn thicker than the outline, which has the width asked for
    assert len(pieces(jaws)) == 4
    for piece, (c, (a, b)) in zip(pieces(jaws), [(c, edge) for c in corners for edge in ((1, 2), (3, 0))]):
        assert piece == pytest.approx(c[[a, b]])
    assert jaws.get_linewidth() > outline.get_linewidth() == 2
    assert [line.get_label() for line in ax.lines].count("labels") == 1
    assert all(line.get_color() == "red" for line in ax.lines)
    figures.plot_rectangles(ax, [])
    assert len(ax.lines) == 2  # nothing to draw, nothing drawn


def test_draw_grasp_labels_corners_and_zooms():
    ax = figures.draw_grasp(np.zeros((200, 300, 3), np.uint8), Grasp(150, 100, math.radians(30), 60, 20), zoom=80)
    arrow, *labels = ax.texts  # the opening arrow p0 -> p1 (an annotation), then the corner labels
    assert arrow.arrow_patch is not None and arrow.xy == pytest.approx(
        Grasp(150, 100, math.radians(30), 60, 20).to_rectangle().corners[1]
    )
    assert [t.get_text() for t in labels] == [" p0", " p1", " p2", " p3"]
    assert ax.get_xlim() == pytest.approx((110, 190)) and ax.get_ylim() == pytest.approx((140, 60))
    assert "angle 30 deg" in ax.get_title() and "width 60 px" in ax.get_title()
    assert len(ax.images) == 1 and rectangles_of(ax, figures.GT_COLOUR) == 1


def test_draw_grasp_pair_shows_the_close_up_square():
    fig = figures.draw_grasp_pair(np.zeros((480, 640, 3), np.uint8), Grasp(300, 200, 0.0, 40, 20))
    whole, close = fig.axes
    dotted = [line for line in whole.lines if line.get_linestyle() == ":"]
    assert len(dotted) == 1 and np.ptp(dotted[0].get_xdata()) == pytest.approx(120)  # 3 x the larger side
    assert "640x480" in whole.get_title() and np.diff(close.get_xlim())[0] == pytest.approx(120)


def test_draw_labels_keeps_positives_and_negatives_apart_close_up():
    positives = [Grasp(300, 200, 0.0, 40, 20), Grasp(320, 210, 0.5, 30, 20)]
    negatives = [Grasp(310, 190, 1.2, 60, 20).to_rectangle()]
    fig = figures.draw_labels(np.zeros((480, 640, 3), np.uint8), positives, negatives, margin=10)
    whole, good, bad = fig.axes
    assert len(whole.lines) == 1 and whole.lines[0].get_linestyle() == ":"  # the close-ups' square, no rectangle
    assert rectangles_of(good, figures.GT_COLOUR) == 2 and not lines_of(good, figures.FAIL_COLOUR)
    assert rectangles_of(bad, figures.FAIL_COLOUR) == 1 and not lines_of(bad, figures.GT_COLOUR)
    default = inspect.signature(figures.plot_rectangles).parameters["linewidth"].default
    assert good.lines[0].get_linewidth() < default  # thinner than plot_rectangles' default: many rectangles
    corners = np.concatenate([g.to_rectangle().corners for g in positives] + [negatives[0].corners])
    x0, x1 = corners[:, 0].min(), corners[:, 0].max()
    for ax in (good, bad):  # one square around every rectangle, the margin each side
        left, right = ax.get_xlim()
        assert left == pytest.approx((x0 + x1) / 2 - (right - left) / 2) and right - left >= x1 - x0 + 20
        assert ax.get_ylim()[0] > ax.get_ylim()[1]  # y down, as in the image
    assert np.ptp(whole.lines[0].get_xdata()) == pytest.approx(right - left)
    assert "2 positive" in good.get_title() and "1 negative" in bad.get_title()


# --- notebook 02 --------------------------------------------------------------------------


def test_show_maps_panels_and_colour_ranges():
    rect = Grasp(50, 50, 0.4, 40, 20).to_rectangle()
    q, angle, width = draw_maps([rect], (100, 100))
    axes = figures.show_maps(q, angle, width, rgb=np.zeros((100, 100, 3), np.uint8), title="gt")
    assert [ax.get_title() for ax in axes] == ["gt image", "gt quality", "gt angle (deg)", "gt width (px)"]
    assert [ax.images[0].get_clim() for ax in axes[1:]] == [(0, 1), (-90, 90), (0, 150)]
    assert np.nanmax(axes[2].images[0].get_array()) == pytest.approx(math.degrees(0.4), abs=1e-3)
    assert len(axes[0].figure.axes) == 4 + 3  # a colorbar for each map, none for the image
    assert axes[0].figure.get_layout_engine() is not None  # laid out: no colorbar under its neighbour


def test_show_maps_greys_out_angle_and_width_where_there_is_no_grasp():
    rect = Grasp(50, 50, 0.0, 40, 20).to_rectangle()  # angle 0: the same number as the filler outside
    q, angle, width = draw_maps([rect], (100, 100))
    axes = figures.show_maps(q, angle, width)
    for ax in axes[1:]:
        shown = ax.images[0]
        assert np.array_equal(np.ma.getmaskarray(shown.get_array()), q == 0)  # masked exactly outside
        assert shown.get_cmap().get_bad() == pytest.approx(to_rgba(figures.NO_GRASP))
        assert "no grasp" in ax.get_xlabel()
    assert axes[1].images[0].get_cmap().name.startswith("twilight")  # cyclic: -90 and +90 deg look alike
    raw = figures.show_maps(q, angle, width, masked=False)
    assert not np.ma.getmaskarray(raw[1].images[0].get_array()).any() and raw[1].get_xlabel() == ""


def test_show_targets_masks_cos_sin_width_and_says_what_they_hold_there():
    q, angle, width = draw_maps([Grasp(50, 50, 0.7, 40, 20).to_rectangle()], (100, 100))
    axes = figures.show_targets(encode(q, angle, width))
    assert [ax.get_title() for ax in axes] == ["quality", "cos 2θ", "sin 2θ", "width / 150"]
    assert [ax.images[0].get_clim() for ax in axes] == [(0, 1), (-1, 1), (-1, 1), (0, 1)]
    assert [ax.get_xlabel() for ax in axes[1:]] == [f"grey: q = 0, target {v} there" for v in (1, 0, 0)]
    assert np.array_equal(np.ma.getmaskarray(axes[1].images[0].get_array()), q == 0)
    assert np.nanmax(axes[1].images[0].get_array()) == pytest.approx(math.cos(1.4), abs=1e-5)
    raw = figures.show_targets(encode(q, angle, width), masked=False)
    assert raw[1].images[0].get_array()[0, 0] == 1 and raw[1].get_xlabel() == ""  # the stored cos 2θ outside


def test_show_quality_maps_counts_positive_pixels():
    rects = [Grasp(50, 50, 0.0, 30, 10).to_rectangle()]
    whole, third = (draw_maps(rects, (100, 100), shrink=s)[0] for s in (1.0, 1 / 3))
    fig = figures.show_quality_maps(np.zeros((100, 100, 3), np.uint8), rects, {"whole": whole, "third": third})
    titles = [ax.get_title() for ax in fig.axes]
    assert titles == ["crop + rectangles", f"whole: {int(whole.sum())} pixels", f"third: {int(third.sum())} pixels"]
    assert int(third.sum()) < int(whole.sum()) / 2


def test_show_augmentations_draws_fresh_crops_kept_to_their_frame():
    calls = []

    def item(index):
        calls.append(index)
        x = np.random.default_rng(len(calls)).normal(size=(3, 64, 64)).astype(np.float32)
        corners = Grasp(60, 32, 0.0, 30, 10).to_rectangle().corners[None]  # crosses the right edge
        return torch.from_numpy(x), torch.zeros(4, 64, 64), torch.from_numpy(corners.astype(np.float32))

    dataset = type("Draws", (), {"__getitem__": lambda self, i: item(i)})()
    fig = figures.show_augmentations(dataset, index=2, count=3)
    assert calls == [2, 2, 2] and len(fig.axes) == 6
    top = fig.axes[0]
    assert top.get_xlim() == (-0.5, 63.5) and top.get_ylim() == (63.5, -0.5)  # not widened by the rectangle
    assert [ax.get_title() for ax in fig.axes[:2]] == ["draw 1: input", "draw 2: input"]


def test_draw_maps_view_dashes_the_shrunk_centres():
    rects = [Grasp(100, 110, 0.0, 60, 30).to_rectangle(), Grasp(140, 90, 0.5, 40, 20).to_rectangle()]
    maps = draw_maps(rects, (224, 224), shrink=0.5)
    fig = figures.draw_maps_view(np.zeros((224, 224, 3), np.uint8), rects, maps, 0.5)
    crop_ax = fig.axes[0]
    dashed = [line for line in crop_ax.lines if line.get_linestyle() == "--"]
    assert len(dashed) == 2 and np.ptp(dashed[0].get_xdata()) == pytest.approx(30)  # half of the 60 px opening
    assert "x0.50" in crop_ax.get_title() and fig.axes[1].get_title() == "quality"


def test_to_display_stretches_to_0_1():
    x = np.random.default_rng(0).normal(size=(4, 8, 6)).astype(np.float32)
    image = figures.to_display(x)
    assert image.shape == (8, 6, 3) and image.min() == 0 and image.max() == 1
    grey = figures.to_display(x[3:])
    assert grey.shape == (8, 6, 3) and np.all(grey[..., 0] == grey[..., 2])


# --- notebook 03 --------------------------------------------------------------------------


def history(per_epoch, epochs=3, batch_size=8):
    return {
        "config": {"batches_per_epoch": per_epoch, "batch_size": batch_size},
        "epochs": [
            {"epoch": e, "train_loss": 1 / e, "val_accuracy": 0.1 * e, "val_iou": 0.05 * e}
            for e in range(1, epochs + 1)
        ],
    }


def test_plot_history_counts_training_batches():
    axes = figures.plot_history({"AGN": history(10), "GG-CNN": history(4, epochs=2)})
    assert len(axes) == 3 and [len(ax.lines) for ax in axes] == [2, 2, 2]
    assert list(axes[1].lines[0].get_xdata()) == [10, 20, 30] and list(axes[1].lines[1].get_xdata()) == [4, 8]
    assert list(axes[1].lines[0].get_ydata()) == pytest.approx([10, 20, 30])  # accuracy in %
    assert list(axes[2].lines[0].get_ydata()) == pytest.approx([0.05, 0.10, 0.15])
    assert axes[0].get_yscale() == "log" and axes[0].get_xlabel() == "training batches (of 8 crops)"
    assert [t.get_text() for t in axes[0].get_legend().get_texts()] == ["AGN", "GG-CNN"]
    mixed = figures.plot_history({"a": history(10), "b": history(10, batch_size=4)})
    assert mixed[0].get_xlabel() == "training batches"
    assert all(ax.get_xscale() == "linear" for ax in axes)


def test_plot_history_short_runs_beside_long_ones_get_a_log_axis():
    axes = figures.plot_history({"shipped": history(50, epochs=100), "yours": history(25, epochs=8)})
    assert all(ax.get_xscale() == "log" and "log scale" in ax.get_xlabel() for ax in axes)


def test_plot_comparison_one_row_per_image_one_column_per_model():
    data = image_data()
    truth_maps = [encode(*draw_maps(t, (224, 224))) for t in data.truths]  # a "model" that outputs the labels
    axes = figures.plot_comparison(data.images, data.truths, {"A": truth_maps, "B": truth_maps})
    assert axes.shape == (3, 3)
    assert [ax.get_title() for ax in axes[0]] == [
        "image + ground truth",
        "A: quality + best grasp",
        "B: quality + best grasp",
    ]
    assert rectangles_of(axes[0][0], figures.GT_COLOUR) == 1
    assert rectangles_of(axes[1][1], figures.PRED_COLOUR) == 1  # the best grasp, found in the quality map


# --- notebook 04 --------------------------------------------------------------------------


def test_overlay_attention_colour_range():
    _, ax = plt.subplots()
    alpha = np.linspace(0.4, 0.6, 16, dtype=np.float32).reshape(4, 4)
    image = np.zeros((32, 32, 3), np.uint8)
    assert figures.overlay_attention(ax, image, alpha, 0.3, "a").get_clim() == (0.0, 1.0)
    shown = figures.overlay_attention(ax, image, alpha, 0.3, "a", stretch=True)
    assert shown.get_clim() == pytest.approx((0.4, 0.6)) and shown.get_array().shape == (32, 32)
    assert shown.get_alpha() == 0.3 and ax.get_title() == "a"
    flat = figures.overlay_attention(ax, image, np.full((4, 4), 1.0), stretch=True).get_clim()
    assert flat == (0.0, 1.0)  # a constant map (a gate switched off) has nothing to stretch: it stays on 0..1
    nearly = np.full((4, 4), 1.0, np.float32)
    nearly[0, 0] = 0.9996
    assert figures.overlay_attention(ax, image, nearly, stretch=True).get_clim() == (0.0, 1.0)


def colorbar_texts(fig):
    """The tick labels and the offset text ("+1") of every colour bar of ``fig``, once drawn."""
    fig.canvas.draw()
    bars = [ax for ax in fig.axes if ax.get_label() == "<colorbar>"]
    return [([t.get_text() for t in ax.get_yticklabels()], ax.yaxis.get_offset_text().get_text()) for ax in bars]


def test_draw_attention_grid_one_model_and_two(agn):
    data = image_data()
    fig = figures.draw_attention_grid(agn, data, count=2)
    panels = fig.axes[:6]
    assert len(fig.axes) == 6 + 4  # 2 rows x 3 panels, a colorbar per alpha map
    assert [ax.get_title() for ax in panels] == [
        "image 0 (id 0100) + labels",
        "alpha2: gate 2 (coarse, H/8)",
        "alpha1: gate 1 (fine, H/4)",
        "image 1 (id 0101) + labels",
        "alpha2: gate 2 (coarse, H/8)",
        "alpha1: gate 1 (fine, H/4)",
    ]
    assert panels[1].images[1].get_clim() != (0.0, 1.0)  # stretched by default
    fig = figures.draw_attention_grid({"AGN": agn, "AGN+att": agn}, data, count=5, opacity=0.5, stretch=False)
    panels = [ax for ax in fig.axes if ax.get_title()]
    assert len(panels) == 3 * 5 and panels[3].get_title() == "AGN+att alpha2: gate 2 (coarse, H/8)"
    assert all(
        ax.images[1].get_clim() == (0.0, 1.0) and ax.images[1].get_alpha() == 0.5
        for ax in panels
        if "alpha" in ax.get_title()
    )


def test_draw_attention_grid_numbers_inside_and_elsewhere(agn):
    from agn_lite.analysis.alpha import alpha_inside_outside, attention_maps

    data = image_data()
    fig = figures.draw_attention_grid({"AGN": agn, "B": agn}, data, count=1, stretch=False, numbers=True)
    titles = [ax.get_title() for ax in fig.axes if ax.get_title()]
    inside, elsewhere = alpha_inside_outside(attention_maps(agn, data.inputs[0])[1][2], data.truths[0], (224, 224))
    assert titles[1] == f"AGN\nalpha2, gate 2 (coarse, H/8)\ninside {inside:.2f}, elsewhere {elsewhere:.2f}"
    assert titles[3].startswith("B\nalpha2") and titles[4].startswith("B\nalpha1")


def test_draw_alpha_scales_absolute_and_stretched(agn):
    from agn_lite.analysis.alpha import attention_maps

    data = image_data()
    fig = figures.draw_alpha_scales(agn, data, index=1)
    alphas = attention_maps(agn, data.inputs[1])[1]
    panels = fig.axes[:5]
    assert len(fig.axes) == 5 + 4  # the image, 4 alpha panels, a colour bar each
    assert panels[0].get_title() == "image 1 (id 0101) + labels"
    for ax, gate, stretch in zip(panels[1:], (2, 2, 1, 1), (False, True, False, True)):
        alpha, shown = alphas[gate], ax.images[0]
        assert shown.get_array().shape == alpha.shape  # alone, at the gate's own resolution: no image under it
        assert len(ax.images) == 1 and shown.get_extent() == [-0.5, 223.5, 223.5, -0.5]
        lo, hi = (alpha.min(), alpha.max()) if stretch else (0.0, 1.0)
        assert shown.get_clim() == pytest.approx((lo, hi))
        assert ax.get_title().startswith(f"alpha{gate} ({alpha.shape[1]}x{alpha.shape[0]})")
        assert ("stretched" in ax.get_title()) == stretch and rectangles_of(ax, figures.GT_COLOUR) == 1


def test_draw_gate_ablations_rows_columns_and_raw_quality(agn):
    from agn_lite.analysis.alpha import attention_maps
    from agn_lite.maps import decode
    from agn_lite.models import switch_gates

    data = image_data()
    fig = figures.draw_gate_ablations({"AGN": agn, "again": agn}, data, index=2)
    panels = [ax for ax in fig.axes if ax.get_label() != "<colorbar>"]
    assert len(panels) == 2 * 4 and panels[4].get_title() == "again: image 2 + labels"
    for (title, mode), ax in zip(figures.ABLATION_PANELS, panels[1:4]):
        with switch_gates(agn, mode, 1, 2):
            q = decode(*attention_maps(agn, data.inputs[2])[0])[0]
        assert np.allclose(ax.images[0].get_array(), q)  # the raw map, not clipped
        assert ax.get_title() == f"{title}\nquality up to {q.max():.2f}" and ax.images[0].get_clim() == (0.0, 1.0)
    assert not np.allclose(panels[1].images[0].get_array(), panels[2].images[0].get_array())
    assert not agn.gate1._forward_hooks and not agn.gate2._forward_hooks  # the gates work as trained again
    assert {ax.images[0].colorbar.extend for ax in panels if ax.images and ax.images[0].colorbar} == {"max"}


def test_plot_alpha_histograms(agn):
    axes = figures.plot_alpha_histograms(agn, image_data())
    assert [ax.get_title() for ax in axes] == [
        "alpha2, gate 2 (coarse, H/8): 3 images",
        "alpha1, gate 1 (fine, H/4): 3 images",
    ]
    for ax in axes:
        assert len(ax.patches) == 2 * 40  # 40 bins, inside and elsewhere
        assert {p.get_facecolor()[:3] for p in ax.patches} == {to_rgba("grey")[:3], to_rgba("lime")[:3]}


def test_draw_attention_view_titles_and_ranges():
    alpha = np.ones((28, 28))  # gate 2 switched off
    quality = np.zeros((224, 224))
    fig = figures.draw_attention_view(
        np.zeros((224, 224, 3), np.uint8),
        [],
        alpha,
        quality,
        quality - 0.1,
        Grasp(100, 100, 0, 40, 20),
        index=3,
        gate=2,
        off=(2,),
        opacity=0.4,
    )
    panels = fig.axes[:4]
    assert len(fig.axes) == 4 + 3
    assert [ax.get_title() for ax in panels] == [
        "image 3 + labels",
        "alpha2 = 1 (gate 2 off)",
        "quality + best grasp (gate 2 off)",
        "quality change vs all gates on",
    ]
    assert panels[3].images[0].get_clim() == (-0.5, 0.5) and rectangles_of(panels[2], figures.PRED_COLOUR) == 1
    # alpha = 1 everywhere is shown as constant: on 0..1, no "+1" offset over the title, no +-0.0004 ticks
    assert panels[1].images[1].get_clim() == (0.0, 1.0)
    alpha_bar = colorbar_texts(fig)[0]
    assert alpha_bar[1] == "" and alpha_bar[0][0] == "0.0" and alpha_bar[0][-1] == "1.0", alpha_bar
    assert panels[2].images[0].colorbar.extend == "max" and panels[3].images[0].colorbar.extend == "both"


# --- notebook 05 --------------------------------------------------------------------------


def test_plot_jaccard_sweep_measured_solid_paper_dashed():
    ax = figures.plot_jaccard_sweep(
        {"AGN here": {"0.30": 0.8, "0.25": 0.9}}, {k: v for k, v in TABLE_I.items() if "AGN" in k or "GG-CNN" in k}
    )
    measured, *paper = ax.lines
    assert list(measured.get_xdata()) == [0.25, 0.30] and list(measured.get_ydata()) == pytest.approx([90, 80])
    assert measured.get_linestyle() == "-" and all(line.get_linestyle() == "--" for line in paper)
    same = [line for line in paper if "AGN" in line.get_label()]
    assert same and all(line.get_color() == measured.get_color() for line in same)  # the paper's AGN in our colour
    assert len(ax.lines) == 1 + len([k for k in TABLE_I if "AGN" in k or "GG-CNN" in k])
    assert legend_outside(ax), "the legend covers the curves"


def legend_outside(ax) -> bool:
    """The axes' legend lies wholly outside the axes (it covers nothing plotted)."""
    ax.figure.canvas.draw()
    legend, box = ax.get_legend().get_window_extent(), ax.get_window_extent()
    return legend.x0 >= box.x1 or legend.x1 <= box.x0 or legend.y0 >= box.y1 or legend.y1 <= box.y0


def test_draw_metric_view_bars_and_verdicts():
    truths = [[Grasp(100, 100, 0, 60, 30).to_rectangle()] for _ in range(6)]
    grasps = [[Grasp(100 + 10 * k, 100, 0, 60, 30)] for k in range(6)]
    results = [(k < 4, 1 - 0.2 * k if k < 5 else 0.0, f"reason {k}") for k in range(6)]
    fig = figures.draw_metric_view("AGN", [np.zeros((224, 224, 3), np.uint8)] * 6, truths, grasps, results, 0.3, show=5)
    bars = fig.axes[0]
    assert len(bars.patches) == 6 and [p.get_height() for p in bars.patches] == pytest.approx([r[1] for r in results])
    passed = [p.get_facecolor() == to_rgba(figures.PASS_COLOUR) for p in bars.patches]
    assert passed == [True] * 4 + [False] * 2
    assert "accuracy 66.7%" in bars.get_title() and bars.lines[-1].get_ydata()[0] == 0.3  # the threshold line
    titles = [ax.get_title() for ax in fig.axes[1:]]
    assert len(titles) == 5 and titles[-2:] == ["image 4: FAIL\nreason 4", "image 5: FAIL\nreason 5"]
    assert list(bars.lines[0].get_xdata()) == [5]  # the zero bar is marked ...
    legend = [t.get_text() for t in bars.get_legend().get_texts()]
    assert legend[0].startswith("best IoU 0") and "Jaccard threshold 0.30" in legend  # ... and the mark explained
    assert "labels (images below)" in legend and "AGN's best grasp" in legend  # the thumbnails' colours
    assert legend_outside(bars)


def test_metric_view_thumbnails_show_the_misses_first():
    passed = [True] * 20 + [False, True, False]  # a good model: its misses come late
    assert thumbnails(passed, 8) == [0, 1, 2, 3, 4, 5, 20, 22]  # both misses, then passing ones to compare
    assert thumbnails([False] * 10 + [True] * 10, 8) == [0, 1, 2, 3, 4, 5, 10, 11]  # a quarter stays for passes
    assert thumbnails([True] * 3, 8) == [0, 1, 2] and thumbnails([False] * 3, 2) == [0, 1]


def test_draw_metric_view_explains_no_mark_that_is_not_there():
    truths = [[Grasp(100, 100, 0, 60, 30).to_rectangle()]] * 2
    results = [(True, 0.9, "fine"), (False, 0.1, "too little")]
    fig = figures.draw_metric_view("FCN", [np.zeros((224, 224, 3), np.uint8)] * 2, truths, [[]] * 2, results, 0.25)
    legend = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert not any("IoU 0" in t for t in legend) and legend[0] == "Jaccard threshold 0.25"


def texts_of(fig):
    return [t.get_text() for ax in fig.axes for t in ax.texts]


def test_draw_architecture_reads_channels_and_sizes_off_the_model():
    from agn_lite.models import FCN

    agn = AGN().train()
    fig = figures.draw_architecture({"AGN": agn, "FCN": FCN()})
    assert [ax.get_title() for ax in fig.axes] == ["AGN", "FCN"] and agn.training  # its mode is left as it was
    agn_texts, fcn_texts = ([t.get_text() for t in ax.texts] for ax in fig.axes)
    for expected in (
        "input\n3 ch · 224×224",
        "enc1: conv 3×3, stride 2\n8 ch · 112×112",
        "enc2: sep 3×3, stride 2\n16 ch · 56×56",
        "mid: sep 3×3, dilation 2\n32 ch · 14×14",
        "dec3: cat, sep 3×3\n56 → 24 ch · 28×28",
        "head: 1×1 conv\n4 ch · 56×56",
        "maps = up ×4 (bilinear)\n4 ch · 224×224",
    ):
        assert expected in agn_texts and expected in fcn_texts
    assert "gate 1: α1\n1 ch · 56×56" in agn_texts and "gate 2: α2\n1 ch · 28×28" in agn_texts
    assert not any("gate 1" in t for t in fcn_texts) and "skip f2: no gate" in fcn_texts
    assert len(fig.axes[0].patches) == 14 and len(fig.axes[1].patches) == 12  # the FCN: no gate boxes
    small = texts_of(figures.draw_architecture(AGN("depth"), size=128))
    assert "input\n1 ch · 128×128" in small and "gate 1: α1\n1 ch · 32×32" in small


def test_plot_seed_spread_a_dot_per_seed_a_bar_per_model():
    accuracies = {"FCN": {0: 74.0, 1: 74.0, 2: 72.0}, "AGN": {0: 82.0, 1: 64.0, 2: 68.0}}
    ax = figures.plot_seed_spread(accuracies, n_images=50)
    dots = [line for line in ax.lines if line.get_marker() == "o"]
    assert sorted(float(line.get_ydata()[0]) for line in dots) == [64.0, 68.0, 72.0, 74.0, 74.0, 82.0]
    assert [t.get_text() for t in ax.get_xticklabels()] == ["FCN", "AGN"]
    texts = [t.get_text() for t in ax.texts]
    assert "73.3 ± 1.2" in texts and "71.3 ± 9.5" in texts and "1 image\n= 2 points" in texts
    for k, label in enumerate(("73.3 ± 1.2", "71.3 ± 9.5")):  # each mean ± sd sits above its own column
        (text,) = [t for t in ax.texts if t.get_text() == label]
        assert text.xy[0] == k and text.get_ha() == "center"
        assert text.xy[1] >= max(accuracies[list(accuracies)[k]].values())
        assert text.get_color() == f"C{k}"
    bars = ax.containers  # errorbar containers: mean ± sd
    assert len(bars) == 2 and bars[1].lines[0].get_ydata()[0] == pytest.approx(71.333, abs=1e-3)
    ticks = ax.get_yticks()
    assert np.allclose(np.diff(ticks), 2.0)  # a grid line per test image
    assert "grid: one image (2 points)" in ax.get_title()


def test_budget_plot_has_a_dot_per_run_and_a_mean_per_model():
    from agn_lite.checkpoint import budget_study
    from agn_lite.lessons.figures import plot_budget

    study = budget_study()
    fig = plot_budget(study)
    ax = fig.axes[0]
    dots = [line for line in ax.lines if line.get_linestyle() == "None"]
    assert sum(len(line.get_xdata()) for line in dots) == len(study["runs"])
    # models told apart by marker as well as colour, so runs that score the same stay visible
    assert len({(line.get_marker(), line.get_markersize()) for line in dots}) == len(dots) > 1
    means = {line.get_label(): list(line.get_ydata()) for line in ax.lines if line.get_linestyle() == "-"}
    for model in {r["model"] for r in study["runs"]}:
        at_each = [r["accuracy"] for r in study["runs"] if r["model"] == model and r["steps"] == 1500]
        assert means[f"{model}: mean"][0] == pytest.approx(sum(at_each) / len(at_each))
    plt.close(fig)
