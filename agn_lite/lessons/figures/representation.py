"""Figures of the lessons: notebook 01: grasps and rectangles."""

from __future__ import annotations

import math

import cv2
import matplotlib.pyplot as plt
import numpy as np

from ... import checks
from ...grasp import as_rectangle
from .common import FAIL_COLOUR, GT_COLOUR, PRED_RGB, _off


def draw_grasps(rgb: np.ndarray, items, color=PRED_RGB, thickness: int = 2) -> np.ndarray:
    """A copy of ``rgb`` with grasps/rectangles drawn: thin opening edges, thick jaw plates.

    The jaws are the edges p1->p2 and p3->p0 (see :mod:`agn_lite.grasp`); drawing them
    thicker shows where the gripper's fingers go. Used by ``predict --out``.
    """
    checks.image(rgb, "draw_grasps: rgb")
    canvas = np.ascontiguousarray(rgb).copy()
    for item in items:
        p = np.round(as_rectangle(item).corners).astype(np.int32)
        cv2.polylines(canvas, [p], True, color, max(1, thickness // 2), cv2.LINE_AA)
        for a, b in ((1, 2), (3, 0)):
            cv2.line(canvas, tuple(map(int, p[a])), tuple(map(int, p[b])), color, thickness + 1, cv2.LINE_AA)
    return canvas


def draw_ranked_grasps(rgb: np.ndarray, grasps, color=PRED_RGB) -> np.ndarray:
    """A copy of ``rgb`` with ``grasps`` (best first) drawn by rank: the best boldest, each numbered 1, 2, ...

    The weaker ones are drawn first, so the best stays on top where grasps cross; each
    number sits above its rectangle's highest corner, outlined in black to read on any
    background. The instructor page, whose caption lists the qualities in the same order.
    """
    checks.image(rgb, "draw_ranked_grasps: rgb")
    canvas = np.ascontiguousarray(rgb).copy()
    for rank in reversed(range(len(grasps))):
        canvas = draw_grasps(canvas, [grasps[rank]], color, thickness=max(1, 3 - rank))
        corners = as_rectangle(grasps[rank]).corners
        x, y = corners[np.argmin(corners[:, 1])]
        at = (int(round(x)) - 5, max(14, int(round(y)) - 6))
        for ink, weight in (((0, 0, 0), 4), (color, 2)):
            cv2.putText(canvas, str(rank + 1), at, cv2.FONT_HERSHEY_SIMPLEX, 0.6, ink, weight, cv2.LINE_AA)
    return canvas


def plot_rectangles(ax, items, color=GT_COLOUR, label: str | None = None, linewidth: float = 1.5):
    """Draw grasps/rectangles on a matplotlib axis; jaw plates drawn thicker (notebook 01).

    Two lines however many rectangles: the closed outlines, then the jaw plates (the
    edges p1-p2 and p3-p0), each piece ended by a NaN point, where matplotlib lifts the
    pen. (Three lines per rectangle made an explorer's redraw slow on Cornell's many labels.)
    """
    corners = [as_rectangle(item).corners for item in items]
    if not corners:
        return
    gap = np.full((1, 2), np.nan)
    outlines = np.vstack([np.vstack([c, c[:1], gap]) for c in corners])
    jaws = np.vstack([np.vstack([c[[1, 2]], gap, c[[3, 0]], gap]) for c in corners])
    ax.plot(outlines[:, 0], outlines[:, 1], color=color, linewidth=linewidth, label=label)
    ax.plot(jaws[:, 0], jaws[:, 1], color=color, linewidth=linewidth * 2.5)


def draw_grasp(image: np.ndarray, grasp, ax=None, zoom: float | None = None):
    """The image with one grasp: rectangle, corners p0..p3, the opening arrow p0 -> p1 and the centre.

    ``zoom`` (pixels) crops the view to a square of that side around the grasp. Notebook 01.
    """
    checks.image(image, "draw_grasp: image")
    rect = as_rectangle(grasp)
    g = rect.to_grasp()
    if ax is None:
        _, ax = plt.subplots(figsize=(6.4, 4.8))
    ax.imshow(image)
    plot_rectangles(ax, [rect])
    c = rect.corners
    ax.annotate("", xy=c[1], xytext=c[0], arrowprops={"arrowstyle": "->", "color": "yellow", "lw": 2})
    for i, (x, y) in enumerate(c):
        box = {"facecolor": "black", "alpha": 0.55, "pad": 1, "linewidth": 0}
        ax.text(x, y, f" p{i}", color="white", fontsize=10, fontweight="bold", bbox=box)
    ax.plot(g.x, g.y, "o", color="yellow", markersize=5)
    if zoom:
        ax.set_xlim(g.x - zoom / 2, g.x + zoom / 2)
        ax.set_ylim(g.y + zoom / 2, g.y - zoom / 2)
    ax.set_title(
        f"centre ({g.x:.0f}, {g.y:.0f}) px, angle {math.degrees(g.angle):.0f} deg, "
        f"width {g.width:.0f} px, jaw {g.length:.0f} px",
        fontsize=9,
    )
    _off(ax)
    return ax


def draw_grasp_pair(image: np.ndarray, grasp, zoom: float | None = None):
    """Two panels: the whole image with the grasp, and a close-up labelling corners p0..p3 (notebook 01).

    The close-up is a square of side ``zoom`` px (default: three times the grasp's
    larger side, at least 90 px) around the grasp. Returns the figure.
    """
    checks.image(image, "draw_grasp_pair: image")
    rect = as_rectangle(grasp)
    g = rect.to_grasp()
    zoom = zoom or max(3 * max(g.width, g.length), 90)
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.9), gridspec_kw={"width_ratios": [4, 3]})
    axes[0].imshow(image)
    plot_rectangles(axes[0], [rect])
    x0, y0 = g.x - zoom / 2, g.y - zoom / 2
    axes[0].plot([x0, x0 + zoom, x0 + zoom, x0, x0], [y0, y0, y0 + zoom, y0 + zoom, y0], ":", color="yellow")
    axes[0].set_title(f"the whole image ({image.shape[1]}x{image.shape[0]} px); dotted: the close-up", fontsize=9)
    _off(axes[0])
    draw_grasp(image, rect, axes[1], zoom=zoom)
    fig.tight_layout()
    return fig


def draw_labels(image: np.ndarray, positives, negatives=(), margin: float = 25):
    """An image's labels in three panels: the whole image, then close-ups of its positive and negative rectangles.

    Rectangles of one object overlap at full-image scale; the close-ups (one square
    around all of the rectangles, plus ``margin`` px each side) draw them thin and keep
    the two kinds apart. Returns the figure (notebook 01).
    """
    checks.image(image, "draw_labels: image")
    checks.not_empty(positives, "draw_labels: positives", "grasp rectangles")
    rects = [as_rectangle(r) for r in (*positives, *negatives)]
    if rects:
        corners = np.concatenate([r.corners for r in rects])
        (x0, y0), (x1, y1) = corners.min(axis=0), corners.max(axis=0)
        side = max(x1 - x0, y1 - y0, 60) + 2 * margin
        cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    else:
        side, cx, cy = max(image.shape[:2]), image.shape[1] / 2, image.shape[0] / 2
    fig, axes = plt.subplots(1, 3, figsize=(11, 3.7), gridspec_kw={"width_ratios": [4, 3, 3]})
    axes[0].imshow(image)
    sx, sy = cx - side / 2, cy - side / 2
    axes[0].plot([sx, sx + side, sx + side, sx, sx], [sy, sy, sy + side, sy + side, sy], ":", color="yellow")
    axes[0].set_title(f"the whole image ({image.shape[1]}x{image.shape[0]} px); dotted: the close-ups", fontsize=9)
    for ax, items, colour, name in (
        (axes[1], positives, GT_COLOUR, "positive (cpos)"),
        (axes[2], negatives, FAIL_COLOUR, "negative (cneg)"),
    ):
        ax.imshow(image)
        plot_rectangles(ax, items, color=colour, linewidth=0.8)
        ax.set_xlim(cx - side / 2, cx + side / 2)
        ax.set_ylim(cy + side / 2, cy - side / 2)
        ax.set_title(f"{len(items)} {name}; thick: the jaws", fontsize=9)
    _off(*axes)
    fig.tight_layout()
    return fig
