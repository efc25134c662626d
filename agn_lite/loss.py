"""The training losses (notebook 03): the grasp-map loss and the kit's optional attention loss.

* :func:`grasp_loss` -- GG-CNN's loss, the sum over the 4 maps of their mean squared
  error, with the pixels inside a grasp counted ``positive_weight`` times.
* :func:`attention_loss` -- **the kit's extension, not the paper's method**: binary
  cross-entropy pulling each gate's α towards 1 near the labelled grasps, 0 elsewhere.

Both take outputs on a coarser grid than the targets (the AGN is trained on its H/4 maps,
before the final upsampling): targets are then averaged down to the output's grid.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

ATTENTION_RADIUS = 15  # px: how far around a grasp centre α is asked to be high


def _to_grid(targets: torch.Tensor, size) -> torch.Tensor:
    """``targets`` (N x C x H x W) averaged down to ``size`` (an integer factor of H, W)."""
    factor = targets.shape[-1] // size[-1]
    if factor == 1 and targets.shape[-2:] == tuple(size):
        return targets
    if factor < 1 or targets.shape[-2] != size[-2] * factor or targets.shape[-1] != size[-1] * factor:
        raise ValueError(f"targets of {tuple(targets.shape[-2:])} cannot be averaged down to {tuple(size)}")
    return F.avg_pool2d(targets, factor)


def grasp_loss(output: torch.Tensor, targets: torch.Tensor, positive_weight: float = 1.0) -> torch.Tensor:
    """The sum over the 4 maps of their mean squared error, grasp pixels counted ``positive_weight`` times.

    Grasp pixels (target quality > 0) are a few % of a crop: with plain MSE (1) a small
    network on a short budget learns "no grasp anywhere" first.
    """
    targets = _to_grid(targets, output.shape[-2:])
    weight = 1.0 + (positive_weight - 1.0) * (targets[:, :1] > 0)
    return (weight * (output - targets) ** 2).mean(dim=(0, 2, 3)).sum()


def attention_target(quality: torch.Tensor, size, input_width: int, radius: float = ATTENTION_RADIUS) -> torch.Tensor:
    """Where α should be 1: the grasp centres (target quality > 0) dilated by ``radius`` input pixels.

    ``quality`` is the N x 1 target quality map on any grid that α's grid (``size``)
    divides; ``input_width`` is the network input's width in pixels, which fixes the
    scale. Returns an N x 1 x ``size`` tensor of 0s and 1s.
    """
    grasps = (_to_grid(quality, size) > 0).float()
    r = max(1, round(radius * size[-1] / input_width))  # the radius in α's cells
    return F.max_pool2d(grasps, 2 * r + 1, stride=1, padding=r)


def attention_loss(alphas, quality: torch.Tensor, input_width: int, radius: float = ATTENTION_RADIUS) -> torch.Tensor:
    """Mean over the gates (``alphas``, the model's ``{gate: α}``) of the BCE between α and :func:`attention_target`.

    ``train --attention-loss W`` adds W times this to the grasp loss; no gates (FCN,
    GG-CNN) gives 0.
    """
    if not alphas:
        return quality.new_zeros(())
    losses = [
        F.binary_cross_entropy(a.clamp(1e-6, 1 - 1e-6), attention_target(quality, a.shape[-2:], input_width, radius))
        for a in alphas.values()
    ]
    return torch.stack(losses).mean()
