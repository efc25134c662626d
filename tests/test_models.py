"""Tests for agn_lite.models: shapes, parameter counts, the gate equation, errors."""

import pytest
import torch
import torch.nn.functional as F

from agn_lite.errors import InputError
from agn_lite.models import (AGN, FCN, GGCNN, INPUT_CHANNELS, MODEL_NAMES, AttentionGate,
                             build_model, count_parameters)

SIZES = [(224, 224), (96, 128)]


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
            assert [a.shape for a in alphas] == [(1, 1, h // 4, w // 4), (1, 1, h // 2, w // 2)]
            for a in alphas:
                assert a.min() > 0 and a.max() < 1
        else:
            assert alphas == []
    with torch.no_grad():  # the plain call returns the same maps
        assert torch.equal(model(x), maps)


def test_ggcnn_odd_sizes():
    model = GGCNN("depth").eval()
    with torch.no_grad():
        for h, w in [(48, 36), (100, 61), (13, 25)]:
            assert model(torch.randn(1, 1, h, w)).shape == (1, 4, h, w)


def test_parameter_counts():
    agn, fcn = AGN("rgb"), FCN("rgb")
    assert 6390 <= count_parameters(agn) <= 7810
    assert _gate_params(agn) > 0 and _gate_params(fcn) == 0
    for mode in INPUT_CHANNELS:
        agn, fcn = AGN(mode), FCN(mode)
        assert count_parameters(fcn) == count_parameters(agn) - _gate_params(agn)
    assert count_parameters(GGCNN("depth")) == 62420
    assert count_parameters(build_model("ggcnn", "depth")) == 62420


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


def test_disabled_gate_is_identity_and_matches_fcn():
    torch.manual_seed(2)
    gate = AttentionGate(8, 8, 4)
    gate.enabled = False
    f = torch.randn(1, 8, 6, 6)
    out, alpha = gate(f, torch.randn(1, 8, 3, 3))
    assert torch.equal(out, f) and torch.equal(alpha, torch.ones(1, 1, 6, 6))

    agn, fcn = AGN("rgb").eval(), FCN("rgb").eval()
    missing = fcn.load_state_dict(agn.state_dict(), strict=False)
    assert missing.missing_keys == [] and all("gate" in k for k in missing.unexpected_keys)
    for m in agn.modules():
        if isinstance(m, AttentionGate):
            m.enabled = False
    x = torch.randn(1, 3, 64, 96)
    with torch.no_grad():
        maps, alphas = agn(x, return_attention=True)
        torch.testing.assert_close(maps, fcn(x))
        assert all(torch.equal(a, torch.ones_like(a)) for a in alphas) and len(alphas) == 2


@pytest.mark.parametrize("cls", [AGN, FCN])
def test_non_divisible_size_raises(cls):
    model = cls()
    with pytest.raises(InputError, match="divisible by 8"):
        model(torch.randn(1, 3, 100, 96))
    with pytest.raises(InputError, match="divisible by 8"):
        model(torch.randn(1, 3, 96, 225))
    assert model.stride == 8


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
    from agn_lite.inference import fold_batchnorm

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
