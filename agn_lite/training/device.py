"""Where the networks run: the device (CPU or a GPU) and how many CPU threads torch and OpenCV use.

:func:`resolve_device` turns ``--device auto|cpu|cuda[:N]`` into a device, never a
hard-coded ``cuda:0``. :func:`use_threads` is the kit's CPU policy, applied when work
starts, never at import: by the command line, reproduce's workers, the lessons' first
cells and the instructor page's kernel, and by ``train`` and the benchmarks
(:func:`ensure_threads`) unless the process already chose. Torch gets
half the cores, at least one, and OpenCV one thread: the kit's thin layers are too
little work to share between threads, and torch's spinning OpenMP threads collapse when
another process is busy (measured: the model card's "Speed settings"). ``python -m
agn_lite`` also lets OpenMP threads sleep while they wait (``OMP_WAIT_POLICY=PASSIVE``).
``AGN_LITE_THREADS=N`` (or ``OMP_NUM_THREADS``) overrides.
"""

from __future__ import annotations

import os
import platform

import cv2
import torch

from ..errors import InputError

ENV_VAR = "AGN_LITE_THREADS"


def default_threads() -> int:
    """``$AGN_LITE_THREADS``, else ``$OMP_NUM_THREADS``, else half the CPU cores (at least 1).

    A count above the machine's cores is refused (:class:`InputError`): torch crashes
    the process (a segmentation fault) asked for 100000 threads. ``$AGN_LITE_THREADS``
    must be a whole number; ``$OMP_NUM_THREADS`` is OpenMP's own and may hold forms
    the kit does not use ("4,2"), which are ignored.
    """
    cores = os.cpu_count() or 1
    for name in (ENV_VAR, "OMP_NUM_THREADS"):
        value = os.environ.get(name, "").strip()
        if not value or (name != ENV_VAR and not value.isdigit()):
            continue
        if not value.isdigit() or not 1 <= int(value) <= cores:
            raise InputError(
                f"environment variable {name}={value!r}: expected a whole number of threads from 1 to {cores} "
                f"(this machine's CPU cores)"
            )
        return int(value)
    return max(1, cores // 2)


_chosen: int | None = None  # the threads this process chose with use_threads, if it did


def use_threads(n: int | None = None) -> int:
    """Set torch's intra-op threads to ``n`` (default :func:`default_threads`) and OpenCV's to 1; return ``n``."""
    global _chosen
    n = _chosen = default_threads() if n is None else int(n)
    if torch.get_num_threads() != n:
        torch.set_num_threads(n)
    cv2.setNumThreads(1)
    return n


def ensure_threads() -> int:
    """The kit's thread policy, unless this process already chose its threads (``reproduce``'s workers do)."""
    return _chosen if _chosen is not None else use_threads()


def resolve_device(device: str = "auto") -> str:
    """``auto`` -> ``cuda`` when a GPU is usable, else ``cpu`` (never a hard-coded ``cuda:0``)."""
    if device == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    if device.startswith("cuda") and not torch.cuda.is_available():
        raise InputError(f"--device {device}: no CUDA GPU is available here (use --device cpu or auto)")
    if device != "cpu" and not device.startswith("cuda"):
        raise InputError(f"--device must be auto, cpu or cuda[:N]; got {device!r}")
    return device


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
