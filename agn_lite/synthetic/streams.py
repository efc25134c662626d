"""Random streams, and which object each image shows.

Every object, image and rig session draws from its own stream of ``(seed, key)``, never
from a shared one: so image k is a function of ``(seed, k)`` only, whatever ``n`` is, and
an object keeps its looks in every image that shows it.
"""

from __future__ import annotations

import numpy as np

#: The first key of a stream: what it is for (its other keys say which one).
OBJECT_STREAM, IMAGE_STREAM, RIG_STREAM = 1, 2, 3


def stream(seed: int, *key: int) -> np.random.Generator:
    """An independent random stream for (seed, key): objects and images never share one."""
    return np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=tuple(int(k) for k in key)))


def _views_of_object(seed: int, j: int) -> int:
    """How many images show object j (2-5, mean ~3.7 as in Cornell)."""
    return int(stream(seed, OBJECT_STREAM, j, 0).choice([2, 3, 4, 5], p=[0.12, 0.26, 0.35, 0.27]))


_OBJECT_STARTS: dict[int, list[int]] = {}  # seed -> first image of objects 0, 1, 2, ... (grown on demand)


def object_of_image(index: int, seed: int = 0) -> tuple[int, int]:
    """``(object number, view number)`` of image ``index``: consecutive images show one object."""
    if index < 0:
        raise ValueError(f"image index must be >= 0, got {index}")
    starts = _OBJECT_STARTS.setdefault(int(seed), [0])
    while starts[-1] <= index:
        starts.append(starts[-1] + _views_of_object(seed, len(starts) - 1))
    j = int(np.searchsorted(starts, index, side="right")) - 1
    return j, index - starts[j]
