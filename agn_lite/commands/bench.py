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

Models run as ``predict`` runs them: BatchNorm folded into the convolutions, on the
runtime ``predict`` picks (``--runtime auto``: onnxruntime when installed) or on the
ones asked for (``--runtime both`` times torch and onnxruntime in the same rounds;
see :mod:`agn_lite.runtime`).

The input is the image-centred crop of one synthetic scene (rendered in memory, no
dataset needed), so the post-processing sees realistic maps. Each network uses its
shipped weights when present, else a random initialisation (speed does not depend
on the weights).

``bench --sizes 224 320 480 640 --batch 1 8`` (:func:`scaling`) shows how the cost grows
with the image and the batch: time per frame and per megapixel, ``--plot`` draws it.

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
import numpy as np
import torch

from ..checkpoint import WEIGHTS_DIR, load_model
from ..cornell import find_cornell_samples
from ..data import GraspDataset, crop_transform, image_centre, preprocess, warp_crop
from ..fit import epoch_loader, training_step
from ..inference import grasps_from_output
from ..models import MODEL_NAMES, build_model, count_parameters
from ..runtime import RUNTIMES, deploy, fold_batchnorm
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


def _time_model(networks: dict, rgb, runs: int, warmup: int, sync) -> dict:
    """The four timings of one model on one crop, ``{runtime: timings}`` for each of ``networks``.

    The runtimes' stages are timed in the same interleaved rounds, so load from elsewhere
    slows them alike (see the module docstring).
    """
    x = preprocess(rgb)[None]
    stages = {}
    for rt, network in networks.items():
        output = network(x)[0]
        stages |= {
            (rt, "preprocess_ms"): lambda: preprocess(rgb)[None],
            (rt, "forward_ms"): lambda network=network: network(x),
            (rt, "post_ms"): lambda output=output: grasps_from_output(output),
            (rt, "end_to_end_ms"): lambda network=network: grasps_from_output(network(preprocess(rgb)[None])[0]),
        }
    times = _median_times(stages, runs, warmup, sync)
    return {rt: {stage: times[rt, stage] for r, stage in times if r == rt} for rt in networks}


def _networks(model, runtime: str) -> dict:
    """``{runtime: network}``: ``model`` deployed on both runtimes (``both``), or on the one ``runtime`` gives."""
    if runtime == "both":
        return {rt: deploy(model, rt) for rt in RUNTIMES}
    network = deploy(model, runtime)  # auto: the runtime predict would use
    return {network.runtime: network}


def _deployed_models(names, device: str) -> dict:
    """``{name: (folded model, row)}``: each model as deployed, its size and whether its weights are shipped."""
    deployed = {}
    for name in names:
        shipped = WEIGHTS_DIR / f"{name}_rgb.pt"
        model = load_model(shipped, map_location=device)[0] if shipped.is_file() else build_model(name).eval()
        row = {
            "params": count_parameters(model),
            "macs": count_macs(model),
            "weights": "shipped" if shipped.is_file() else "random init",
        }
        deployed[name] = fold_batchnorm(model).to(device), row  # folded, as deployed
    return deployed


def _setup(device: str):
    """The device, its synchronisation and this process's threads, as every benchmark runs them."""
    device = resolve_device(device)
    ensure_threads()  # the kit's CPU thread policy (training/device.py), in notebooks too
    # On 224 x 224 maps OpenCV's thread pool costs more than it saves (measured here:
    # end-to-end 8.2 ms with 2 OpenCV threads, 6.4 ms with 1); this process only.
    cv2.setNumThreads(1)
    return device, torch.cuda.synchronize if device.startswith("cuda") else (lambda: None)


def _load_warning() -> str | None:
    """:func:`machine_warning` for this machine's load now."""
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else None  # not on Windows
    return machine_warning(load, os.cpu_count() or 1, torch.get_num_threads())


def benchmark(
    device: str = "auto", runs: int = 200, warmup: int = 20, models=MODEL_NAMES, runtime: str = "auto"
) -> dict:
    """Time every model on each runtime of ``runtime`` (auto, torch, onnxruntime or both).

    Returns ``{"device", "runtime", "runtimes": {runtime: {name: row}}, "models", "warning", ...}``,
    a row holding params, MACs, the ``*_ms`` timings and a ``warning``; ``models`` is the
    rows of ``runtime`` (with ``both``, of onnxruntime, the deployed one).
    """
    device, sync = _setup(device)
    rgb = _bench_crop()
    result = {
        "device": device_name(device),
        "torch": torch.__version__,
        "runs": runs,
        "input": "rgb 1x3x224x224",
        "opencv_threads": 1,
        "runtimes": {},
    }
    for name, (model, row) in _deployed_models(models, device).items():
        for rt, times in _time_model(_networks(model, runtime), rgb, runs, warmup, sync).items():
            timed = row | {"runtime": rt} | times
            result["runtimes"].setdefault(rt, {})[name] = timed | {"warning": row_warning(timed)}
    # Machines differ by several times: each forward as a multiple of its arithmetic at this machine's
    # one-thread matrix-product rate says how far the code is from what the machine can do.
    result["matmul_macs_per_s"] = rate = matmul_rate()
    for rows in result["runtimes"].values():
        for row in rows.values():
            row["forward_vs_arithmetic"] = row["forward_ms"] / (1000 * row["macs"] / rate)
    result["runtime"] = "onnxruntime" if "onnxruntime" in result["runtimes"] else "torch"
    result["models"] = result["runtimes"][result["runtime"]]
    result["warning"] = _load_warning()
    return result


def format_benchmark(result: dict) -> str:
    """The benchmark as a small table (medians in milliseconds, and frames per second end to end)."""
    runtimes = result.get("runtimes") or {result.get("runtime", "torch"): result["models"]}
    lines = [
        f"device: {result['device']}  (torch {result['torch']}, median of {result['runs']} runs)",
        f"{'model':8s} {'runtime':11s} {'params':>8s} {'MMACs':>6s} {'preprocess':>11s} {'forward':>9s} "
        f"{'post':>8s} {'end-to-end':>11s} {'fps':>7s} {'forward/arithmetic':>19s}",
    ]
    names = dict.fromkeys(name for rows in runtimes.values() for name in rows)
    rows = [(name, rt, rows[name]) for name in names for rt, rows in runtimes.items() if name in rows]  # side by side
    for name, rt, r in rows:
        lines.append(
            f"{name:8s} {rt:11s} {r['params']:8d} {r['macs'] / 1e6:6.1f} {r['preprocess_ms']:9.2f}ms "
            f"{r['forward_ms']:7.2f}ms {r['post_ms']:6.2f}ms {r['end_to_end_ms']:9.2f}ms "
            f"{1000 / r['end_to_end_ms']:7.1f} {r['forward_vs_arithmetic']:18.1f}x" + ("  (!)" if r["warning"] else "")
        )
    lines.append(
        f"arithmetic time: MACs at this machine's one-thread matrix-product rate "
        f"({result['matmul_macs_per_s'] / 1e9:.1f} GMAC/s)"
    )
    for rt, rows_of in runtimes.items():
        if "agn" in rows_of and "ggcnn" in rows_of:
            ratio = rows_of["ggcnn"]["end_to_end_ms"] / rows_of["agn"]["end_to_end_ms"]
            lines.append(f"{rt}: the AGN is {ratio:.1f}x faster than GG-CNN end to end")
    lines += [f"(!) {name} ({rt}): {r['warning']}" for name, rt, r in rows if r["warning"]]
    if result["warning"]:
        lines.append(f"warning: {result['warning']}")
    return "\n".join(lines)


SCALING_SIZES = (224, 320, 480, 640)  # px: the square inputs of ``bench --sizes``' default
SCALING_MODELS = ("agn", "ggcnn")


def _scene(side: int) -> np.ndarray:
    """Synthetic scene 0 resized to a ``side`` x ``side`` RGB image: realistic maps at every size."""
    return cv2.resize(render_scene(0).rgb, (side, side), interpolation=cv2.INTER_AREA)


def scaling(
    device: str = "auto",
    sizes=SCALING_SIZES,
    batches=(1,),
    runtime: str = "both",
    models=SCALING_MODELS,
    runs: int = 20,
    warmup: int = 3,
) -> dict:
    """How the cost grows with the image and the batch: every model, runtime, size and batch.

    Each row times the forward pass on a batch of ``batch`` copies of a square scene and
    the post-processing of one frame, interleaved; ``frame_ms`` = forward / batch + post
    (preprocessing left out), ``megapixel_ms`` = ``frame_ms`` per million input pixels.
    Returns ``{"device", "runs", "rows": [{model, runtime, size, batch, forward_ms, post_ms,
    frame_ms, megapixel_ms}], "warning"}``.
    """
    device, sync = _setup(device)
    rows = []
    for name, (model, _) in _deployed_models(models, device).items():
        networks = _networks(model, runtime)
        for side in sizes:
            x = preprocess(_scene(side))[None]
            for batch in batches:
                inputs = np.repeat(x, batch, axis=0)
                stages = {}
                for rt, network in networks.items():
                    output = network(x)[0]
                    stages |= {
                        (rt, "forward_ms"): lambda network=network, inputs=inputs: network(inputs),
                        (rt, "post_ms"): lambda output=output: grasps_from_output(output),
                    }
                times = _median_times(stages, runs, warmup, sync)  # the runtimes in the same rounds
                for rt in networks:
                    forward, post = times[rt, "forward_ms"], times[rt, "post_ms"]
                    frame = forward / batch + post
                    rows.append(
                        {"model": name, "runtime": rt, "size": side, "batch": batch, "forward_ms": forward}
                        | {"post_ms": post, "frame_ms": frame, "megapixel_ms": frame / (side * side / 1e6)}
                    )
    return {
        "device": device_name(device),
        "torch": torch.__version__,
        "runs": runs,
        "rows": rows,
        "warning": _load_warning(),
    }


def format_scaling(result: dict) -> str:
    """The scaling study as a table, one row per model, runtime, size and batch."""
    lines = [
        f"device: {result['device']}  (torch {result['torch']}, median of {result['runs']} runs)",
        f"{'model':8s} {'runtime':11s} {'size':>9s} {'batch':>5s} {'forward':>10s} {'post':>8s} "
        f"{'per frame':>10s} {'per megapixel':>14s}",
    ]
    for r in result["rows"]:
        lines.append(
            f"{r['model']:8s} {r['runtime']:11s} {r['size']:4d}x{r['size']:<4d} {r['batch']:5d} "
            f"{r['forward_ms']:8.2f}ms {r['post_ms']:6.2f}ms {r['frame_ms']:8.2f}ms {r['megapixel_ms']:12.2f}ms"
        )
    lines.append("per frame: forward / batch + post-processing of one frame (preprocessing left out)")
    if result["warning"]:
        lines.append(f"warning: {result['warning']}")
    return "\n".join(lines)


def plot_scaling(result: dict, path) -> None:
    """The scaling study as a figure file: time per frame against the image's megapixels, one line per kind."""
    from matplotlib.figure import Figure  # no pyplot: a file, whatever backend (or none) is in use

    figure = Figure(figsize=(6.5, 4.2))
    axis = figure.subplots()
    kinds = sorted({(r["model"], r["runtime"], r["batch"]) for r in result["rows"]})
    for model, rt, batch in kinds:
        rows = [r for r in result["rows"] if (r["model"], r["runtime"], r["batch"]) == (model, rt, batch)]
        axis.plot(
            [r["size"] ** 2 / 1e6 for r in rows],
            [r["frame_ms"] for r in rows],
            marker="o",
            linestyle="-" if rt == "onnxruntime" else "--",
            label=f"{model}, {rt}, batch {batch}",
        )
    axis.set(xlabel="image (megapixels, square)", ylabel="ms per frame (forward + post)", yscale="log")
    axis.set_title(result["device"], fontsize=9)
    axis.grid(alpha=0.3)
    axis.legend(fontsize=7)
    figure.tight_layout()
    figure.savefig(path, dpi=120)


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
