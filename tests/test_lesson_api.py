"""The lessons' helper API: a wrong-type call a student makes is one line saying what was expected.

Each case is a call a notebook cell could make with the wrong thing (None or a path
for an image array, an empty list, an FCN where an AGN is needed, an empty results
dict); it must raise an InputError of one line naming the function and argument.
"""

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from agn_lite.analysis.alpha import attention_maps  # noqa: E402
from agn_lite.errors import InputError  # noqa: E402
from agn_lite.grasp import Grasp  # noqa: E402
from agn_lite.lessons import examples, explorers, figures  # noqa: E402
from agn_lite.lessons.exercises import check_iou  # noqa: E402
from agn_lite.models import FCN, switch_gates  # noqa: E402

IMAGE = np.zeros((100, 120, 3), np.uint8)
GRASP = Grasp(50, 40, 0.0, 30, 10)
RECTS = [GRASP.to_rectangle()]

# (case id, call, what the one line must contain)
CASES = [
    ("grasp-on-none", lambda: figures.draw_grasp(None, GRASP), ["draw_grasp: image", "expected an image array"]),
    ("grasp-on-path", lambda: figures.draw_grasp("pcd0100r.png", GRASP), ["got the path", "load_rgb"]),
    ("pair-on-list", lambda: figures.draw_grasp_pair([[1, 2]], GRASP), ["draw_grasp_pair: image"]),
    ("labels-none", lambda: figures.draw_labels(IMAGE, []), ["draw_labels: positives", "at least one"]),
    ("draw-grasps-none", lambda: figures.draw_grasps(None, []), ["draw_grasps: rgb"]),
    ("explorer-on-path", lambda: explorers.grasp_explorer("photo.png", GRASP), ["grasp_explorer: image", "path"]),
    ("maps-no-rectangles", lambda: explorers.maps_explorer(IMAGE, []), ["maps_explorer: rectangles", "empty"]),
    ("maps-none", lambda: explorers.maps_explorer(IMAGE, None), ["maps_explorer: rectangles", "got None"]),
    ("crop-none", lambda: examples.augmented_crop(None, RECTS), ["augmented_crop: image"]),
    ("crop-no-rectangles", lambda: examples.augmented_crop(IMAGE, []), ["augmented_crop: rectangles"]),
    ("collect-no-indices", lambda: examples.collect({"FCN": FCN()}, None, indices=[]), ["collect: indices"]),
    ("collect-no-models", lambda: examples.collect({}, None), ["collect: models", "empty dict"]),
    ("explorer-fcn", lambda: explorers.attention_explorer(FCN(), None), ["attention_explorer", "expected an AGN"]),
    ("summary-fcn", lambda: examples.attention_summary(FCN(), None), ["attention_summary: model", "FCN"]),
    ("alpha-scales-fcn", lambda: figures.draw_alpha_scales(FCN(), None), ["draw_alpha_scales: model"]),
    ("histograms-fcn", lambda: figures.plot_alpha_histograms(FCN(), None), ["plot_alpha_histograms: model"]),
    ("gates-off-fcn", lambda: switch_gates(FCN(), "ones", 1).__enter__(), ["switch_gates", "expected an AGN"]),
    ("alpha-maps-fcn", lambda: attention_maps(FCN(), np.zeros((3, 64, 64), np.float32)), ["attention_maps: model"]),
    ("sweep-empty", lambda: figures.plot_jaccard_sweep({}), ["plot_jaccard_sweep: results", "empty dict"]),
    ("history-empty", lambda: figures.plot_history({}), ["plot_history: histories"]),
    ("seed-spread-empty", lambda: figures.plot_seed_spread({}), ["plot_seed_spread: accuracies"]),
    ("ablations-empty", lambda: examples.gate_ablations({}, None), ["gate_ablations: models"]),
]


@pytest.mark.parametrize("call,needles", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_a_wrong_argument_is_one_line(call, needles):
    with pytest.raises(InputError) as raised:
        call()
    message = str(raised.value)
    assert "\n" not in message and all(needle in message for needle in needles), message


def test_text_is_not_a_number_in_the_self_checks(capsys):
    assert not check_iou("0.5").ok and "expected a number" in capsys.readouterr().out
    assert check_iou(0.5).ok


def test_a_view_whose_first_draw_fails_shows_its_own_error(monkeypatch, capsys):
    def broken(self, **values):
        raise ValueError("the grasp is outside the image")

    monkeypatch.setattr(explorers.GraspExplorer, "update", broken)
    view = explorers.grasp_explorer(IMAGE, GRASP)
    bundle = view._repr_mimebundle_()
    assert "image/png" not in bundle and "savefig" not in bundle["text/plain"]
    assert bundle["text/plain"] == "GraspExplorer could not draw: ValueError: the grasp is outside the image"
