"""``python -m agn_lite bench``: how fast is each network, really? (notebook 05, Table II)

For AGN, FCN and GG-CNN, batch 1 at 224 x 224 on the current device, three timings,
each the median over ``runs`` repetitions after a warm-up:

* ``forward_ms`` -- the network alone (including the copy of its output to the host);
* ``post_ms`` -- decoding the maps and finding the best grasp (where the reference
  codebases lose their time);
* ``end_to_end_ms`` -- from an RGB crop to the best grasp: preprocess, forward, post.

Models run as ``predict`` runs them: BatchNorm folded into the convolutions.

The input is the image-centred crop of one synthetic scene (rendered in memory, no
dataset needed), so the post-processing sees realistic maps. AGN and FCN use the
shipped weights when present; GG-CNN is randomly initialised (its speed does not
depend on its weights).

``bench --train`` (:func:`training_speed`) times the training loop itself: steps per
second at batch 8, 224 x 224, *data included* (crops, augmentation, target maps), run
by the same code as ``train`` on a small generated set.
"""

from __future__ import annotations

import statistics
import tempfile
import time

import cv2
import torch

from .checkpoint import WEIGHTS_DIR, load_model
from .cornell import find_cornell_samples
from .data import GraspDataset, crop_transform, image_centre, preprocess
from .device import device_name, resolve_device
from .inference import fold_batchnorm, grasps_from_output, predict_maps
from .models import MODEL_NAMES, build_model, count_parameters
from .synthetic import generate_dataset, render_scene
from .train import TrainConfig, epoch_loader, training_step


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
    """The image-centred 224 x 224 crop of synthetic scene 0 (rendered in memory)."""
    rgb = render_scene(0).rgb
    return cv2.warpAffine(rgb, crop_transform(image_centre(rgb.shape), 224), (224, 224))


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


def training_speed(device: str = "auto", steps: int = 60, warmup: int = 10, model: str = "agn",
                   n_images: int = 16) -> dict:
    """Training steps per second at the default batch size, data included, as ``train`` runs them.

    A small synthetic set (``n_images``, generated into a temporary folder in about a
    second) feeds the real loop: :func:`agn_lite.train.epoch_loader` (crops, augmentation,
    target maps) and :func:`agn_lite.train.training_step` (forward, loss, backward,
    Adam). Images are decoded once and cached, as in a real run after its first epoch.
    Returns ``{"device", "model", "batch_size", "steps", "steps_per_s", "ms_per_step", "data_ms"}``;
    ``data_ms`` is the part of a step spent preparing its batch.
    """
    device = resolve_device(device)
    sync = torch.cuda.synchronize if device.startswith("cuda") else (lambda: None)
    with tempfile.TemporaryDirectory(prefix="agn-bench-") as folder:
        generate_dataset(folder, n=n_images, progress=False)
        config = TrainConfig(data=folder, model=model, batches_per_epoch=warmup + steps)
        net = build_model(model).to(device, memory_format=torch.channels_last).train()
        dataset = GraspDataset(find_cornell_samples(folder), augment=True, target_stride=net.output_stride)
        for i in range(len(dataset)):
            dataset.images(i)  # decode now: a real run caches its images after the first epoch
        optimiser = torch.optim.Adam(net.parameters(), lr=config.lr)
        batches = iter(epoch_loader(dataset, config, epoch=0))
        data_time = 0.0
        for step in range(warmup + steps):
            if step == warmup:
                sync()
                start, data_time = time.perf_counter(), 0.0
            t = time.perf_counter()
            inputs, targets, _ = next(batches)
            data_time += time.perf_counter() - t
            training_step(net, optimiser, inputs.to(device), targets.to(device), config)
        sync()
        elapsed = time.perf_counter() - start
    return {"device": device_name(device), "torch": torch.__version__, "model": model,
            "batch_size": config.batch_size, "input": f"rgb {config.batch_size}x3x224x224", "steps": steps,
            "steps_per_s": steps / elapsed, "ms_per_step": 1000 * elapsed / steps,
            "data_ms": 1000 * data_time / steps}


def format_training_speed(result: dict) -> str:
    """The training benchmark in two lines."""
    return (f"device: {result['device']}  (torch {result['torch']}, {result['steps']} steps)\n"
            f"{result['model']} training, batch {result['batch_size']}, 224 x 224, data included: "
            f"{result['steps_per_s']:.1f} steps/s ({result['ms_per_step']:.1f} ms per step, "
            f"of which {result['data_ms']:.1f} ms preparing the batch)")
