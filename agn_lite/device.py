"""Where the networks run: the device (CPU or a GPU) and how torch and OpenCV use the CPU's cores.

:func:`resolve_device` turns ``--device auto|cpu|cuda[:N]`` into a device, never a
hard-coded ``cuda:0``. The CPU thread policy is applied wherever the kit runs torch:

The kit's networks are thin (8-32 channels): each layer is a few milliseconds of work,
too little to share well between threads. Measured on this kit's 2-core reference
machine (``python -m agn_lite bench --train``, batch 8, data included):

=====================================  ===========  ==================================
torch threads                          idle         one other busy process
=====================================  ===========  ==================================
2, torch's default (OpenMP spin-wait)  80 ms/step   520 ms/step (the threads collapse)
2, ``OMP_WAIT_POLICY=PASSIVE``         104 ms/step  127 ms/step
1                                      94 ms/step   121 ms/step
=====================================  ===========  ==================================

So the kit gives torch **half the cores, at least one** (:func:`default_threads`) and
lets OpenMP threads sleep instead of spin while they wait (``OMP_WAIT_POLICY=PASSIVE``,
set by ``agn_lite/__init__.py`` before torch is imported). The cores left over are not
wasted: ``reproduce`` trains one run per core in separate processes, and the machine
stays responsive for the notebook's browser. OpenCV gets one thread: its pool costs
more than it saves on 224 x 224 crops (measured). ``AGN_LITE_THREADS=N`` (or the
standard ``OMP_NUM_THREADS``) overrides the choice.
"""

from __future__ import annotations

import os
import platform

import cv2
import torch

from .errors import InputError

ENV_VAR = "AGN_LITE_THREADS"


def default_threads() -> int:
    """``$AGN_LITE_THREADS``, else ``$OMP_NUM_THREADS``, else half the CPU cores (at least 1)."""
    for name in (ENV_VAR, "OMP_NUM_THREADS"):
        value = os.environ.get(name, "").strip()
        if value.isdigit() and int(value) > 0:
            return int(value)
    return max(1, (os.cpu_count() or 2) // 2)


def use_threads(n: int | None = None) -> int:
    """Set torch's intra-op threads to ``n`` (default :func:`default_threads`) and OpenCV's to 1; return ``n``."""
    n = default_threads() if n is None else int(n)
    if torch.get_num_threads() != n:
        torch.set_num_threads(n)
    cv2.setNumThreads(1)
    return n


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
