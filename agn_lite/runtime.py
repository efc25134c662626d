"""Where a network runs: torch, or onnxruntime on the network exported to ONNX (``--runtime``, ``export``).

A deployed network has its BatchNorm folded into the convolutions (:func:`fold_batchnorm`).
:func:`deploy` makes it ready on one of two runtimes, both called alike,
``network(x)``: an N x C x H x W float32 array in, its N x 4 x H x W maps out.

* ``torch`` -- the model itself (:class:`TorchNetwork`);
* ``onnxruntime`` -- the model exported to ONNX in memory (:func:`export_onnx`) and run
  by an onnxruntime session with all graph optimisations (:class:`OnnxNetwork`). The
  kit's layers are thin, so much of torch's time is per-operator overhead, which the
  session removes (measured: the model card's "Speed").

``auto`` picks onnxruntime when it is installed and the network exports, torch
otherwise. ``onnxruntime`` (and ``onnx``, for the metadata of an exported file) are
imported here when first used, so ``import agn_lite`` never loads them and the kit
works without them.
"""

from __future__ import annotations

import copy
import importlib
import io
import json
import warnings

import numpy as np
import torch
from torch.nn.utils.fusion import fuse_conv_bn_eval

from .checkpoint import atomic_write, load_model
from .errors import InputError

RUNTIMES = ("torch", "onnxruntime")
RUNTIME_CHOICES = ("auto", *RUNTIMES)
OPSET = 17  # ONNX operator set: what onnxruntime and TensorRT read
INPUT, OUTPUT = "image", "maps"  # the ONNX graph's input and output names
CONFIG_KEY = "agn_lite.config"  # ONNX metadata: the checkpoint's training config, as JSON
STRIDE_KEY = "agn_lite.stride"  # ONNX metadata: the input's sides must be multiples of this
EXAMPLE_SIDE = 224  # px: the example input the export traces; batch, height and width stay free
TOLERANCE = 1e-4  # the largest difference between onnxruntime's maps and torch's that an export may show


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


def _package(name: str, needed_for: str):
    """The module ``name``, imported on first use; an InputError saying so when it is not installed."""
    try:
        return importlib.import_module(name)
    except ImportError as e:
        raise InputError(
            f"{needed_for} needs the {name} package ({e}): install it with 'python -m pip install -r environment.txt'"
        ) from None


def export_onnx(model: torch.nn.Module, config: dict | None = None) -> bytes:
    """The ONNX model of a deployed network (see :func:`fold_batchnorm`), for any batch and image size.

    With ``config`` (the checkpoint's), its metadata holds it as JSON, and the stride
    the input's sides must be multiples of; this needs the ``onnx`` package, which takes
    a second to import, so the in-memory export of :func:`deploy` leaves it out.
    Raises :class:`InputError` when the network does not export.
    """
    example = torch.zeros(1, model.in_channels, EXAMPLE_SIDE, EXAMPLE_SIDE, device=next(model.parameters()).device)
    free = {0: "batch", 2: "height", 3: "width"}
    buffer = io.BytesIO()
    try:
        with warnings.catch_warnings():  # the tracer warns that forward's input checks become constants
            warnings.simplefilter("ignore")
            torch.onnx.export(
                model,
                (example,),
                buffer,
                input_names=[INPUT],
                output_names=[OUTPUT],
                dynamic_axes={INPUT: free, OUTPUT: free},
                opset_version=OPSET,
                dynamo=False,  # the TorchScript exporter: the dynamo one needs onnxscript
            )
    except Exception as e:  # torch raises many types for an operator it cannot export
        raise InputError(f"{type(model).__name__} does not export to ONNX: {e}") from None
    if config is None:
        return buffer.getvalue()
    onnx = _package("onnx", "writing an ONNX file")
    proto = onnx.load_from_string(buffer.getvalue())
    onnx.helper.set_model_props(
        proto, {CONFIG_KEY: json.dumps(config), STRIDE_KEY: str(int(getattr(model, "stride", 1)))}
    )
    return proto.SerializeToString()


class TorchNetwork:
    """A deployed network run by torch: ``network(x)`` -> its maps (numpy in and out)."""

    runtime = "torch"

    def __init__(self, model: torch.nn.Module):
        self.model = model

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return predict_maps(self.model, torch.from_numpy(np.ascontiguousarray(x, np.float32)))


class OnnxNetwork:
    """An ONNX model run by onnxruntime on the CPU: ``network(x)`` -> its maps (numpy in and out).

    The session uses as many threads as torch does in this process, which the kit's thread
    policy sets when work starts (``training/device.py``: half the cores, at least one),
    lets waiting threads sleep rather than spin, as that policy does, and applies every
    graph optimisation.
    """

    runtime = "onnxruntime"

    def __init__(self, onnx_model: bytes, threads: int | None = None):
        onnxruntime = _package("onnxruntime", "--runtime onnxruntime")
        options = onnxruntime.SessionOptions()
        options.intra_op_num_threads = torch.get_num_threads() if threads is None else threads
        options.inter_op_num_threads = 1
        options.add_session_config_entry("session.intra_op.allow_spinning", "0")
        options.graph_optimization_level = onnxruntime.GraphOptimizationLevel.ORT_ENABLE_ALL
        self.session = onnxruntime.InferenceSession(onnx_model, options, providers=["CPUExecutionProvider"])

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return self.session.run([OUTPUT], {INPUT: np.ascontiguousarray(x, np.float32)})[0]


def deploy(model: torch.nn.Module, runtime: str = "auto") -> TorchNetwork | OnnxNetwork:
    """A deployed network (see :func:`fold_batchnorm`) ready to run on ``runtime``: auto, torch or onnxruntime.

    ``auto``: onnxruntime when it is installed, the network exports and it is on the CPU
    (onnxruntime's CPU build), else torch. Asking for ``onnxruntime`` where it cannot run
    raises an :class:`InputError` saying why.
    """
    if runtime not in RUNTIME_CHOICES:
        raise InputError(f"--runtime must be one of {', '.join(RUNTIME_CHOICES)}; got {runtime!r}")
    on_cpu = next(model.parameters()).device.type == "cpu"
    if runtime == "torch" or (runtime == "auto" and not on_cpu):
        return TorchNetwork(model)
    if not on_cpu:
        raise InputError("--runtime onnxruntime runs on the CPU: use --device cpu, or --runtime torch on a GPU")
    try:
        return OnnxNetwork(export_onnx(model))
    except InputError:
        if runtime == "onnxruntime":
            raise
        return TorchNetwork(model)


def max_difference(model: torch.nn.Module, network, shapes=((1, 224, 224), (2, 160, 288))) -> float:
    """The largest difference between ``network``'s maps and the torch ``model``'s on random inputs of ``shapes``.

    Each shape is (batch, height, width): two sizes and batches check that neither is fixed.
    """
    stride = int(getattr(model, "stride", 1))
    generator = np.random.default_rng(0)
    difference = 0.0
    for batch, height, width in shapes:
        shape = (batch, model.in_channels, height // stride * stride, width // stride * stride)
        x = generator.standard_normal(shape, dtype=np.float32)  # about what preprocess gives: normalised
        difference = max(difference, float(np.abs(network(x) - TorchNetwork(model)(x)).max()))
    return difference


def export_checkpoint(checkpoint, path) -> dict:
    """Write the network of ``checkpoint`` to ``path`` as ONNX (see :func:`export_onnx`), checked against torch.

    Returns ``{"model", "input", "stride", "bytes", "max_difference"}``. Raises an
    :class:`InputError` for a file that is not a checkpoint, missing packages, and an
    export whose maps differ from torch's by more than ``TOLERANCE`` (then nothing is written).
    """
    model, config = load_model(checkpoint)
    model = fold_batchnorm(model)
    data = export_onnx(model, config)
    difference = max_difference(model, OnnxNetwork(data))
    if difference > TOLERANCE:
        raise InputError(
            f"'{checkpoint}': onnxruntime's maps differ from torch's by {difference:.2g} (more than {TOLERANCE:g}); "
            f"nothing written"
        )
    atomic_write(path, lambda f: f.write(data))
    stride = int(getattr(model, "stride", 1))
    return {"model": config["model"], "input": config["input"], "stride": stride, "bytes": len(data)} | {
        "max_difference": difference
    }
