"""The networks: AGN (the attention-gated FCN), the same FCN without gates, and GG-CNN.

Introduced in notebook 03. Each takes an N×C×H×W image batch and returns N×4×H×W grasp
maps, channels (quality, cos 2θ, sin 2θ, width/150), linear as in GG-CNN. The AGN::

    x  C×H×W
    enc1  conv 3×3 stride 2, C→8     H/2
    enc2  sep 3×3 stride 2, 8→16     H/4  ------------------------------ f2 ------.
    enc3  sep 3×3 stride 2, 16→24    H/8  ------------- f3 -------.               |
    enc4  sep 3×3 stride 2, 24→32    H/16                         |               |
    mid   sep 3×3 dilation 2, 32→32  H/16                         v               |
    up ×2 (bilinear) --------------- g3 (32 ch) ----------> [gate2] --> f3·α2     |
    dec3  sep 3×3 on cat(g3, f3·α2), 56→24   H/8                                  v
    up ×2 (bilinear) --------------- g2 (24 ch) ------------------------> [gate1] --> f2·α1
    dec2  sep 3×3 on cat(g2, f2·α1), 40→16   H/4
    head  conv 1×1 16→4, then up ×4 (bilinear)  -->  maps 4×H×W

"sep" (:func:`_separable`) is a depthwise 3×3 convolution (one filter per channel)
followed by a 1×1 convolution that mixes the channels: several times fewer weights than
a full 3×3 convolution, so the paper's ~7k-parameter budget buys more channels and a
wider view. The architecture's measured history is in ``weights/MODEL_CARD.md``.
"""

import contextlib

import torch
import torch.nn as nn
import torch.nn.functional as F

from . import checks
from .data import input_channels
from .errors import InputError

MODEL_NAMES = ("agn", "fcn", "ggcnn")


def _up(t, size):
    return F.interpolate(t, size=size, mode="bilinear", align_corners=False)


class AttentionGate(nn.Module):
    """Additive attention gate (the paper's Eq. 2-3): ``α = sigmoid(ψ(ReLU(W_g·g + W_x·f)))``.

    ``forward(f, g)`` returns ``(f·α, α)``, α of shape N×1×h×w: f is the skip feature
    from the encoder, g the gating signal from the decoder one level coarser, resampled
    to f's grid first when their sizes differ. :func:`switch_gates` replaces α for
    ablations.
    """

    def __init__(self, skip_channels, gate_channels, inter_channels):
        super().__init__()
        self.W_x = nn.Conv2d(skip_channels, inter_channels, 1, bias=False)
        self.W_g = nn.Conv2d(gate_channels, inter_channels, 1)
        self.psi = nn.Conv2d(inter_channels, 1, 1)

    def forward(self, f, g):
        if g.shape[-2:] != f.shape[-2:]:
            g = _up(g, f.shape[-2:])
        alpha = torch.sigmoid(self.psi(F.relu(self.W_g(g) + self.W_x(f))))
        return f * alpha, alpha


SWITCHES = ("ones", "mean")


@contextlib.contextmanager
def switch_gates(model, mode, *which):
    """``with switch_gates(agn, "ones", 1, 2): ...`` runs the AGN with those gates' α replaced.

    ``None``: α as trained (nothing replaced). ``"ones"``: α := 1, the gate switched off.
    ``"mean"``: α := its own mean over each image, the fair ablation: the same overall
    scaling of f with no "where" left in it (a trained gate's α averages well below 1, so
    α := 1 also rescales the features).
    Gates are numbered 1 (fine, H/4) and 2 (coarse, H/8); the gates work as trained
    again afterwards, even if the block fails. Notebook 04 and the ablations use it.
    """
    if mode is not None and mode not in SWITCHES:
        raise InputError(f"switch_gates: mode must be None or one of {', '.join(SWITCHES)}; got {mode!r}")
    if which:
        checks.gated(model, "switch_gates: model")
    if not set(which) <= {1, 2}:
        raise InputError(f"switch_gates: gates are numbered 1 and 2; got {which}")

    def replace_alpha(gate, inputs, output):  # a forward hook: its return value replaces the gate's output
        f, alpha = inputs[0], output[1]
        alpha = torch.ones_like(alpha) if mode == "ones" else alpha.mean(dim=(2, 3), keepdim=True).expand_as(alpha)
        return f * alpha, alpha

    hooks = [getattr(model, f"gate{k}").register_forward_hook(replace_alpha) for k in which if mode is not None]
    try:
        yield model
    finally:
        for hook in hooks:
            hook.remove()


def _separable(cin, cout, stride=1, dilation=1):
    """Depthwise 3×3 (one filter per channel), pointwise 1×1 (mixing the channels), BatchNorm, ReLU."""
    return nn.Sequential(
        nn.Conv2d(cin, cin, 3, stride, padding=dilation, dilation=dilation, groups=cin, bias=False),
        nn.Conv2d(cin, cout, 1, bias=False),
        nn.BatchNorm2d(cout),
        nn.ReLU(inplace=True),
    )


def _check_input(model, x, multiple=1):
    """Refuse a batch the network cannot take, saying what it expects."""
    name = f"{type(model).__name__}({model.input!r})"
    if x.dim() != 4 or x.shape[1] != model.in_channels:
        raise InputError(f"{name} expects N×{model.in_channels}×H×W input, got shape {tuple(x.shape)}")
    h, w = x.shape[-2:]
    if h % multiple or w % multiple:
        m = multiple
        raise InputError(
            f"input of {h}×{w}: both sides must be divisible by {m} for {name}; "
            f"pad or resize (e.g. to {h // m * m or m}×{w // m * m or m})"
        )


class AGN(nn.Module):
    """Attention Grasping Network: an encoder-decoder FCN whose skips pass attention gates.

    ``model(x)`` returns N×4×H×W maps (H and W multiples of 16);
    ``model(x, return_attention=True)`` returns ``(maps, alphas)``, alphas a dict
    ``{1: α1 (H/4), 2: α2 (H/8)}`` keyed by gate number (empty for the FCN).
    ``upsample=False`` stops before the last, parameter-free upsampling: the maps on the
    H/4 grid (``output_stride``), which training compares with pooled targets.
    """

    stride = 16  # four stride-2 layers
    output_stride = 4  # the maps of upsample=False are this many times coarser than the input

    def __init__(self, input="rgb", attention=True):
        super().__init__()
        self.input, self.attention, self.in_channels = input, attention, input_channels(input)
        # BatchNorm: without it the net did not learn angles within the CPU budget (model card).
        self.enc1 = nn.Sequential(  # strided from the start: full-resolution layers would dominate the time
            nn.Conv2d(self.in_channels, 8, 3, 2, padding=1, bias=False), nn.BatchNorm2d(8), nn.ReLU(inplace=True)
        )
        self.enc2 = _separable(8, 16, stride=2)
        self.enc3 = _separable(16, 24, stride=2)
        self.enc4 = _separable(24, 32, stride=2)
        self.mid = _separable(32, 32, dilation=2)  # dilation: a wider view, no extra weights
        self.dec3 = _separable(32 + 24, 24)
        self.dec2 = _separable(24 + 16, 16)
        self.head = nn.Conv2d(16, 4, 1)
        # The FCN has no gates at all (not disabled ones), so it has fewer parameters.
        self.gate2 = AttentionGate(24, 32, 8) if attention else None
        self.gate1 = AttentionGate(16, 24, 8) if attention else None

    def forward(self, x, return_attention=False, upsample=True):
        _check_input(self, x, self.stride)
        alphas = {}
        f2 = self.enc2(self.enc1(x))
        f3 = self.enc3(f2)
        g3 = _up(self.mid(self.enc4(f3)), f3.shape[-2:])  # upsampled once: gating signal and decoder input
        if self.gate2 is not None:
            f3, alphas[2] = self.gate2(f3, g3)
        d3 = self.dec3(torch.cat([g3, f3], 1))
        g2 = _up(d3, f2.shape[-2:])
        if self.gate1 is not None:
            f2, alphas[1] = self.gate1(f2, g2)
        d2 = self.dec2(torch.cat([g2, f2], 1))
        maps = self.head(d2)  # a 1×1 conv commutes with bilinear upsampling: apply it on 16× fewer pixels
        if upsample:
            maps = _up(maps, x.shape[-2:])
        return (maps, alphas) if return_attention else maps


class FCN(AGN):
    """The paper's "model without attention": :class:`AGN` with plain skips (no gates)."""

    def __init__(self, input="rgb"):
        super().__init__(input, attention=False)


class GGCNN(nn.Module):
    """GG-CNN (Morrison et al.), re-implemented from its published description: the baseline.

    Six convolutions (9×9 s3, 5×5 s2, 3×3 s2 down; the same transposed, up) and four 2×2
    heads. The layers return exactly H×W for multiples of 12; other inputs are padded
    (edge-replicate, bottom and right) and the maps cropped back, so pixel (i, j) of the
    output always belongs to pixel (i, j) of the input. Its maps are full-size, so
    ``upsample`` (kept so that every network is called alike) changes nothing.
    """

    output_stride = 1

    def __init__(self, input="depth"):
        super().__init__()
        self.input, self.in_channels = input, input_channels(input)
        self.features = nn.Sequential(
            nn.Conv2d(self.in_channels, 32, 9, 3, padding=3),
            nn.ReLU(inplace=True),
            nn.Conv2d(32, 16, 5, 2, padding=2),
            nn.ReLU(inplace=True),
            nn.Conv2d(16, 8, 3, 2, padding=1),
            nn.ReLU(inplace=True),
            nn.ConvTranspose2d(8, 8, 3, 2, padding=1, output_padding=1),
            nn.ReLU(inplace=True),
            nn.ConvTranspose2d(8, 16, 5, 2, padding=2, output_padding=1),
            nn.ReLU(inplace=True),
            nn.ConvTranspose2d(16, 32, 9, 3, padding=3, output_padding=1),
            nn.ReLU(inplace=True),
        )
        self.heads = nn.ModuleList(nn.Conv2d(32, 1, 2) for _ in range(4))  # four separate heads, as published

    def forward(self, x, return_attention=False, upsample=True):
        _check_input(self, x)
        h, w = x.shape[-2:]
        if h % 12 or w % 12:
            x = F.pad(x, (0, -w % 12, 0, -h % 12), mode="replicate")
        z = self.features(x)
        maps = torch.cat([head(z) for head in self.heads], 1)[..., :h, :w]
        return (maps, {}) if return_attention else maps


def build_model(name, input="rgb"):
    """A fresh ``"agn"``, ``"fcn"`` or ``"ggcnn"`` for ``input`` in INPUT_CHANNELS."""
    classes = {"agn": AGN, "fcn": FCN, "ggcnn": GGCNN}
    if str(name).lower() not in classes:
        raise InputError(f"unknown model {name!r}; choose one of {', '.join(MODEL_NAMES)}")
    return classes[str(name).lower()](input=input)


def count_parameters(model):
    """Number of learnable (``requires_grad``) parameters."""
    return sum(p.numel() for p in model.parameters() if p.requires_grad)
