"""From a trained network to grasps: on a dataset crop or on any full image (notebooks 03-05).

The same three steps everywhere -- :func:`~agn_lite.data.preprocess`, the network,
then :func:`~agn_lite.maps.decode_grasps` (``decode`` + ``detect_grasps``) -- so the
numbers of ``evaluate``, ``predict`` and ``bench`` describe one pipeline.
"""

from __future__ import annotations

import copy

import numpy as np
import torch
from torch.nn.utils.fusion import fuse_conv_bn_eval

from .checkpoint import load_model
from .data import preprocess
from .grasp import Grasp
from .maps import decode_grasps


def network_stride(model: torch.nn.Module) -> int:
    """The factor the input sides must be divisible by (1 for models that take any size)."""
    return int(getattr(model, "stride", 1))


def pad_to_stride(x: np.ndarray, stride: int) -> np.ndarray:
    """A network input (C x H x W) edge-replicated at the bottom and right to sides divisible by ``stride``."""
    height, width = x.shape[-2:]
    return np.pad(x, ((0, 0), (0, -height % stride), (0, -width % stride)), mode="edge")


def fold_batchnorm(model: torch.nn.Module) -> torch.nn.Module:
    """An eval-mode copy of ``model`` ready to deploy: each conv -> BatchNorm pair merged into one conv.

    In eval mode BatchNorm is a fixed per-channel scale and shift, which folds into the
    preceding convolution's weights: the same outputs (to float rounding), one layer less
    to run. The copy's weights are in the channels-last layout, which the CPU's
    convolutions run faster on these thin layers (model card, "Speed settings").
    """
    model = copy.deepcopy(model).eval()
    for module in model.modules():
        if isinstance(module, torch.nn.Sequential):
            for i in range(len(module) - 1):
                conv, norm = module[i], module[i + 1]
                if isinstance(conv, torch.nn.Conv2d) and isinstance(norm, torch.nn.BatchNorm2d):
                    module[i], module[i + 1] = fuse_conv_bn_eval(conv, norm), torch.nn.Identity()
    return model.to(memory_format=torch.channels_last)


@torch.inference_mode()
def predict_maps(model: torch.nn.Module, inputs: torch.Tensor) -> np.ndarray:
    """Run the network on a batch N x C x H x W; return its raw output as numpy N x 4 x H x W."""
    device = next(model.parameters()).device
    return model(inputs.to(device)).float().contiguous().cpu().numpy()  # (a channels-last output is strided)


def grasps_from_output(output: np.ndarray, n: int = 1, **peak_options) -> list[Grasp]:
    """The ``n`` best grasps of one network output (4 x H x W), as ``detect_grasps(*decode(*output))`` finds them."""
    return decode_grasps(*output, n=n, **peak_options)


class GraspDetector:
    """A trained network ready for new images: ``detector(rgb, depth)`` -> best grasps.

    The full frame goes through the (fully convolutional) network, edge-padded to a
    multiple of its stride and cropped back, so any image size works (``predict``).
    """

    def __init__(self, model: torch.nn.Module, input: str = "rgb"):
        self.model, self.input = fold_batchnorm(model), input

    @classmethod
    def from_checkpoint(cls, path, device="cpu") -> GraspDetector:
        model, config = load_model(path, map_location=device)
        return cls(model, config["input"])

    def maps(self, rgb=None, depth=None) -> np.ndarray:
        """The raw 4 x H x W network output for one full image."""
        x = preprocess(rgb, depth, self.input)
        height, width = x.shape[-2:]
        padded = torch.from_numpy(pad_to_stride(x, network_stride(self.model)))[None]
        return predict_maps(self.model, padded)[0, :, :height, :width]

    def __call__(self, rgb=None, depth=None, n: int = 1, **peak_options) -> list[Grasp]:
        return grasps_from_output(self.maps(rgb, depth), n=n, **peak_options)
