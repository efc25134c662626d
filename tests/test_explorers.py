"""The notebooks' explorers, driven headless: set a control's value, check what the explorer recomputed."""

import base64
import math
from types import SimpleNamespace

import matplotlib

matplotlib.use("Agg")

import ipywidgets as widgets
import matplotlib.pyplot as plt
import numpy as np
import pytest
import torch

from agn_lite.cornell import find_cornell_samples
from agn_lite.data import GraspDataset
from agn_lite.grasp import Grasp
from agn_lite.lessons import examples, explorers
from agn_lite.models import AGN, FCN

from .samples import write_sample


@pytest.fixture(autouse=True)
def no_leaked_figures():
    plt.close("all")
    yield
    assert plt.get_fignums() == [], "an explorer left a figure open (it would show twice in a notebook)"


def percentage(text):
    return float(text.split("accuracy ")[1].split("%")[0])


def test_explorers_redraw_through_interactive_output(monkeypatch):
    """The View base hands its controls to ipywidgets.interactive_output: one call per explorer, with every control."""
    calls = []
    real = widgets.interactive_output

    def spy(f, controls):
        calls.append(sorted(controls))
        return real(f, controls)

    monkeypatch.setattr(widgets, "interactive_output", spy)
    view = explorers.grasp_explorer(np.zeros((100, 120, 3), np.uint8), Grasp(50, 40, 0.0, 30, 10))
    assert calls == [["angle", "length", "width", "x", "y"]]
    assert isinstance(view.output, widgets.Output) and view.output in view.widget.children


def test_an_explorer_carries_its_figure_for_front_ends_without_widgets():
    view = explorers.grasp_explorer(np.zeros((100, 120, 3), np.uint8), Grasp(50, 40, 0.0, 30, 10))
    bundle = view._repr_mimebundle_()
    assert bundle["application/vnd.jupyter.widget-view+json"]["model_id"] == view.widget.model_id
    assert base64.b64decode(bundle["image/png"]).startswith(b"\x89PNG")


# --- notebook 01 --------------------------------------------------------------------------


def test_grasp_explorer_moves_and_wraps():
    image = np.full((480, 640, 3), 200, np.uint8)
    view = explorers.grasp_explorer(image, Grasp(300, 200, math.radians(20), 60, 30, quality=0.8))
    assert view.grasp.x == 300 and view.grasp.width == 60
    assert "0.80" in view.vector_text.value and "20.0 deg" in view.vector_text.value
    first_figure, first_text = view.figure, view.vector_text.value
    view.x.value = 350
    assert view.rectangle.center == pytest.approx([350, 200])
    assert view.figure is not first_figure and view.vector_text.value != first_text
    view.angle.value = 150  # beyond 90 deg: the same grasp as -30 deg
    assert math.degrees(view.grasp.angle) == pytest.approx(-30)
    assert "-30.0 deg" in view.vector_text.value and "same grasp" in view.vector_text.value
    view.width.value = 100
    assert view.rectangle.width == pytest.approx(100)
    assert np.linalg.norm(view.rectangle.corners[1] - view.rectangle.corners[0]) == pytest.approx(100)
    assert all(c.continuous_update is False for c in (view.x, view.y, view.angle, view.width, view.length))
    descriptions = [c.description for c in (view.x, view.y, view.angle, view.width, view.length)]
    assert descriptions == ["centre u (px)", "centre v (px)", "angle (deg)", "width w (px)", "jaw length (px)"]


def test_grasp_vector_and_format_table():
    text = explorers.grasp_vector(Grasp(10, 20, math.radians(-45), 30, 12))
    assert text == "g~ = (u, v, theta~, w~, q~) = (10.0 px, 20.0 px, -45.0 deg, 30.0 px, -)"
    table = explorers.format_table(["model", "acc"], [["AGN", 87.54], ["GG-CNN", None], ["x", 0.02]], "cap<")
    assert "87.5" in table.data and "&ndash;" in table.data and "0.02" in table.data and "cap&lt;" in table.data


# --- notebook 02 --------------------------------------------------------------------------


def test_maps_explorer_shrink_rotation_zoom():
    image = np.random.default_rng(0).integers(0, 255, (480, 640, 3), dtype=np.uint8)
    rects = [Grasp(320, 240, 0.0, 60, 30).to_rectangle(), Grasp(360, 250, 0.5, 40, 20).to_rectangle()]
    view = explorers.maps_explorer(image, rects)
    q_third = int((view.maps[0] > 0).sum())
    view.shrink.value = 1.0
    q_all = int((view.maps[0] > 0).sum())
    assert q_all > 2.5 * q_third  # the whole rectangle is about 3x the centre third
    view.shrink.value = 1 / 3
    angles_before = sorted(r.angle for r in view.rectangles)
    view.rotation.value = 30
    angles_after = sorted(r.angle for r in view.rectangles)
    assert np.allclose(np.array(angles_after) - angles_before, math.radians(30))
    inside = view.maps[0] > 0
    assert np.degrees(view.maps[1][inside]).max() == pytest.approx(30 + math.degrees(0.5), abs=1e-3)
    view.zoom.value = 1.5
    assert sorted(r.width for r in view.rectangles) == pytest.approx([60, 90])
    assert "zoomed x1.5" in view.stats_text.value
    assert view.crop.shape == (224, 224, 3)
    assert [a.get_title() for a in view.figure.axes[1:4]] == ["quality", "angle (deg)", "width (px)"]
    angle_shown = view.figure.axes[2].images[0].get_array()
    assert np.array_equal(np.ma.getmaskarray(angle_shown), view.maps[0] == 0)  # no grasp: grey, not 0 deg


# --- notebook 04 --------------------------------------------------------------------------


@pytest.fixture(scope="module")
def painted(tmp_path_factory):
    folder = tmp_path_factory.mktemp("painted")
    rng = np.random.default_rng(1)
    for i in range(6):
        x, y = rng.uniform(280, 360), rng.uniform(200, 280)
        write_sample(folder, f"{100 + i:04d}", [Grasp(x, y, rng.uniform(-1.4, 1.4), 50, 25)])
    return GraspDataset(find_cornell_samples(folder))


def test_attention_explorer_gates_and_controls(painted):
    torch.manual_seed(0)
    model = AGN()
    data = examples.collect({"AGN": model}, painted, indices=[0, 1, 2])
    view = explorers.attention_explorer(model, data)
    assert set(view.alphas) == {1, 2}
    assert view.alphas[1].shape == (56, 56) and view.alphas[2].shape == (28, 28)  # H/4 and H/8
    assert not np.allclose(view.alphas[1], 1.0)
    assert view.alpha is view.alphas[1]
    assert "alpha1 (56x56): mean" in view.info.value
    reference = view.maps[0].copy()

    view.gate1_off.value = True
    assert np.all(view.alphas[1] == 1.0)  # switched off: alpha := 1
    assert not np.allclose(view.alphas[2], 1.0)
    assert "switched off" in view.info.value and "the quality map changed by up to" in view.info.value
    assert np.allclose(view.reference_maps[0], reference)
    assert not model.gate1._forward_hooks and not model.gate2._forward_hooks  # the explorer leaves the gates as trained
    assert view.figure.axes[1].get_title() == "alpha1 = 1 (gate 1 off)"
    assert view.figure.axes[1].images[1].get_clim() == (0.0, 1.0)  # constant: not stretched to +-0.0005

    view.gate.value = 2
    assert view.alpha is view.alphas[2]
    view.gate2_off.value = True
    assert np.all(view.alphas[2] == 1.0) and np.all(view.alpha == 1.0)
    view.gate1_off.value = view.gate2_off.value = False
    assert np.allclose(view.maps[0], reference)

    before = view.alphas[2].copy()
    view.image.value = 1
    assert not np.allclose(view.alphas[2], before)
    figure = view.figure
    view.opacity.value = 0.2
    assert view.figure is not figure and view.figure.axes[1].images[1].get_alpha() == pytest.approx(0.2)
    assert view.opacity.continuous_update is False and view.opacity.description == "overlay opacity"
    assert view.gate1_off.description.startswith("switch gate 1 off")


def test_attention_explorer_stretch(painted):
    torch.manual_seed(0)
    model = AGN()
    view = explorers.attention_explorer(model, examples.collect({"AGN": model}, painted, indices=[0, 1]))
    stretched = view.figure.axes[1].images[1].get_clim()
    assert stretched == pytest.approx((view.alpha.min(), view.alpha.max()), abs=1e-3)
    view.stretch.value = False
    assert view.figure.axes[1].images[1].get_clim() == (0.0, 1.0) != stretched


def test_attention_explorer_gate_labels_fit_and_raw_quality_is_explained(painted, monkeypatch):
    torch.manual_seed(0)
    model = AGN()
    view = explorers.attention_explorer(model, examples.collect({"AGN": model}, painted, indices=[0]))
    # The two dropdowns line up, and the widest gate label fits the select (the width less the description's),
    # at about 7 px a character plus 20 px for the arrow; the browser test measures it (test_lessons.py).
    assert view.gate.layout.width == view.image.layout.width
    px = lambda size: int(size.removesuffix("px"))  # noqa: E731
    select_px = px(view.gate.layout.width) - px(view.gate.style.description_width)
    assert select_px >= 7 * max(len(label) for label, _ in view.gate.options) + 20
    raw = Grasp(100, 100, 0.0, 40, 20, quality=1.36)
    monkeypatch.setattr(explorers, "detect_grasps", lambda *maps: [raw])
    view.opacity.value = 0.5
    assert "quality 1.36 (above 1: the network's raw output, a regression nothing bounds" in view.info.value
    monkeypatch.setattr(explorers, "detect_grasps", lambda *maps: [Grasp(100, 100, 0.0, 40, 20, quality=0.8)])
    view.opacity.value = 0.4
    assert "quality 0.80, IoU" in view.info.value


def test_attention_explorer_refuses_a_model_without_gates(painted):
    data = examples.collect({"FCN": FCN()}, painted, indices=[0])
    with pytest.raises(ValueError, match="expected an AGN"):
        explorers.attention_explorer(FCN(), data)


# --- notebook 05 --------------------------------------------------------------------------


def metric_data():
    """Eight images, one label each; predictions shifted sideways (IoU 1 down to ~0) and some turned."""
    truths, preds, preds_b = [], [], []
    for k in range(8):
        gt = Grasp(100, 100, 0.0, 60, 30).to_rectangle()
        truths.append([gt])
        turn = math.radians(40) if k % 3 == 2 else 0.0
        preds.append([Grasp(100 + 7 * k, 100, turn, 60, 30, quality=0.9)])
        preds_b.append([Grasp(100 + 4 * k, 100, 0.0, 60, 30, quality=0.9)])
    images = [np.full((224, 224, 3), 220, np.uint8)] * 8
    return SimpleNamespace(
        images=images, truths=truths, grasps={"AGN": preds, "FCN": preds_b}, ids=[str(k) for k in range(8)]
    )


def test_metric_explorer_jaccard_threshold():
    view = explorers.metric_explorer(metric_data())
    assert view.jaccard.description == "Jaccard threshold"
    assert view.angle.description == "angle tolerance (deg)"
    assert view.jaccard.continuous_update is False and view.angle.continuous_update is False
    text = view.accuracy_text.value
    assert "accuracy" in text and "%" in text
    last = view.accuracy["AGN"]
    assert percentage(text) == pytest.approx(100 * last, abs=0.05)
    values = []
    for j in (0.05, 0.45, 0.95):
        before = view.accuracy_text.value
        view.jaccard.value = j
        values.append(view.accuracy["AGN"])
        assert percentage(view.accuracy_text.value) == pytest.approx(100 * view.accuracy["AGN"], abs=0.05)
        assert f"IoU &gt; {j:.2f}" in view.accuracy_text.value and view.accuracy_text.value != before
    assert values == sorted(values, reverse=True)  # a higher threshold never raises accuracy
    assert values[0] > values[-1]


def test_metric_explorer_angle_tolerance_and_reasons():
    view = explorers.metric_explorer(metric_data())
    view.jaccard.value = 0.25
    at_30 = view.accuracy["AGN"]
    # image 2 overlaps well (IoU ~0.62) but is turned 40 deg: it fails at 30 deg for the angle ...
    passed, _, reason = view.results["AGN"][2]
    assert not passed and "angle" in reason
    view.angle.value = 45
    assert view.results["AGN"][2][0]  # ... and passes at 45 deg
    assert view.accuracy["AGN"] > at_30
    view.angle.value = 5
    assert view.accuracy["AGN"] <= at_30
    # both models are reported, and the dropdown picks whose images are drawn
    assert "FCN" in view.accuracy_text.value
    figure = view.figure
    view.model.value = "FCN"
    assert view.figure is not figure and "FCN" in view.figure.axes[0].get_title()
    assert "within 20 px" in view.accuracy_text.value  # centres 7k px (AGN) and 4k px (FCN) off
    assert view.point_accuracy == {"AGN": 3 / 8, "FCN": 6 / 8}


def test_metric_explorer_needs_grasps():
    with pytest.raises(ValueError, match="collect"):
        explorers.metric_explorer(SimpleNamespace(images=[], truths=[], grasps={}, ids=[]))
