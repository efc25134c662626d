"""What the gates attend to: α inside the labels vs elsewhere, checked against a model whose α is known."""

import numpy as np
import pytest
import torch

from agn_lite.attention import alpha_statistics, gate_mode, gates_off, inside_mask
from agn_lite.cornell import find_cornell_samples
from agn_lite.data import GraspDataset
from agn_lite.grasp import GraspRectangle
from agn_lite.models import AGN, FCN


class BrightnessGates(torch.nn.Module):
    """A stand-in AGN whose α is the input's brightness (the painted labels are white): α is known exactly."""

    gate1 = gate2 = True

    def __init__(self):
        super().__init__()
        self.dummy = torch.nn.Parameter(torch.zeros(1))

    def forward(self, x, return_attention=False):
        bright = (x.mean(1, keepdim=True) > 0.2).float() * 0.8 + 0.1  # 0.9 on the white labels, 0.1 elsewhere
        alphas = [torch.nn.functional.avg_pool2d(bright, 8), torch.nn.functional.avg_pool2d(bright, 4)]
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


def test_gate_mode_switches_and_restores_even_after_an_error():
    model = AGN()
    with gate_mode(model, "mean", 2):
        assert model.gate2.mode == "mean" and model.gate1.mode == "attend"
    with pytest.raises(RuntimeError), gates_off(model, 1, 2):
        assert not model.gate1.enabled and not model.gate2.enabled
        raise RuntimeError
    assert model.gate1.mode == model.gate2.mode == "attend"


def test_mean_gates_keep_the_scale_that_ones_gates_change():
    torch.manual_seed(0)
    model = AGN().eval()
    x = torch.randn(1, 3, 64, 64)
    with torch.no_grad():
        _, (alpha2, alpha1) = model(x, return_attention=True)
        with gate_mode(model, "mean", 1, 2):
            _, (mean2, mean1) = model(x, return_attention=True)
    assert np.allclose(mean1.unique().numpy(), alpha1.mean().numpy(), atol=1e-6)
    assert np.allclose(mean2.unique().numpy(), alpha2.mean().numpy(), atol=1e-6)
