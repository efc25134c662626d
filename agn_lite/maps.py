"""Grasp maps: rectangles to per-pixel training targets, and predicted maps back to grasps (notebook 02).

Every pixel holds a grasp centred there: quality, angle and opening width. The angle is
encoded as (cos 2theta, sin 2theta), the same for theta and theta + pi and continuous
across the +-pi/2 wrap; the width as width / ``WIDTH_SCALE``, one constant both ways.
"""

from __future__ import annotations

import functools

import cv2
import numpy as np

from . import checks
from .grasp import Grasp, last_inside, wrap_angle

WIDTH_SCALE = 150.0  # px: widths are stored as width / WIDTH_SCALE, clipped to [0, 1]
MIN_WIDTH = 1.0  # px: the narrowest decoded opening (a Grasp needs a width above 0)


def draw_maps(rectangles, shape, shrink: float = 1 / 3):
    """The ground-truth ``(quality, angle, width)`` maps of ``rectangles``: float32 arrays of ``shape[:2]``.

    Each rectangle is drawn with its opening scaled by ``shrink`` (GG-CNN's centre third:
    only pixels near the middle of a grasp are good grasp centres): quality 1 inside,
    angle (radians) and width (pixels) written into the same pixels, the last rectangle winning.
    ``rectangles`` are :class:`~agn_lite.grasp.GraspRectangle` s or a K x 4 x 2 array of their corners.
    """
    corners = np.asarray([getattr(r, "corners", r) for r in rectangles], float).reshape(-1, 4, 2)
    opening = corners[:, 1] - corners[:, 0]
    angle = wrap_angle(np.arctan2(-opening[:, 1], opening[:, 0]))  # GraspRectangle.angle, for all at once
    width = np.hypot(opening[:, 0], opening[:, 1])
    length = np.hypot(*(corners[:, 2] - corners[:, 1]).T)
    # The centre third: the same grasp with its opening scaled (GraspRectangle.scaled_width).
    half_opening = np.stack([np.cos(angle), -np.sin(angle)], axis=1) * (width * shrink / 2)[:, None]
    half_jaw = np.stack([np.sin(angle), np.cos(angle)], axis=1) * (length / 2)[:, None]
    centre = corners.mean(axis=1)
    drawn = np.stack(
        [
            centre - half_opening - half_jaw,
            centre + half_opening - half_jaw,
            centre + half_opening + half_jaw,
            centre - half_opening + half_jaw,
        ],
        axis=1,
    )
    last = last_inside(drawn, shape)  # per pixel, the last rectangle that covers it (-1: none)
    inside = last >= 0
    q_map = inside.astype(np.float32)
    angle_map, width_map = np.zeros_like(q_map), np.zeros_like(q_map)
    angle_map[inside] = angle[last[inside]]
    width_map[inside] = width[last[inside]]
    return q_map, angle_map, width_map


def encode(q_map, angle_map, width_map) -> np.ndarray:
    """The network's 4 target channels (4, H, W) float32: quality, cos 2theta, sin 2theta, width / 150 in [0, 1]."""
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


@functools.cache
def _kernel(sigma: float) -> np.ndarray:
    """The 1-D kernel of :func:`_blur`: OpenCV's Gaussian, of the size it picks for float images (8 sigma + 1, odd)."""
    return cv2.getGaussianKernel(round(8 * sigma + 1) | 1, sigma).ravel()


def _reflect(index: np.ndarray, n: int) -> np.ndarray:
    """Indices beyond 0..n-1 mirrored as ``cv2.BORDER_REFLECT`` does (``fedcba|abcdef``), repeatedly on short sides."""
    index = np.mod(index, 2 * n)
    return np.where(index < n, index, 2 * n - 1 - index)


def _blur_at(image: np.ndarray, xs: np.ndarray, ys: np.ndarray, sigma: float) -> np.ndarray:
    """``_blur(image, sigma)[ys, xs]`` without blurring the rest: each pixel's window weighted by the kernel.

    The same values to float rounding (OpenCV sums in float32, this in float64).
    """
    if sigma <= 0:
        return image[ys, xs]
    kernel = _kernel(sigma)
    offsets = np.arange(len(kernel)) - len(kernel) // 2
    rows = _reflect(ys[:, None] + offsets, image.shape[0])  # peaks x kernel
    cols = _reflect(xs[:, None] + offsets, image.shape[1])
    windows = image[rows[:, :, None], cols[:, None, :]]  # peaks x kernel x kernel
    return np.einsum("pij,i,j->p", windows, kernel, kernel).astype(np.float32)


def _angle(cos2: np.ndarray, sin2: np.ndarray) -> np.ndarray:
    """Grasp angles from (smoothed) cos 2theta and sin 2theta, wrapped into [-pi/2, pi/2)."""
    angle = 0.5 * np.arctan2(sin2, cos2)
    angle[angle >= np.float32(np.pi / 2)] = np.float32(-np.pi / 2)  # atan2 gives +pi at sin = +0, cos < 0
    return angle


def _width_px(width: np.ndarray) -> np.ndarray:
    """Openings in pixels from (smoothed) width / 150, clipped to the targets' range."""
    return np.clip(width * np.float32(WIDTH_SCALE), MIN_WIDTH, WIDTH_SCALE)


def decode(q, cos2, sin2, width, sigma_quality: float = 2.0, sigma_angle: float = 2.0, sigma_width: float = 1.0):
    """The 4 predicted H x W channels as ``(quality, angle, width_px)`` maps.

    cos 2theta and sin 2theta are smoothed, not the angle: the average of +89 and -89 deg
    (the same grasp) would be 0 deg. Angles are wrapped into [-pi/2, pi/2); widths clipped
    to [``MIN_WIDTH``, ``WIDTH_SCALE``], the targets' range (a network can predict a negative width).
    """
    q = _blur(np.asarray(q, np.float32), sigma_quality)
    cos2 = _blur(np.asarray(cos2, np.float32), sigma_angle)
    sin2 = _blur(np.asarray(sin2, np.float32), sigma_angle)
    width = _blur(np.asarray(width, np.float32), sigma_width)
    return q, _angle(cos2, sin2), _width_px(width)


def _plateau_centre(labels: np.ndarray, stats: np.ndarray, k: int) -> tuple[int, int, float]:
    """``(x, y, depth)``: the most interior pixel of connected component ``k`` and its distance to the edge.

    Of the pixels farthest from the edge (within half a pixel), the one nearest their mean:
    a lone rectangle's centre, and inside one of two touching rectangles, not between them.
    """
    x, y, w, h, area = stats[k]
    if area == 1:
        return x, y, 1.0
    inside = np.pad(labels[y : y + h, x : x + w] == k, 1).astype(np.uint8)
    depth = cv2.distanceTransform(inside, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    cy, cx = np.nonzero(depth >= depth.max() - 0.5)
    best = np.argmin((cx - cx.mean()) ** 2 + (cy - cy.mean()) ** 2)
    return x + cx[best] - 1, y + cy[best] - 1, float(depth.max())


def find_peaks(q_map, n: int = 1, min_distance: int = 20, threshold: float = 0.2) -> tuple[np.ndarray, np.ndarray]:
    """The pixels ``(xs, ys)`` of the ``n`` best grasp centres in ``q_map``, best first (see :func:`detect_grasps`)."""
    n = checks.count(n, "n (the number of grasps)")
    q_map = np.asarray(q_map, np.float32)
    size = 2 * min_distance + 1
    local_max = cv2.dilate(q_map, np.ones((size, size), np.uint8), borderType=cv2.BORDER_REPLICATE)
    peaks = ((q_map >= local_max) & (q_map > threshold)).astype(np.uint8)
    rows, cols = np.flatnonzero(peaks.any(axis=1)), np.flatnonzero(peaks.any(axis=0))
    if len(rows) == 0:
        return np.zeros(0, int), np.zeros(0, int)
    # Labelling costs as much as the rest together: only the box around the peak pixels (often one pixel).
    top, left = rows[0], cols[0]
    box = peaks[top : rows[-1] + 1, left : cols[-1] + 1]
    count, labels, stats, _ = cv2.connectedComponentsWithStats(box, connectivity=8)
    centres = np.array([_plateau_centre(labels, stats, k) for k in range(1, count)])
    xs, ys, depth = centres[:, 0].astype(int) + left, centres[:, 1].astype(int) + top, centres[:, 2]
    kept = []
    for i in np.lexsort((-depth, -q_map[ys, xs])):  # best quality first; ties: the thicker plateau
        x, y = xs[i], ys[i]
        if any(np.hypot(x - kx, y - ky) < min_distance for kx, ky in kept):
            continue
        kept.append((x, y))
        if len(kept) == n:
            break
    return np.array([x for x, _ in kept], int), np.array([y for _, y in kept], int)


def _grasps(xs, ys, quality, angle, width, length_ratio: float) -> list[Grasp]:
    return [
        Grasp(float(x), float(y), float(a), float(w), length_ratio * float(w), float(q))
        for x, y, q, a, w in zip(xs, ys, quality, angle, width)
    ]


def detect_grasps(
    q_map, angle_map, width_map, n: int = 1, min_distance: int = 20, threshold: float = 0.2, length_ratio: float = 0.5
) -> list[Grasp]:
    """The ``n`` best grasps, best first: local maxima of ``q_map`` above ``threshold``.

    A peak is the maximum of its ``(2 min_distance + 1)``-square; a flat top (binary
    targets have large ones) is one peak at its most interior pixel, the thicker of two
    equal plateaus first. Peaks within ``min_distance`` px of a better one are dropped.
    Angle and width come from the peak's pixel; ``length = length_ratio * width`` (GG-CNN: 1/2).
    """
    q_map = np.asarray(q_map, np.float32)
    xs, ys = find_peaks(q_map, n, min_distance, threshold)
    return _grasps(xs, ys, q_map[ys, xs], angle_map[ys, xs], width_map[ys, xs], length_ratio)


def decode_grasps(
    q,
    cos2,
    sin2,
    width,
    n: int = 1,
    sigma_quality: float = 2.0,
    sigma_angle: float = 2.0,
    sigma_width: float = 1.0,
    length_ratio: float = 0.5,
    **peak_options,
) -> list[Grasp]:
    """``detect_grasps(*decode(q, cos2, sin2, width))`` for a fraction of the work: the same grasps.

    Only the quality map is smoothed whole (the peak search needs every pixel); angle and
    width are smoothed and decoded at the chosen peaks alone, each a weighted sum over
    the window the full blur would use there, borders mirrored alike.
    ``peak_options``: ``min_distance`` and ``threshold`` of :func:`find_peaks`.
    """
    q_map = _blur(np.asarray(q, np.float32), sigma_quality)
    xs, ys = find_peaks(q_map, n, **peak_options)
    cos2, sin2 = (_blur_at(np.asarray(c, np.float32), xs, ys, sigma_angle) for c in (cos2, sin2))
    width_px = _width_px(_blur_at(np.asarray(width, np.float32), xs, ys, sigma_width))
    return _grasps(xs, ys, q_map[ys, xs], _angle(cos2, sin2), width_px, length_ratio)
