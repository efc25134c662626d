"""What the gates attend to: α inside the labels vs elsewhere, checked against a model whose α is known;
the gates switched for ablations, and the ablation tables of notebook 04."""

import contextlib
import json

import numpy as np
import pytest
import torch

from agn_lite.analysis.alpha import alpha_statistics, inside_mask, rectangles_on_grid
from agn_lite.cornell import find_cornell_samples
from agn_lite.data import GraspDataset
from agn_lite.grasp import GraspRectangle
from agn_lite.lessons import examples
from agn_lite.models import AGN, FCN, switch_gates


class BrightnessGates(torch.nn.Module):
    """A stand-in AGN whose α is the input's brightness (the painted labels are white): α is known exactly."""

    gate1 = gate2 = True

    def __init__(self):
        super().__init__()
        self.dummy = torch.nn.Parameter(torch.zeros(1))

    def forward(self, x, return_attention=False):
        bright = (x.mean(1, keepdim=True) > 0.2).float() * 0.8 + 0.1  # 0.9 on the white labels, 0.1 elsewhere
        alphas = {2: torch.nn.functional.avg_pool2d(bright, 8), 1: torch.nn.functional.avg_pool2d(bright, 4)}
        return x, alphas


def test_alpha_statistics_against_an_independent_count(tiny_dataset):
    dataset = GraspDataset(find_cornell_samples(tiny_dataset))
    stats = alpha_statistics(BrightnessGates(), dataset, batch_size=5)
    model = BrightnessGates()
    inside_sum = inside_n = out_sum = out_n = 0.0
    for i in range(len(dataset)):  # the same numbers, one image at a time and with masks drawn at full size
        x, _, corners = dataset[i]
        alpha1 = model(x[None])[1][1][0, 0].numpy()
        full = inside_mask([GraspRectangle(c) for c in corners.numpy()], (224, 224))
        inside = full.reshape(56, 4, 56, 4).mean(axis=(1, 3)) > 0.5
        inside_sum += alpha1[inside].sum()
        inside_n += inside.sum()
        out_sum += alpha1[~inside].sum()
        out_n += (~inside).sum()
    assert stats["gate1"]["inside"] == pytest.approx(inside_sum / inside_n, rel=1e-6)
    assert stats["gate1"]["elsewhere"] == pytest.approx(out_sum / out_n, rel=1e-6)
    assert stats["gate1"]["ratio"] > 3 and stats["gate2"]["ratio"] > 3  # the labels are bright: α is high there


def test_a_model_without_gates_has_no_statistics(tiny_dataset):
    assert alpha_statistics(FCN(), GraspDataset(find_cornell_samples(tiny_dataset))) == {}


def test_mean_gates_keep_the_scale_that_ones_gates_change():
    torch.manual_seed(0)
    model = AGN().eval()
    x = torch.randn(1, 3, 64, 64)
    with torch.no_grad():
        _, alphas = model(x, return_attention=True)
        with switch_gates(model, "mean", 1, 2):
            _, means = model(x, return_attention=True)
    # gate 2 sees the same inputs either way; gate 1's inputs change downstream of gate 2, so only its scale is checked
    assert np.allclose(means[2].numpy(), alphas[2].mean().numpy(), atol=1e-6)
    assert np.allclose(means[1].numpy(), means[1].mean().numpy(), atol=1e-6)


def test_rectangles_on_grid_line_up_with_the_cells_they_cover():
    # image pixels 8..23 (centres) in x and 4..11 in y: alpha1's cells 2..5 and 1..2 (a cell covers 4 x 4 pixels)
    box = GraspRectangle([[7.5, 3.5], [23.5, 3.5], [23.5, 11.5], [7.5, 11.5]])
    (moved,) = rectangles_on_grid([box], (224, 224), (56, 56))
    on_grid = inside_mask([moved], (56, 56))
    assert np.argwhere(on_grid).min(axis=0).tolist() == [1, 2] and np.argwhere(on_grid).max(axis=0).tolist() == [2, 5]
    full = inside_mask([box], (224, 224)).reshape(56, 4, 56, 4).mean(axis=(1, 3)) > 0.5
    assert np.array_equal(on_grid, full)  # the same cells as the image's mask pooled onto the grid
    assert np.allclose(rectangles_on_grid([box], (224, 224), (224, 224))[0].corners, box.corners)
    # pixel centres line up: cell (row 5, col 10) of alpha1 covers pixels 40..43 x 20..23, centred on (41.5, 21.5)
    centred = GraspRectangle(box.corners - box.center + [41.5, 21.5])
    assert np.allclose(rectangles_on_grid([centred], (224, 224), (56, 56))[0].center, [10, 5])
    assert np.allclose(rectangles_on_grid([centred], (224, 224), (28, 28))[0].center, [4.75, 2.25])


def test_gate_ablations_evaluate_each_setting_and_restore_the_gates(monkeypatch):
    seen, active = [], {}

    @contextlib.contextmanager
    def recording_switch(model, mode, *gates):  # stands in for models.switch_gates: records what is switched
        active[id(model)] = (mode, gates)
        yield model
        del active[id(model)]

    def fake_evaluate(model, dataset):
        seen.append(active[id(model)])
        return {"accuracy": {"0.25": 0.5 if active[id(model)][0] is None else 0.25}}

    monkeypatch.setattr(examples, "switch_gates", recording_switch)
    monkeypatch.setattr(examples, "evaluate_model", fake_evaluate)
    rows = examples.gate_ablations({"A": object(), "B": object()}, dataset=None)
    assert [r[0] for r in rows] == [label for label, _, _ in examples.GATE_ABLATIONS]
    assert seen[::2] == [(mode, gates) for _, mode, gates in examples.GATE_ABLATIONS]
    assert rows[0] == ["as trained (both gates attend)", 50.0, 50.0] and rows[1][1:] == [25.0, 25.0]
    assert active == {}  # every switch undone


def test_reproduced_gate_ablations_read_the_shipped_run(tmp_path):
    def scored(accuracy):
        return {"accuracy": {"0.25": accuracy}}

    run = {"accuracy": {"gt_centre": scored(0.9)}, "gates_mean": scored(0.7), "gates_ones": scored(0.3)}
    fake = {"runs": {"fcn_seed0": {}, "agn_seed0": run | {"alpha": {"gate1": {"ratio": 0.4}, "gate2": {"ratio": 0.6}}}}}
    path = tmp_path / "results.json"
    path.write_text(json.dumps(fake))
    assert examples.reproduced_gate_ablations(path) == [["agn_seed0", 90.0, 70.0, 30.0, 0.4, 0.6]]  # gated runs only
    rows = {r[0]: r[1:] for r in examples.reproduced_gate_ablations()}
    assert set(rows) == {f"{m}_seed{s}" for m in ("agn", "agn+att") for s in (0, 1, 2)}
    assert all(r[3] < 1 and r[4] < 1 for name, r in rows.items() if name.startswith("agn_"))
    assert all(r[3] > 7 and r[4] > 7 for name, r in rows.items() if name.startswith("agn+att"))
