"""``python -m agn_lite bench``: how fast is each network, really? (notebook 05, Table II)

For AGN, FCN and GG-CNN, batch 1 at 224 x 224 on the current device, four timings,
each the median over ``runs`` repetitions after a warm-up:

* ``preprocess_ms`` -- from the RGB crop to the network's input tensor;
* ``forward_ms`` -- the network alone (including the copy of its output to the host);
* ``post_ms`` -- decoding the maps and finding the best grasp (where the reference
  codebases lose their time);
* ``end_to_end_ms`` -- from an RGB crop to the best grasp: the three above in a row.

The four are measured in interleaved rounds (one of each per round), so a burst of
load from elsewhere slows all of them alike, and the warm-up lasts at least
``MIN_WARMUP_S`` as well as ``warmup`` rounds: a fresh process (a notebook's first
run) is slow for its first few hundred milliseconds. A row whose end-to-end time is
well above the sum of its parts, or a run on a machine that was busy (load average
above what the benchmark itself explains), gets a ``warning``: rerun it alone.

Models run as ``predict`` runs them: BatchNorm folded into the convolutions.

The input is the image-centred crop of one synthetic scene (rendered in memory, no
dataset needed), so the post-processing sees realistic maps. Each network uses its
shipped weights when present, else a random initialisation (speed does not depend
on the weights).

``bench --train`` (:func:`training_speed`) times the training loop itself: steps per
second at batch 8, 224 x 224, *data included* (crops, augmentation, target maps), run
by the same code as ``train`` on a small generated set.
"""

from __future__ import annotations

import os
import statistics
import tempfile
import time

import cv2
import torch

from ..checkpoint import WEIGHTS_DIR, load_model
from ..cornell import find_cornell_samples
from ..data import GraspDataset, crop_transform, image_centre, preprocess, warp_crop
from ..fit import epoch_loader, training_step
from ..inference import fold_batchnorm, grasps_from_output, predict_maps
from ..models import MODEL_NAMES, build_model, count_parameters
from ..synthetic import generate_dataset, render_scene
from ..training.device import device_name, ensure_threads, resolve_device
from ..training.train import TrainConfig

MIN_WARMUP_S = 0.5  # seconds of warm-up at least, whatever ``warmup`` says
SLACK = 1.25  # end-to-end may exceed the sum of its parts by 25% (+0.5 ms) before it is flagged


def _median_times(stages: dict, runs: int, warmup: int, sync) -> dict:
    """Median milliseconds of each zero-argument function in ``stages``, timed in interleaved rounds."""
    start, done = time.perf_counter(), 0
    while done < warmup or time.perf_counter() - start < MIN_WARMUP_S:
        for fn in stages.values():
            fn()
        done += 1
    times = {name: [] for name in stages}
    for _ in range(runs):
        for name, fn in stages.items():
            sync()
            t = time.perf_counter()
            fn()
            sync()
            times[name].append(time.perf_counter() - t)
    return {name: 1000 * statistics.median(values) for name, values in times.items()}


def row_warning(row: dict) -> str | None:
    """Why one model's timings should not be trusted, or None: end-to-end well above the sum of its parts."""
    parts = row["preprocess_ms"] + row["forward_ms"] + row["post_ms"]
    if row["end_to_end_ms"] > SLACK * parts + 0.5:
        return (
            f"end-to-end {row['end_to_end_ms']:.1f} ms is more than the sum of its parts ({parts:.1f} ms): "
            f"something else was running; rerun the benchmark alone"
        )
    return None


def machine_warning(load: float | None, cores: int, threads: int) -> str | None:
    """A warning when the 1-minute load average shows other work beside the benchmark's own threads."""
    if load is not None and load - threads > 0.5 * cores:
        return (
            f"the machine was busy (load average {load:.1f} on {cores} cores, of which the benchmark explains "
            f"{threads}): these times are slower than alone"
        )
    return None


def count_macs(model: torch.nn.Module, size: int = 224) -> int:
    """Multiply-accumulates of one forward pass on a 3 x ``size`` x ``size`` input: convolutions only.

    A convolution costs (output values) x (input channels per group) x (kernel area), a
    transposed one (input values) x (output channels per group) x (kernel area);
    normalisation, activations, gates' products and upsampling are left out (a few % here).
    """
    total = 0

    def hook(conv, inputs, output):
        nonlocal total
        kernel = conv.kernel_size[0] * conv.kernel_size[1]
        if isinstance(conv, torch.nn.ConvTranspose2d):  # each input value is spread over a kernel of outputs
            total += inputs[0].numel() * conv.out_channels // conv.groups * kernel
        else:
            total += output.numel() * conv.in_channels // conv.groups * kernel

    convs = (torch.nn.Conv2d, torch.nn.ConvTranspose2d)
    handles = [m.register_forward_hook(hook) for m in model.modules() if isinstance(m, convs)]
    try:
        with torch.no_grad():
            model.eval()(torch.zeros(1, 3, size, size))
    finally:
        for handle in handles:
            handle.remove()
    return total


def matmul_rate(size: int = 256, seconds: float = 0.3) -> float:
    """This machine's float32 multiply-accumulates per second in one thread (a square matrix product)."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        a, b = torch.rand(size, size), torch.rand(size, size)
        torch.mm(a, b)
        count, start = 0, time.perf_counter()
        while time.perf_counter() - start < seconds:
            torch.mm(a, b)
            count += 1
        return count * size**3 / (time.perf_counter() - start)
    finally:
        torch.set_num_threads(threads)


def _bench_crop():
    """The image-centred 224 x 224 crop of synthetic scene 0 (rendered in memory)."""
    rgb = render_scene(0).rgb
    return warp_crop(rgb, crop_transform(image_centre(rgb.shape), 224), 224)


def _time_model(model, rgb, device: str, runs: int, warmup: int, sync) -> dict:
    """The four timings of one model on one crop (see the module docstring)."""
    x = torch.from_numpy(preprocess(rgb))[None].to(device)
    output = predict_maps(model, x)[0]
    return _median_times(
        {
            "preprocess_ms": lambda: torch.from_numpy(preprocess(rgb))[None].to(device),
            "forward_ms": lambda: predict_maps(model, x),
            "post_ms": lambda: grasps_from_output(output),
            "end_to_end_ms": lambda: grasps_from_output(
                predict_maps(model, torch.from_numpy(preprocess(rgb))[None])[0]
            ),
        },
        runs,
        warmup,
        sync,
    )


#: The most repetitions ``bench --runs`` accepts: a median settles long before, and a typo (an extra few zeros)
#: would otherwise hold the machine for days.
MAX_RUNS = 10_000


def benchmark(device: str = "auto", runs: int = 200, warmup: int = 20, models=MODEL_NAMES) -> dict:
    """Time every model; return ``{"device", "models": {name: {params, *_ms, warning}}, "warning", ...}``."""
    device = resolve_device(device)
    ensure_threads()  # the kit's CPU thread policy (training/device.py), in notebooks too
    # On 224 x 224 maps OpenCV's thread pool costs more than it saves (measured here:
    # end-to-end 8.2 ms with 2 OpenCV threads, 6.4 ms with 1); this process only.
    cv2.setNumThreads(1)
    sync = torch.cuda.synchronize if device.startswith("cuda") else (lambda: None)
    rgb = _bench_crop()
    result = {
        "device": device_name(device),
        "torch": torch.__version__,
        "runs": runs,
        "input": "rgb 1x3x224x224",
        "opencv_threads": 1,
        "models": {},
    }
    for name in models:
        shipped = WEIGHTS_DIR / f"{name}_rgb.pt"
        model = load_model(shipped, map_location=device)[0] if shipped.is_file() else build_model(name).eval()
        row = {
            "params": count_parameters(model),
            "macs": count_macs(model),
            "weights": "shipped" if shipped.is_file() else "random init",
        }
        row |= _time_model(fold_batchnorm(model).to(device), rgb, device, runs, warmup, sync)  # folded, as deployed
        result["models"][name] = row | {"warning": row_warning(row)}
    # Machines differ by several times: each forward as a multiple of its arithmetic at this machine's
    # one-thread matrix-product rate says how far the code is from what the machine can do.
    result["matmul_macs_per_s"] = rate = matmul_rate()
    for row in result["models"].values():
        row["forward_vs_arithmetic"] = row["forward_ms"] / (1000 * row["macs"] / rate)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else None  # not on Windows
    result["warning"] = machine_warning(load, os.cpu_count() or 1, torch.get_num_threads())
    return result


def format_benchmark(result: dict) -> str:
    """The benchmark as a small table (medians in milliseconds, and frames per second end to end)."""
    lines = [
        f"device: {result['device']}  (torch {result['torch']}, median of {result['runs']} runs)",
        f"{'model':8s} {'params':>8s} {'MMACs':>6s} {'preprocess':>11s} {'forward':>9s} {'post':>8s} "
        f"{'end-to-end':>11s} {'fps':>7s} {'forward/arithmetic':>19s}",
    ]
    for name, r in result["models"].items():
        lines.append(
            f"{name:8s} {r['params']:8d} {r['macs'] / 1e6:6.1f} {r['preprocess_ms']:9.2f}ms {r['forward_ms']:7.2f}ms "
            f"{r['post_ms']:6.2f}ms {r['end_to_end_ms']:9.2f}ms {1000 / r['end_to_end_ms']:7.1f} "
            f"{r['forward_vs_arithmetic']:18.1f}x" + ("  (!)" if r["warning"] else "")
        )
    lines.append(
        f"arithmetic time: MACs at this machine's one-thread matrix-product rate "
        f"({result['matmul_macs_per_s'] / 1e9:.1f} GMAC/s)"
    )
    lines += [f"(!) {name}: {r['warning']}" for name, r in result["models"].items() if r["warning"]]
    if result["warning"]:
        lines.append(f"warning: {result['warning']}")
    return "\n".join(lines)


def training_speed(
    device: str = "auto", steps: int = 60, warmup: int = 10, model: str = "agn", n_images: int = 8
) -> dict:
    """Training steps per second at the default batch size, data included, as ``train`` runs them.

    A small synthetic set (``n_images``, generated into a temporary folder in a few
    seconds) feeds the real loop: :func:`agn_lite.fit.epoch_loader` (crops, augmentation,
    target maps) and :func:`agn_lite.fit.training_step` (forward, loss, backward,
    Adam). Images are decoded once and cached, as in a real run after its first epoch.
    Returns ``{"device", "model", "batch_size", "steps", "steps_per_s", "ms_per_step", "data_ms"}``;
    ``data_ms`` is the part of a step spent preparing its batch.
    """
    device = resolve_device(device)
    ensure_threads()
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
    # forward + backward (inputs' and weights' gradients) is about 3 forwards of arithmetic
    arithmetic_ms = 1000 * 3 * config.batch_size * count_macs(build_model(model)) / matmul_rate()
    return {
        "device": device_name(device),
        "torch": torch.__version__,
        "model": model,
        "step_vs_arithmetic": 1000 * elapsed / steps / arithmetic_ms,
        "batch_size": config.batch_size,
        "input": f"rgb {config.batch_size}x3x224x224",
        "steps": steps,
        "steps_per_s": steps / elapsed,
        "ms_per_step": 1000 * elapsed / steps,
        "data_ms": 1000 * data_time / steps,
    }


def format_training_speed(result: dict) -> str:
    """The training benchmark in two lines."""
    return (
        f"device: {result['device']}  (torch {result['torch']}, {result['steps']} steps)\n"
        f"{result['model']} training, batch {result['batch_size']}, 224 x 224, data included: "
        f"{result['steps_per_s']:.1f} steps/s ({result['ms_per_step']:.1f} ms per step, "
        f"of which {result['data_ms']:.1f} ms preparing the batch); a step takes "
        f"{result['step_vs_arithmetic']:.1f}x its arithmetic time (3 forwards' MACs at one thread's matmul rate)"
    )
