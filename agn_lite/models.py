"""The networks: AGN (attention-gated FCN), the same FCN without gates, and GG-CNN.

Notebook 03 (``03_fcn_vs_attention.ipynb``) introduces these classes. All three take an
N×C×H×W image batch and return N×4×H×W per-pixel grasp maps, channels in the order
(quality, cos 2θ, sin 2θ, width/150). Outputs are linear (no sigmoid), as in GG-CNN.

AGN (default RGB input: 7,262 learnable parameters; the paper says ~7.1k)::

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

"sep" is a depthwise-separable convolution (:func:`_separable`): a 3×3 filter per
channel, then a 1×1 conv mixing the channels -- about 9× fewer weights than a full 3×3
conv, so the 7k budget buys 2-4× more channels and a receptive field of 143 px (each
output pixel sees a 143 × 143 window: wider than the widest grasp). BatchNorm and ReLU
follow every conv block. Each gate (:class:`AttentionGate`) takes the skip feature f (from the encoder) and the gating
signal g (the decoder feature one level coarser, upsampled to f's grid) and scales every
skip pixel by α in (0, 1); the alphas come back coarse to fine, [α2 (H/8), α1 (H/4)].
:class:`FCN` is the same network with the two gates removed (the skip goes straight
into the concatenation): 6,460 parameters for RGB, i.e. AGN minus the gates' 465 + 337.
:class:`GGCNN` re-implements Morrison et al.'s GG-CNN (62,420 parameters for depth
input) as the baseline.

Why this layout (measured, see ``agn_lite/weights/MODEL_CARD.md``): the kit's first AGN
(full 3×3 convs, 8-16 channels, decoder up to H/2) reached 40-68% over three seeds on
the synthetic test split and spent most of each training step at H/2; this one reached
70-76% at the same budget, in about 60% of the time per step.
"""

import torch
import torch.nn as nn
import torch.nn.functional as F

from .data import INPUT_CHANNELS
from .device import use_threads
from .errors import InputError

use_threads()  # the kit's CPU thread policy, wherever its networks run (commands, notebooks, tests)

MODEL_NAMES = ("agn", "fcn", "ggcnn")


def _channels(mode):
    if mode not in INPUT_CHANNELS:
        raise InputError(f"unknown input mode {mode!r}; choose one of {', '.join(INPUT_CHANNELS)}")
    return INPUT_CHANNELS[mode]


def _up(t, size):
    return F.interpolate(t, size=size, mode="bilinear", align_corners=False)


class Conv1x1(nn.Conv2d):
    """A 1×1 convolution computed as a matrix product over the channels (same weights, same result).

    On thin feature maps a CPU's convolution kernels are several times slower than a
    matmul; on the channels-last layout used in training (N×H×W×C in memory) the
    product needs no copy at all.
    """

    def __init__(self, cin, cout, bias=True):
        super().__init__(cin, cout, 1, bias=bias)

    def forward(self, x):
        y = F.linear(x.permute(0, 2, 3, 1), self.weight.flatten(1), self.bias)  # N×H×W×C @ C×O
        return y.permute(0, 3, 1, 2)


class AttentionGate(nn.Module):
    """Additive attention gate (paper Eq. 2-3): ``α = sigmoid(ψ(ReLU(W_g·g + W_x·f)))``.

    ``forward(f, g)`` returns ``(f * α, α)`` with α of shape N×1×h×w. f is the skip
    feature (the tensor that gets gated); g is the gating signal from the coarser
    decoder level. *g* is the one resampled: bilinearly to f's h×w, before W_g (the gate
    does it when the sizes differ). W_x is a 1×1 conv without bias, W_g and ψ are 1×1
    convs with bias (ψ's bias is b_ψ).

    ``mode`` switches the gate for experiments (notebook 04): ``"attend"`` (trained
    behaviour), ``"ones"`` (α := 1, the gate switched off; ``enabled = False`` is the
    same) or ``"mean"`` (α := its own mean over the image: the same overall scaling of
    f, with no "where" left in it -- the fair ablation, since a trained gate's α
    averages well below 1 and α := 1 also rescales the features).
    """

    MODES = ("attend", "ones", "mean")

    def __init__(self, skip_channels, gate_channels, inter_channels):
        super().__init__()
        self.W_x = Conv1x1(skip_channels, inter_channels, bias=False)
        self.W_g = Conv1x1(gate_channels, inter_channels)
        self.psi = Conv1x1(inter_channels, 1)
        self.mode = "attend"

    @property
    def enabled(self) -> bool:
        """False when the gate is switched off (``mode == "ones"``)."""
        return self.mode != "ones"

    @enabled.setter
    def enabled(self, value: bool) -> None:
        self.mode = "attend" if value else "ones"

    def forward(self, f, g):
        if self.mode not in self.MODES:
            raise InputError(f"gate mode must be one of {', '.join(self.MODES)}; got {self.mode!r}")
        if self.mode == "ones":
            return f, f.new_ones(f.shape[0], 1, *f.shape[-2:])
        if g.shape[-2:] != f.shape[-2:]:
            g = _up(g, f.shape[-2:])
        alpha = torch.sigmoid(self.psi(F.relu(self.W_g(g) + self.W_x(f))))
        if self.mode == "mean":
            alpha = alpha.mean(dim=(2, 3), keepdim=True).expand_as(alpha)
        return f * alpha, alpha


def _conv(cin, cout, stride=1):
    # BatchNorm: measured on the synthetic set, the net learns angles within the CPU budget only with it.
    return nn.Sequential(
        nn.Conv2d(cin, cout, 3, stride, padding=1, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True)
    )


def _separable(cin, cout, stride=1, dilation=1):
    """Depthwise 3×3 (one filter per channel), pointwise 1×1 (mixing channels), BatchNorm, ReLU."""
    return nn.Sequential(
        nn.Conv2d(cin, cin, 3, stride, padding=dilation, dilation=dilation, groups=cin, bias=False),
        Conv1x1(cin, cout, bias=False),
        nn.BatchNorm2d(cout),
        nn.ReLU(inplace=True),
    )


class AGN(nn.Module):
    """Attention Grasping Network: an encoder-decoder FCN with attention-gated skips.

    See the module docstring for the layer diagram. Input sides must be divisible by
    ``stride`` (16). ``model(x)`` returns N×4×H×W maps; ``model(x, return_attention=True)``
    returns ``(maps, alphas)`` with alphas ``[α2 (H/8×W/8), α1 (H/4×W/4)]``, coarse to
    fine. ``upsample=False`` returns the maps before the last, parameter-free bilinear
    upsampling, at H/4×W/4 (training compares those with targets drawn on that grid:
    16× fewer pixels). Parameters: 7,262 (rgb), 7,118 (depth), 7,334 (rgbd); with
    ``attention=False`` (= :class:`FCN`) 802 fewer: 6,460 / 6,316 / 6,532. BatchNorm uses
    its running statistics in eval mode, so batch 1 at inference is fine.
    """

    stride = 16
    output_stride = 4  # the maps of ``upsample=False`` are this many times coarser than the input

    def __init__(self, input="rgb", attention=True):
        super().__init__()
        self.input, self.attention = input, attention
        self.in_channels = _channels(input)
        # Strided from the first conv: full-resolution layers would dominate the run time.
        self.enc1 = _conv(self.in_channels, 8, stride=2)
        self.enc2 = _separable(8, 16, stride=2)
        self.enc3 = _separable(16, 24, stride=2)
        self.enc4 = _separable(24, 32, stride=2)
        self.mid = _separable(32, 32, dilation=2)  # dilation: wider receptive field, no extra weights
        self.dec3 = _separable(32 + 24, 24)
        self.dec2 = _separable(24 + 16, 16)
        self.head = Conv1x1(16, 4)
        # FCN: no gates at all (not merely disabled ones), so it has fewer parameters.
        self.gate2 = AttentionGate(24, 32, 8) if attention else None
        self.gate1 = AttentionGate(16, 24, 8) if attention else None

    def _check(self, x):
        name = type(self).__name__
        if x.dim() != 4 or x.shape[1] != self.in_channels:
            raise InputError(
                f"{name}({self.input!r}) expects N×{self.in_channels}×H×W input, got shape {tuple(x.shape)}"
            )
        h, w = x.shape[-2:]
        s = self.stride
        if h % s or w % s:
            raise InputError(
                f"input of {h}×{w}: both sides must be divisible by {s} for {name}; "
                f"pad or resize (e.g. to {h // s * s or s}×{w // s * s or s})"
            )

    def _skip(self, gate, f, g, alphas):
        if gate is None:
            return f
        f, alpha = gate(f, g)
        alphas.append(alpha)
        return f

    def forward(self, x, return_attention=False, upsample=True):
        self._check(x)
        alphas = []
        f2 = self.enc2(self.enc1(x))
        f3 = self.enc3(f2)
        g3 = _up(self.mid(self.enc4(f3)), f3.shape[-2:])  # upsampled once: gate signal and decoder input
        d3 = self.dec3(torch.cat([g3, self._skip(self.gate2, f3, g3, alphas)], 1))
        g2 = _up(d3, f2.shape[-2:])
        d2 = self.dec2(torch.cat([g2, self._skip(self.gate1, f2, g2, alphas)], 1))
        # A 1×1 conv commutes with bilinear upsampling, so apply it first on 16× fewer pixels.
        maps = self.head(d2)
        if upsample:  # training skips it: the loss compares the H/4 maps (see loss.py)
            maps = _up(maps, x.shape[-2:])
        return (maps, alphas) if return_attention else maps


class FCN(AGN):
    """The paper's "model without attention": :class:`AGN` with identity skips (no gates)."""

    def __init__(self, input="rgb"):
        super().__init__(input, attention=False)


class GGCNN(nn.Module):
    """GG-CNN (Morrison et al.), re-implemented from its published description.

    conv 9×9 s3 → 32, 5×5 s2 → 16, 3×3 s2 → 8, transposed 3×3 s2 → 8, 5×5 s2 → 16,
    9×9 s3 → 32 (ReLU after each), then four 2×2 conv heads 32 → 1. Parameters: 62,420
    (depth), 67,604 (rgb), 70,196 (rgbd). The layer arithmetic returns exactly H×W when
    both sides are multiples of 12; other inputs are edge-replicate padded at the bottom
    and right up to the next multiple of 12 and the maps cropped back, so the output is
    always exactly H×W and pixel (i, j) of the output still belongs to pixel (i, j) of
    the input. ``return_attention=True`` gives ``(maps, [])``.
    """

    output_stride = 1  # its maps are always full-size

    def __init__(self, input="depth"):
        super().__init__()
        self.input = input
        self.in_channels = _channels(input)
        c = self.in_channels
        self.features = nn.Sequential(
            nn.Conv2d(c, 32, 9, 3, padding=3),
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
        # Four separate heads, as published (same count as one 2×2 conv with 4 outputs).
        self.heads = nn.ModuleList(nn.Conv2d(32, 1, 2) for _ in range(4))

    def forward(self, x, return_attention=False, upsample=True):  # upsample: AGN's option; GG-CNN is full-size
        if x.dim() != 4 or x.shape[1] != self.in_channels:
            raise InputError(
                f"GGCNN({self.input!r}) expects N×{self.in_channels}×H×W input, got shape {tuple(x.shape)}"
            )
        h, w = x.shape[-2:]
        ph, pw = -h % 12, -w % 12
        if ph or pw:
            x = F.pad(x, (0, pw, 0, ph), mode="replicate")
        z = self.features(x)
        maps = torch.cat([head(z) for head in self.heads], 1)[..., :h, :w]
        return (maps, []) if return_attention else maps


def build_model(name, input="rgb"):
    """Return a fresh ``"agn"``, ``"fcn"`` or ``"ggcnn"`` for ``input`` in INPUT_CHANNELS."""
    classes = {"agn": AGN, "fcn": FCN, "ggcnn": GGCNN}
    key = str(name).lower()
    if key not in classes:
        raise InputError(f"unknown model {name!r}; choose one of {', '.join(MODEL_NAMES)}")
    return classes[key](input=input)


def count_parameters(model):
    """Number of learnable (``requires_grad``) parameters."""
    return sum(p.numel() for p in model.parameters() if p.requires_grad)
