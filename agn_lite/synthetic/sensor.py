"""The depth sensor: noise, quantisation, and the small holes real sensors leave.

Depth is stored as float32 metres quantised to 1/512 m (about 2 mm, like a Kinect at 1 m),
with a few small NaN / 0 holes (``load_depth`` fills them).
"""

from __future__ import annotations

import functools

import cv2
import numpy as np

from .scale import IMAGE_HEIGHT, IMAGE_WIDTH
from .streams import RIG_STREAM, stream

DEPTH_STEP = 1.0 / 512  # depth quantisation (m): exact in float32, compresses well
_NOISE_PAD = 64


@functools.lru_cache(maxsize=2)
def _noise_field(seed: int, session: int) -> np.ndarray:
    """Depth sensor noise for a session, a little larger than an image (read-only): each image
    takes a window at a random offset, which is as good as fresh noise and much cheaper."""
    rng = stream(seed, RIG_STREAM, session, 1)
    shape = (IMAGE_HEIGHT + _NOISE_PAD, IMAGE_WIDTH + _NOISE_PAD)
    noise = np.float32(0.0004) * rng.standard_normal(shape, dtype=np.float32)
    noise.setflags(write=False)
    return noise


def depth_noise(seed, session, rng) -> np.ndarray:
    """One image's sensor noise (m): a window of its session's noise field, placed by ``rng``."""
    oy, ox = (int(v) for v in rng.integers(0, _NOISE_PAD, 2))
    return _noise_field(seed, session)[oy : oy + IMAGE_HEIGHT, ox : ox + IMAGE_WIDTH]


def sensor_depth(depth, visible, box, positives, rng) -> np.ndarray:
    """Quantise the depth like a sensor and punch a few small holes (NaN or 0), some on the
    object's outline where real sensors lose depth. ``visible``: the object's height (m) as
    the camera sees it; ``box``: the object's crop (x, y, w, h); no hole near a positive's centre."""
    holes = np.zeros(depth.shape, np.uint8)
    x0, y0, ww, hh = box
    crop = (visible[y0 : y0 + hh, x0 : x0 + ww] > 0.003).astype(np.uint8)
    edges = np.argwhere(cv2.morphologyEx(crop, cv2.MORPH_GRADIENT, np.ones((3, 3), np.uint8)) > 0) + [y0, x0]
    centres = [p.center for p in positives]
    n_edge, n_any = int(rng.integers(1, 5)), int(rng.integers(1, 5))
    spots = [edges[rng.integers(len(edges))][::-1] for _ in range(n_edge)] if len(edges) else []
    spots += [np.array([rng.uniform(0, IMAGE_WIDTH), rng.uniform(0, IMAGE_HEIGHT)]) for _ in range(n_any)]
    for spot in spots:
        if any(np.hypot(*(spot - c)) < 12 for c in centres):
            continue  # keep the labelled grasp centres measurable
        axes = (int(rng.integers(1, 5)), int(rng.integers(1, 4)))
        angle, value = float(rng.uniform(0, 180)), int(rng.integers(1, 3))  # 1: NaN, 2: 0
        cv2.ellipse(holes, (int(spot[0]), int(spot[1])), axes, angle, 0, 360, value, -1)
    depth = (np.round(depth / DEPTH_STEP) * DEPTH_STEP).astype(np.float32)
    depth[holes == 1] = np.nan
    depth[holes == 2] = 0
    return depth
