"""From a trained network to grasps: on a dataset crop or on any full image (notebooks 03-05).

The same three steps everywhere -- :func:`~agn_lite.data.preprocess`, the network,
then :func:`~agn_lite.maps.decode` + :func:`~agn_lite.maps.detect_grasps` -- so the
numbers of ``evaluate``, ``predict`` and ``bench`` describe one pipeline.
"""

from __future__ import annotations

import copy

import numpy as np
import torch
import torch.nn.functional as F
from torch.nn.utils.fusion import fuse_conv_bn_eval

from .checkpoint import load_model
from .data import preprocess
from .grasp import Grasp
from .maps import decode, detect_grasps


def network_stride(model: torch.nn.Module) -> int:
    """The factor the input sides must be divisible by (1 for models that take any size)."""
    return int(getattr(model, "stride", 1))


def fold_batchnorm(model: torch.nn.Module) -> torch.nn.Module:
    """An eval-mode copy of ``model`` with each conv -> BatchNorm pair merged into one conv.

    In eval mode BatchNorm is a fixed per-channel scale and shift, which can be folded
    into the preceding convolution's weights: the same outputs (to float rounding),
    one layer less to run. Training keeps the unfolded model.
    """
    model = copy.deepcopy(model).eval()
    for module in model.modules():
        if isinstance(module, torch.nn.Sequential):
            for i in range(len(module) - 1):
                conv, norm = module[i], module[i + 1]
                if isinstance(conv, torch.nn.Conv2d) and isinstance(norm, torch.nn.BatchNorm2d):
                    module[i], module[i + 1] = fuse_conv_bn_eval(conv, norm), torch.nn.Identity()
    return model


@torch.inference_mode()
def predict_maps(model: torch.nn.Module, inputs: torch.Tensor) -> np.ndarray:
    """Run the network on a batch N x C x H x W; return its raw output as numpy N x 4 x H x W."""
    device = next(model.parameters()).device
    return model(inputs.to(device)).float().cpu().numpy()


def grasps_from_output(output: np.ndarray, n: int = 1, **peak_options) -> list[Grasp]:
    """Decode one network output (4 x H x W) and return its ``n`` best grasps (see ``detect_grasps``)."""
    q, angle, width = decode(*output)
    return detect_grasps(q, angle, width, n=n, **peak_options)


class GraspDetector:
    """A trained network ready for new images: ``detector(rgb, depth)`` -> best grasps.

    The full frame goes through the network (it is fully convolutional), padded by
    edge replication up to a multiple of the network's stride and cropped back, so
    any image size works. Introduced in notebook 03; used by ``python -m agn_lite predict``.
    """

    def __init__(self, model: torch.nn.Module, input: str = "rgb"):
        self.model, self.input = fold_batchnorm(model), input

    @classmethod
    def from_checkpoint(cls, path, device="cpu") -> GraspDetector:
        model, config = load_model(path, map_location=device)
        return cls(model, config["input"])

    def maps(self, rgb=None, depth=None) -> np.ndarray:
        """The raw 4 x H x W network output for one full image."""
        x = torch.from_numpy(preprocess(rgb, depth, self.input))[None]
        height, width = x.shape[-2:]
        stride = network_stride(self.model)
        pad_h, pad_w = -height % stride, -width % stride
        if pad_h or pad_w:
            x = F.pad(x, (0, pad_w, 0, pad_h), mode="replicate")
        return predict_maps(self.model, x)[0, :, :height, :width]

    def __call__(self, rgb=None, depth=None, n: int = 1, **peak_options) -> list[Grasp]:
        return grasps_from_output(self.maps(rgb, depth), n=n, **peak_options)
