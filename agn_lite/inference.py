"""From a trained network to grasps: on a dataset crop or on any full image (notebooks 03-05).

The same three steps everywhere -- :func:`~agn_lite.data.preprocess`, the network,
then :func:`~agn_lite.maps.decode_grasps` (``decode`` + ``detect_grasps``) -- so the
numbers of ``evaluate``, ``predict`` and ``bench`` describe one pipeline.
"""

from __future__ import annotations

import numpy as np
import torch

from .checkpoint import load_model
from .data import preprocess
from .grasp import Grasp
from .maps import decode_grasps
from .runtime import deploy, fold_batchnorm, predict_maps  # noqa: F401  (predict_maps: also imported from here)


def network_stride(model: torch.nn.Module) -> int:
    """The factor the input sides must be divisible by (1 for models that take any size)."""
    return int(getattr(model, "stride", 1))


def pad_to_stride(x: np.ndarray, stride: int) -> np.ndarray:
    """A network input (C x H x W) edge-replicated at the bottom and right to sides divisible by ``stride``."""
    height, width = x.shape[-2:]
    return np.pad(x, ((0, 0), (0, -height % stride), (0, -width % stride)), mode="edge")


def full_image_maps(network, x: np.ndarray, stride: int) -> np.ndarray:
    """A deployed ``network``'s raw 4 x H x W output for one input C x H x W of any size.

    The input is edge-padded to sides divisible by ``stride`` and the maps cropped back
    (``network``: see :func:`agn_lite.runtime.deploy`).
    """
    height, width = x.shape[-2:]
    return network(pad_to_stride(x, stride)[None])[0, :, :height, :width]


def grasps_from_output(output: np.ndarray, n: int = 1, **peak_options) -> list[Grasp]:
    """The ``n`` best grasps of one network output (4 x H x W), as ``detect_grasps(*decode(*output))`` finds them."""
    return decode_grasps(*output, n=n, **peak_options)


class GraspDetector:
    """A trained network ready for new images: ``detector(rgb, depth)`` -> best grasps.

    The full frame goes through the (fully convolutional) network, edge-padded to a
    multiple of its stride and cropped back, so any image size works (``predict``).
    ``runtime``: where the network runs (:func:`agn_lite.runtime.deploy`; ``auto`` is
    onnxruntime when installed, else torch); ``.runtime`` says which it is.
    ``.model`` is the deployed torch copy either way (the instructor page reads α from it).
    """

    def __init__(self, model: torch.nn.Module, input: str = "rgb", runtime: str = "auto"):
        self.model, self.input = fold_batchnorm(model), input
        self.network = deploy(self.model, runtime)
        self.runtime = self.network.runtime

    @classmethod
    def from_checkpoint(cls, path, device="cpu", runtime: str = "auto") -> GraspDetector:
        model, config = load_model(path, map_location=device)
        return cls(model, config["input"], runtime)

    def maps(self, rgb=None, depth=None) -> np.ndarray:
        """The raw 4 x H x W network output for one full image."""
        return full_image_maps(self.network, preprocess(rgb, depth, self.input), network_stride(self.model))

    def __call__(self, rgb=None, depth=None, n: int = 1, **peak_options) -> list[Grasp]:
        return grasps_from_output(self.maps(rgb, depth), n=n, **peak_options)
