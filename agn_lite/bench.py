"""``python -m agn_lite bench``: how fast is each network, really? (notebook 05, Table II)

For AGN, FCN and GG-CNN, batch 1 at 224 x 224 on the current device, three timings,
each the median over ``runs`` repetitions after a warm-up:

* ``forward_ms`` -- the network alone (including the copy of its output to the host);
* ``post_ms`` -- decoding the maps and finding the best grasp (where the reference
  codebases lose their time);
* ``end_to_end_ms`` -- from an RGB crop to the best grasp: preprocess, forward, post.

Models run as ``predict`` runs them: BatchNorm folded into the convolutions.

The input is a crop of a synthetic sample, so the post-processing sees realistic
maps. AGN and FCN use the shipped weights when present; GG-CNN is randomly
initialised (its speed does not depend on its weights).
"""

from __future__ import annotations

import platform
import statistics
import time

import cv2
import torch

from .checkpoint import WEIGHTS_DIR, load_model
from .data import GraspDataset, preprocess
from .inference import fold_batchnorm, grasps_from_output, predict_maps
from .models import MODEL_NAMES, build_model, count_parameters
from .train import resolve_device


def device_name(device: str) -> str:
    """A readable name: the GPU's, or the CPU model and the number of threads torch uses."""
    if device.startswith("cuda"):
        return torch.cuda.get_device_name(torch.device(device))
    name = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            name = next(line.split(":", 1)[1].strip() for line in f if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return f"CPU: {name} ({torch.get_num_threads()} threads)"


def _median_ms(fn, runs: int, warmup: int, sync) -> float:
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(runs):
        sync()
        start = time.perf_counter()
        fn()
        sync()
        times.append(time.perf_counter() - start)
    return 1000 * statistics.median(times)


def _bench_crop():
    from .synthetic import ensure_dataset
    from .cornell import find_cornell_samples

    dataset = GraspDataset(find_cornell_samples(ensure_dataset())[:1], crop="image_centre")
    rgb, _ = dataset.images(0)
    return rgb[128:352, 208:432].copy()  # the image-centred 224 x 224 crop


def benchmark(device: str = "auto", runs: int = 200, warmup: int = 20, models=MODEL_NAMES) -> dict:
    """Time every model; return ``{"device": ..., "models": {name: {params, forward_ms, post_ms, end_to_end_ms}}}``."""
    device = resolve_device(device)
    # On 224 x 224 maps OpenCV's thread pool costs more than it saves (measured here:
    # end-to-end 8.2 ms with 2 OpenCV threads, 6.4 ms with 1); this process only.
    cv2.setNumThreads(1)
    sync = torch.cuda.synchronize if device.startswith("cuda") else (lambda: None)
    rgb = _bench_crop()
    result = {"device": device_name(device), "torch": torch.__version__, "runs": runs, "input": "rgb 1x3x224x224",
              "opencv_threads": 1,
              "models": {}}
    for name in models:
        shipped = WEIGHTS_DIR / f"{name}_rgb.pt"
        model = load_model(shipped, map_location=device)[0] if shipped.is_file() else build_model(name).eval()
        params = count_parameters(model)  # of the trained network, before folding
        model = fold_batchnorm(model).to(device)  # as deployed by GraspDetector
        x = torch.from_numpy(preprocess(rgb))[None].to(device)
        output = predict_maps(model, x)[0]
        result["models"][name] = {
            "params": params,
            "weights": "shipped" if shipped.is_file() else "random init",
            "forward_ms": _median_ms(lambda: predict_maps(model, x), runs, warmup, sync),
            "post_ms": _median_ms(lambda: grasps_from_output(output), runs, warmup, lambda: None),
            "end_to_end_ms": _median_ms(
                lambda: grasps_from_output(predict_maps(model, torch.from_numpy(preprocess(rgb))[None])[0]),
                runs, warmup, sync),
        }
    return result


def format_benchmark(result: dict) -> str:
    """The benchmark as a small table (medians in milliseconds, and frames per second end to end)."""
    lines = [f"device: {result['device']}  (torch {result['torch']}, median of {result['runs']} runs)",
             f"{'model':8s} {'params':>8s} {'forward':>9s} {'post':>8s} {'end-to-end':>11s} {'fps':>7s}"]
    for name, r in result["models"].items():
        lines.append(f"{name:8s} {r['params']:8d} {r['forward_ms']:7.2f}ms {r['post_ms']:6.2f}ms "
                     f"{r['end_to_end_ms']:9.2f}ms {1000 / r['end_to_end_ms']:7.1f}")
    return "\n".join(lines)
