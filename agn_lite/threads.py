"""How torch and OpenCV use the CPU's cores: one policy, applied wherever the kit runs torch.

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

import cv2
import torch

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
