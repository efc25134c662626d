"""Grasp maps: from rectangles to per-pixel targets and back again (notebook 02).

A pixelwise grasp network predicts, for every pixel, a grasp *centred there*:
a quality q (how good a grasp centred on this pixel is), an angle theta and an
opening width w. This module draws those maps from labelled rectangles (the
training targets) and turns predicted maps back into grasps (the detection).

* :func:`draw_maps` -- quality / angle / width maps. Each rectangle is drawn shrunk
  to the centre third of its opening (full jaw length): only pixels near the middle
  of a good grasp are themselves good grasp centres.
* :func:`encode` / :func:`decode` -- the network's 4 channels. The angle is encoded
  as (cos 2theta, sin 2theta): theta and theta + pi are the same grasp and must get
  the same target, and the encoding is continuous across the +-pi/2 wrap. Width is
  divided by ``WIDTH_SCALE`` = 150 px, the one constant used in both directions.
* :func:`detect_grasps` -- local maxima of quality, best first.
"""

from __future__ import annotations

import cv2
import numpy as np

from . import checks
from .errors import InputError
from .grasp import Grasp, polygon_mask

WIDTH_SCALE = 150.0  # px: widths are stored as width / WIDTH_SCALE, clipped to [0, 1]
MIN_WIDTH = 1.0  # px: the narrowest decoded opening (a Grasp needs a width above 0)


def draw_maps(rectangles, shape, shrink: float = 1 / 3, quality: str = "binary"):
    """Draw the ground-truth ``(quality, angle, width)`` maps of ``rectangles`` on an image of ``shape``.

    Each rectangle is redrawn with its opening scaled by ``shrink`` about its centre
    and its full jaw length (GG-CNN's "centre third"). ``quality="binary"`` writes
    1 inside, 0 outside; ``quality="gaussian"`` (an ablation) writes a 2-D Gaussian
    peaked at the rectangle's centre, with sigma a quarter of the shrunk side, keeping
    the highest value where rectangles overlap. Angle (radians) and width (pixels) are
    written into the same pixels, the last rectangle winning, as in the reference code.
    Returns three float32 arrays of ``shape[:2]``. Introduced in notebook 02.
    """
    if quality not in ("binary", "gaussian"):
        raise InputError(f"quality must be 'binary' or 'gaussian', got {quality!r}")
    height, width = shape[:2]
    q_map = np.zeros((height, width), np.float32)
    angle_map = np.zeros_like(q_map)
    width_map = np.zeros_like(q_map)
    if quality == "gaussian":
        ys, xs = np.mgrid[0:height, 0:width].astype(np.float32)
    for rectangle in rectangles:
        grasp = rectangle.to_grasp()
        centre_part = Grasp(grasp.x, grasp.y, grasp.angle, grasp.width * shrink, grasp.length)  # = scaled_width
        inside = polygon_mask(centre_part.to_rectangle().corners, shape)
        if quality == "binary":
            q_map[inside] = 1.0
        else:
            # Coordinates along the opening (u) and the jaw (v), relative to the centre.
            dx, dy = xs[inside] - grasp.x, ys[inside] - grasp.y
            u = dx * np.cos(grasp.angle) - dy * np.sin(grasp.angle)
            v = dx * np.sin(grasp.angle) + dy * np.cos(grasp.angle)
            su, sv = max(grasp.width * shrink / 4, 0.5), max(grasp.length / 4, 0.5)
            q_map[inside] = np.maximum(q_map[inside], np.exp(-0.5 * ((u / su) ** 2 + (v / sv) ** 2)))
        angle_map[inside] = grasp.angle
        width_map[inside] = grasp.width
    return q_map, angle_map, width_map


def encode(q_map, angle_map, width_map) -> np.ndarray:
    """The network's 4 target channels: quality, cos 2theta, sin 2theta, width / 150 (clipped to [0, 1]).

    Returns a float32 array of shape (4, H, W). Introduced in notebook 02.
    """
    return np.stack(
        [
            q_map,
            np.cos(2 * angle_map),
            np.sin(2 * angle_map),
            np.clip(width_map / WIDTH_SCALE, 0.0, 1.0),
        ]
    ).astype(np.float32)


def _blur(image: np.ndarray, sigma: float) -> np.ndarray:
    if sigma <= 0:
        return image
    return cv2.GaussianBlur(image, (0, 0), sigmaX=sigma, borderType=cv2.BORDER_REFLECT)


def decode(q, cos2, sin2, width, sigma_quality: float = 2.0, sigma_angle: float = 2.0, sigma_width: float = 1.0):
    """Turn the 4 predicted channels into ``(quality, angle, width_px)`` maps.

    Quality, cos 2theta and sin 2theta are smoothed with Gaussians before the angle is
    computed as 0.5 * atan2(sin, cos). Smoothing the angle itself would be wrong: an
    average of +89 deg and -89 deg (the same grasp, 2 deg apart) is 0 deg. The angle is
    wrapped into [-pi/2, pi/2), the kit's convention (atan2 alone can give exactly +pi/2).
    Width is scaled back by the same ``WIDTH_SCALE`` used by :func:`encode` and clipped
    to [``MIN_WIDTH``, ``WIDTH_SCALE``]: the range the targets span (a network can
    predict a negative width, which is no opening at all).
    Inputs are H x W arrays (numpy, float). Introduced in notebook 02.
    """
    q = _blur(np.asarray(q, np.float32), sigma_quality)
    cos2 = _blur(np.asarray(cos2, np.float32), sigma_angle)
    sin2 = _blur(np.asarray(sin2, np.float32), sigma_angle)
    width_px = _blur(np.asarray(width, np.float32), sigma_width) * np.float32(WIDTH_SCALE)
    angle = 0.5 * np.arctan2(sin2, cos2)
    angle[angle >= np.float32(np.pi / 2)] = np.float32(-np.pi / 2)  # atan2 gives +pi at sin = +0, cos < 0
    return q, angle, np.clip(width_px, MIN_WIDTH, WIDTH_SCALE)


def _plateau_centre(labels: np.ndarray, stats: np.ndarray, k: int) -> tuple[int, int, float]:
    """The most interior pixel ``(x, y)`` of connected component ``k``, and its depth.

    Its pixels farthest from the component's edge (distance transform, within half a
    pixel of the maximum) form the medial axis of the thickest part; of those, the
    one nearest their mean. For a lone rectangle that is its centre; for touching
    rectangles it stays inside one of them instead of falling between them. The depth
    (distance to the edge, 1 for a single pixel) ranks plateaus of equal quality.
    """
    x, y, w, h, area = stats[k]
    if area == 1:
        return x, y, 1.0
    inside = np.pad(labels[y : y + h, x : x + w] == k, 1).astype(np.uint8)
    depth = cv2.distanceTransform(inside, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    cy, cx = np.nonzero(depth >= depth.max() - 0.5)
    best = np.argmin((cx - cx.mean()) ** 2 + (cy - cy.mean()) ** 2)
    return x + cx[best] - 1, y + cy[best] - 1, float(depth.max())


def detect_grasps(
    q_map, angle_map, width_map, n: int = 1, min_distance: int = 20, threshold: float = 0.2, length_ratio: float = 0.5
) -> list[Grasp]:
    """The ``n`` best grasps: local maxima of ``q_map`` above ``threshold``, best first.

    A pixel is a peak when it equals the maximum of the ``(2 min_distance + 1)``-square
    around it and exceeds ``threshold``. A flat top (a binary ground-truth map has
    large ones) is one peak, placed at its most interior pixel (see ``_plateau_centre``);
    of two equally good plateaus the thicker one comes first.
    Peaks closer than ``min_distance`` pixels (Euclidean) to a better one are dropped
    (non-maximum suppression). Each grasp takes angle and width from its pixel; the
    network predicts no jaw size, so ``length = length_ratio * width`` (GG-CNN: 1/2).
    ``n`` must be at least 1. Introduced in notebook 02.
    """
    n = checks.count(n, "n (the number of grasps)")
    q_map = np.asarray(q_map, np.float32)
    size = 2 * min_distance + 1
    local_max = cv2.dilate(q_map, np.ones((size, size), np.uint8), borderType=cv2.BORDER_REPLICATE)
    peaks = ((q_map >= local_max) & (q_map > threshold)).astype(np.uint8)
    count, labels, stats, _ = cv2.connectedComponentsWithStats(peaks, connectivity=8)
    centres = np.array([_plateau_centre(labels, stats, k) for k in range(1, count)]).reshape(-1, 3)
    xs, ys, depth = centres[:, 0].astype(int), centres[:, 1].astype(int), centres[:, 2]
    by_quality = np.lexsort((-depth, -q_map[ys, xs]))  # best quality first; ties: the thicker plateau
    grasps, kept = [], []
    for i in by_quality:
        point = np.array([xs[i], ys[i]], float)
        if any(np.hypot(*(point - k)) < min_distance for k in kept):
            continue
        kept.append(point)
        w = float(width_map[ys[i], xs[i]])
        grasps.append(
            Grasp(
                float(xs[i]),
                float(ys[i]),
                float(angle_map[ys[i], xs[i]]),
                w,
                length_ratio * w,
                float(q_map[ys[i], xs[i]]),
            )
        )
        if len(grasps) == n:
            break
    return grasps
