"""Polygons in object-local pixel coordinates (x right, y down), and their coverage of an image.

Objects are drawn as polygons: built here around the object's own origin, then placed
in the image by a 2x3 affine matrix (:func:`transform`) and filled anti-aliased
(:func:`fill`).
"""

from __future__ import annotations

import math

import cv2
import numpy as np


def ellipse(rx, ry, cx=0.0, cy=0.0, n=48) -> np.ndarray:
    """``n`` points around an axis-aligned ellipse of half-axes ``rx``, ``ry`` about ``(cx, cy)``."""
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.stack([cx + rx * np.cos(t), cy + ry * np.sin(t)], axis=1)


def circle(r, cx=0.0, cy=0.0, n=None) -> np.ndarray:
    """A circle of radius ``r``; by default with more points the larger it is (24-120)."""
    return ellipse(r, r, cx, cy, n or int(np.clip(r * 2.5, 24, 120)))


def rect(x0, y0, x1, y1) -> np.ndarray:
    """The axis-aligned rectangle from ``(x0, y0)`` to ``(x1, y1)``."""
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=float)


def rounded_rect(x0, y0, x1, y1, r) -> np.ndarray:
    """A rectangle with corners rounded to radius ``r`` (at most half its shorter side), 7 points a corner."""
    r = max(0.5, min(r, (x1 - x0) / 2, (y1 - y0) / 2))
    pts = []
    for cx, cy, a0 in [(x1 - r, y1 - r, 0), (x0 + r, y1 - r, 90), (x0 + r, y0 + r, 180), (x1 - r, y0 + r, 270)]:
        for a in np.radians(np.linspace(a0, a0 + 90, 7)):
            pts.append((cx + r * math.cos(a), cy + r * math.sin(a)))
    return np.array(pts)


def capsule(x0, x1, w, y=0.0) -> np.ndarray:
    """A bar from x0 to x1 along x, w wide, with round ends."""
    return rounded_rect(x0, y - w / 2, x1, y + w / 2, w / 2)


def rotate(points, degrees) -> np.ndarray:
    """``points`` turned about the origin, clockwise on screen (y down) for positive ``degrees``."""
    # OpenCV's angles turn counter-clockwise on screen, hence the minus; copied to a plain 2x2 array
    m = cv2.getRotationMatrix2D((0.0, 0.0), -degrees, 1.0)[:, :2].copy()
    return np.asarray(points, float) @ m.T


def turn(v, degrees) -> np.ndarray:
    """One vector ``v`` turned like :func:`rotate`."""
    return rotate([v], degrees)[0]


def perp(v) -> np.ndarray:
    """``v`` turned by 90 degrees."""
    return np.array([-v[1], v[0]], float)


def unit(v) -> np.ndarray:
    """``v`` scaled to length 1."""
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def transform(matrix, points) -> np.ndarray:
    """``points`` under a 2x3 affine ``matrix`` (the convention of ``cv2.warpAffine``)."""
    return np.asarray(points, float) @ matrix[:, :2].T + matrix[:, 2]


def fill(size, polygon, origin) -> np.ndarray:
    """Anti-aliased coverage (0..1 float32, ``size`` = (h, w)) of a polygon in image coordinates,
    in the window whose top-left pixel is ``origin``."""
    mask = np.zeros(size, np.uint8)
    # 4 fractional bits: OpenCV places the vertices to 1/16 px
    pts = np.round((np.asarray(polygon) - origin) * 16).astype(np.int32)
    cv2.fillPoly(mask, [pts], 255, cv2.LINE_AA, shift=4)
    return mask.astype(np.float32) / 255
