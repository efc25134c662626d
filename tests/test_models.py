"""Tests for agn_lite.models: shapes, parameter counts, the gate equation, errors."""

import pytest
import torch
import torch.nn.functional as F
from torch import nn

from agn_lite.data import INPUT_CHANNELS
from agn_lite.errors import InputError
from agn_lite.inference import fold_batchnorm
from agn_lite.models import AGN, FCN, GGCNN, MODEL_NAMES, AttentionGate, build_model, count_parameters, switch_gates

SIZES = [(224, 224), (96, 128)]  # multiples of the AGN's stride, 16


def _gate_params(model):
    return sum(count_parameters(m) for m in model.modules() if isinstance(m, AttentionGate))


@pytest.mark.parametrize("name", MODEL_NAMES)
@pytest.mark.parametrize("mode", list(INPUT_CHANNELS))
def test_output_shapes(name, mode):
    torch.manual_seed(0)
    model = build_model(name, mode).eval()
    for h, w in SIZES:
        x = torch.randn(1, INPUT_CHANNELS[mode], h, w)
        with torch.no_grad():
            maps, alphas = model(x, return_attention=True)
        assert maps.shape == (1, 4, h, w)
        if name == "agn":
            assert {k: a.shape for k, a in alphas.items()} == {2: (1, 1, h // 8, w // 8), 1: (1, 1, h // 4, w // 4)}
            for a in alphas.values():
                assert a.min() > 0 and a.max() < 1
        else:
            assert alphas == {}
    with torch.no_grad():  # the plain call returns the same maps
        assert torch.equal(model(x), maps)


def test_ggcnn_odd_sizes():
    model = GGCNN("depth").eval()
    with torch.no_grad():
        for h, w in [(48, 36), (100, 61), (13, 25)]:
            assert model(torch.randn(1, 1, h, w)).shape == (1, 4, h, w)


def _count_from_shapes(model):
    """Learnable parameters worked out from each layer's declared shape, not from its tensors."""
    total = 0
    for m in model.modules():
        if isinstance(m, nn.Conv2d | nn.ConvTranspose2d):  # Conv1x1 is a Conv2d
            kh, kw = m.kernel_size
            total += m.out_channels * (m.in_channels // m.groups) * kh * kw
            total += m.out_channels if m.bias is not None else 0
        elif isinstance(m, nn.BatchNorm2d):
            total += 2 * m.num_features if m.affine else 0  # scale and shift per channel
        else:
            assert not list(m.parameters(recurse=False)), f"no rule for {type(m).__name__}'s parameters"
    return total


def _gate_count(skip, gate, inter):
    """Eq. 2-3: W_x (skip -> inter, no bias), W_g (gate -> inter, bias), psi (inter -> 1, bias)."""
    return skip * inter + (gate * inter + inter) + (inter + 1)


@pytest.mark.parametrize("name", MODEL_NAMES)
@pytest.mark.parametrize("mode", list(INPUT_CHANNELS))
def test_parameter_count_follows_from_the_layer_shapes(name, mode):
    model = build_model(name, mode)
    assert count_parameters(model) == _count_from_shapes(model) > 0


def test_parameter_counts():
    # The exact numbers the docs state (README, AGN's docstring), measured on the built models.
    expected = {"rgb": (7262, 6460), "depth": (7118, 6316), "rgbd": (7334, 6532)}
    for mode, (n_agn, n_fcn) in expected.items():
        agn, fcn = AGN(mode), FCN(mode)
        assert (count_parameters(agn), count_parameters(fcn)) == (n_agn, n_fcn)
        assert count_parameters(fcn) == count_parameters(agn) - _gate_params(agn)
    # The gates' share, from the gate equation and the channels they join (24 | 32 and 16 | 24, 8 between).
    assert _gate_params(AGN()) == _gate_count(24, 32, 8) + _gate_count(16, 24, 8) and _gate_params(FCN()) == 0
    # The paper's ~7.1k, within 10%, for the models as built (AGN and its gate-less twin).
    assert all(abs(count_parameters(m) - 7100) <= 710 for m in (AGN("rgb"), FCN("rgb")))
    assert count_parameters(GGCNN("depth")) == count_parameters(build_model("ggcnn", "depth")) == 62420


def test_count_parameters_learnable_only():
    model = AGN()
    n = count_parameters(model)
    model.head.bias.requires_grad_(False)
    assert count_parameters(model) == n - 4


def test_attention_gate_matches_equation():
    torch.manual_seed(1)
    gate = AttentionGate(8, 16, 4)
    f, g = torch.randn(2, 8, 20, 24), torch.randn(2, 16, 10, 12)
    out, alpha = gate(f, g)
    # Independent computation: resample g to f's grid, then Eq. 2-3 with F.conv2d.
    g_up = F.interpolate(g, size=(20, 24), mode="bilinear", align_corners=False)
    q = F.relu(F.conv2d(g_up, gate.W_g.weight, gate.W_g.bias) + F.conv2d(f, gate.W_x.weight))
    expected_alpha = torch.sigmoid(F.conv2d(q, gate.psi.weight, gate.psi.bias))
    assert gate.W_x.bias is None and gate.W_g.bias is not None and gate.psi.bias is not None
    assert alpha.shape == (2, 1, 20, 24)
    torch.testing.assert_close(alpha, expected_alpha)
    torch.testing.assert_close(out, f * expected_alpha)
    # Same-size gating signal: no resampling needed.
    out2, alpha2 = gate(f, g_up)
    torch.testing.assert_close(alpha2, alpha)


def test_gates_switched_off_give_the_fcn():
    torch.manual_seed(2)
    agn, fcn = AGN("rgb").eval(), FCN("rgb").eval()
    missing = fcn.load_state_dict(agn.state_dict(), strict=False)
    assert missing.missing_keys == [] and all("gate" in k for k in missing.unexpected_keys)
    x = torch.randn(1, 3, 64, 96)
    with torch.no_grad(), switch_gates(agn, "ones", 1, 2):
        maps, alphas = agn(x, return_attention=True)
        torch.testing.assert_close(maps, fcn(x))
        assert len(alphas) == 2 and all(torch.equal(a, torch.ones_like(a)) for a in alphas.values())


@pytest.mark.parametrize("cls", [AGN, FCN])
def test_non_divisible_size_raises(cls):
    model = cls()
    with pytest.raises(InputError, match="divisible by 16"):
        model(torch.randn(1, 3, 104, 96))
    with pytest.raises(InputError, match="divisible by 16"):
        model(torch.randn(1, 3, 96, 225))
    assert model.stride == 16


def test_switch_gates_replaces_alpha_and_restores_it_even_after_an_error():
    torch.manual_seed(6)
    agn = AGN().eval()
    x = torch.randn(2, 3, 64, 64)
    x[1] *= 3  # two images whose α differ: "mean" is each image's own mean, not the batch's
    with torch.no_grad():
        agn.gate2.psi.weight.mul_(20)  # at initialisation α is nearly constant (sd 0.0005); now it varies
        maps, alphas = agn(x, return_attention=True)
        own_means = alphas[2].mean(dim=(2, 3), keepdim=True)
        assert abs(own_means[0] - own_means[1]) > 1e-3
        with switch_gates(agn, "mean", 2):  # gate 2 is the first gate: its inputs are the same as trained
            _, flat = agn(x, return_attention=True)
        torch.testing.assert_close(flat[2], own_means.expand_as(alphas[2]))
        with switch_gates(agn, "ones", 2):
            _, passed = agn(x, return_attention=True)
        assert torch.equal(passed[2], torch.ones_like(alphas[2]))
        assert not torch.equal(passed[1], alphas[1])  # gate 1 sees what the switched gate 2 let through
        with pytest.raises(RuntimeError), switch_gates(agn, "ones", 1, 2):
            raise RuntimeError
        with switch_gates(agn, None, 1, 2):  # None: as trained
            torch.testing.assert_close(agn(x), maps)
        torch.testing.assert_close(agn(x), maps)  # the hooks are gone
    with pytest.raises(InputError, match="None or one of ones, mean"):
        switch_gates(agn, "half", 1).__enter__()
    with pytest.raises(InputError, match="numbered 1 and 2"):
        switch_gates(agn, "ones", 3).__enter__()
    with pytest.raises(InputError, match="expected an AGN"):
        switch_gates(FCN(), "ones", 1).__enter__()


def test_maps_before_the_last_upsampling():
    torch.manual_seed(7)
    model = AGN().eval()
    x = torch.randn(1, 3, 96, 128)
    with torch.no_grad():
        small = model(x, upsample=False)
        assert small.shape == (1, 4, 96 // model.output_stride, 128 // model.output_stride)
        torch.testing.assert_close(F.interpolate(small, size=(96, 128), mode="bilinear", align_corners=False), model(x))
    assert GGCNN.output_stride == 1


def test_wrong_channels_raise():
    with pytest.raises(InputError, match="3"):
        AGN("rgb")(torch.randn(1, 1, 64, 64))
    with pytest.raises(InputError):
        GGCNN("depth")(torch.randn(1, 3, 64, 64))
    with pytest.raises(InputError):
        AGN("rgb")(torch.randn(3, 64, 64))


@pytest.mark.parametrize("name", MODEL_NAMES)
def test_gradients_reach_every_parameter(name):
    torch.manual_seed(3)
    model = build_model(name, "rgb").train()
    model(torch.randn(2, 3, 64, 64)).square().mean().backward()
    for pname, p in model.named_parameters():
        assert p.grad is not None, pname


def test_unknown_names_raise():
    with pytest.raises(InputError, match="agn, fcn, ggcnn"):
        build_model("unet")
    with pytest.raises(InputError, match="rgb, depth, rgbd"):
        build_model("agn", input="rgbx")
    with pytest.raises(InputError):
        GGCNN(input="ir")
    assert isinstance(build_model("AGN"), AGN)
    assert type(build_model("fcn")) is FCN and isinstance(build_model("ggcnn"), GGCNN)


@pytest.mark.parametrize("name", MODEL_NAMES)
def test_eval_deterministic(name):
    torch.manual_seed(4)
    model = build_model(name, "rgb").eval()
    x = torch.randn(1, 3, 96, 128)
    with torch.inference_mode():
        assert torch.equal(model(x), model(x))
    with torch.inference_mode():  # eval mode uses running statistics: an image's maps don't depend on its batch
        batch = torch.cat([x, torch.randn(3, 3, 96, 128)])
        torch.testing.assert_close(model(batch)[:1], model(x), rtol=1e-4, atol=1e-5)


@pytest.mark.parametrize("name", MODEL_NAMES)
def test_folding_batchnorm_keeps_the_outputs(name):
    torch.manual_seed(5)
    model = build_model(name, "rgb")
    with torch.no_grad():  # non-trivial running statistics
        model.train()
        model(torch.randn(4, 3, 96, 96) * 2 + 0.5)
    model.eval()
    folded = fold_batchnorm(model)
    assert not any(isinstance(m, torch.nn.BatchNorm2d) for m in folded.modules())
    assert any(isinstance(m, torch.nn.BatchNorm2d) for m in model.modules()) == (name != "ggcnn")  # a copy
    x = torch.randn(2, 3, 96, 96)
    with torch.inference_mode():
        torch.testing.assert_close(folded(x), model(x), rtol=1e-4, atol=1e-5)
