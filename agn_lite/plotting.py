"""Figures for the lessons and the report: rectangles, grasp maps, curves, attention.

Pure drawing: each function takes arrays/grasps and an optional matplotlib ``Axes``
and returns what it drew, so notebooks and ``agn_lite.interactive`` share them.
"""

from __future__ import annotations

import cv2
import matplotlib.pyplot as plt
import numpy as np

from .grasp import Grasp, GraspRectangle

GOOD, BAD, PRED = (40, 200, 60), (230, 50, 40), (255, 200, 0)


def _rect(item) -> GraspRectangle:
    return item.to_rectangle() if isinstance(item, Grasp) else item


def draw_grasps(rgb: np.ndarray, items, color=PRED, thickness: int = 2) -> np.ndarray:
    """A copy of ``rgb`` with grasps/rectangles drawn: thin opening edges, thick jaw plates.

    The jaws are the edges p1->p2 and p3->p0 (see :mod:`agn_lite.grasp`); drawing them
    thicker shows where the gripper's fingers go. Used by ``predict --out``.
    """
    canvas = np.ascontiguousarray(rgb).copy()
    for item in items:
        p = np.round(_rect(item).corners).astype(np.int32)
        cv2.polylines(canvas, [p], True, color, max(1, thickness // 2), cv2.LINE_AA)
        for a, b in ((1, 2), (3, 0)):
            cv2.line(canvas, tuple(map(int, p[a])), tuple(map(int, p[b])), color, thickness + 1, cv2.LINE_AA)
    return canvas


def plot_rectangles(ax, items, color="lime", label: str | None = None, linewidth: float = 1.5):
    """Draw grasps/rectangles on a matplotlib axis; jaw plates drawn thicker (notebook 01)."""
    for i, item in enumerate(items):
        c = _rect(item).corners
        closed = np.vstack([c, c[:1]])
        ax.plot(closed[:, 0], closed[:, 1], color=color, linewidth=linewidth, label=label if i == 0 else None)
        for a, b in ((1, 2), (3, 0)):
            ax.plot(c[[a, b], 0], c[[a, b], 1], color=color, linewidth=linewidth * 2.5)


def show_maps(q, angle, width, rgb=None, axes=None, title: str = ""):
    """Quality, angle and width maps side by side (with the image first when given) (notebook 02)."""
    panels = ([("image", rgb, None, None)] if rgb is not None else []) + [
        ("quality", q, "viridis", (0, 1)),
        ("angle (deg)", np.degrees(angle), "twilight", (-90, 90)),  # cyclic colours: -90 meets +90
        ("width (px)", width, "magma", (0, 150)),
    ]
    if axes is None:
        _, axes = plt.subplots(1, len(panels), figsize=(3.2 * len(panels), 3.2))
    for ax, (name, image, cmap, limits) in zip(axes, panels):
        shown = ax.imshow(image, cmap=cmap, vmin=limits and limits[0], vmax=limits and limits[1])
        ax.set_title(f"{title} {name}".strip(), fontsize=9)
        ax.axis("off")
        if cmap:
            plt.colorbar(shown, ax=ax, fraction=0.046, pad=0.03)
    return axes


def to_display(x: np.ndarray) -> np.ndarray:
    """A preprocessed input tensor (C x H x W, mean-subtracted) back to a displayable H x W x 3 image."""
    x = np.asarray(x)
    image = x[:3].transpose(1, 2, 0) if x.shape[0] >= 3 else np.repeat(x[:1].transpose(1, 2, 0), 3, axis=2)
    return np.clip((image - image.min()) / max(float(np.ptp(image)), 1e-6), 0, 1)


def plot_history(histories: dict, axes=None):
    """Training loss and validation IoU-accuracy per epoch for several runs (the paper's Fig. 7)."""
    if axes is None:
        _, axes = plt.subplots(1, 2, figsize=(10, 3.4))
    for name, history in histories.items():
        epochs = [e["epoch"] for e in history["epochs"]]
        axes[0].plot(epochs, [e["train_loss"] for e in history["epochs"]], label=name)
        axes[1].plot(epochs, [100 * e["val_accuracy"] for e in history["epochs"]], label=name)
    axes[0].set(xlabel="epoch", ylabel="training loss", yscale="log", title="training loss")
    axes[1].set(xlabel="epoch", ylabel="accuracy (%)", ylim=(0, 101), title="validation accuracy (IoU > 0.25)")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend()
    return axes


def overlay_attention(ax, image: np.ndarray, alpha: np.ndarray, opacity: float = 0.5, title: str = "",
                      stretch: bool = False):
    """Attention coefficients (resized to the image) over the image; returns the mapping for a colorbar.

    ``stretch=False``: colours span alpha's whole range, 0 (suppressed) to 1 (passed).
    ``stretch=True``: they span this map's own min to max, so small variations show
    (the colorbar then shows those actual values). Notebook 04.
    """
    alpha = np.asarray(alpha, np.float32)
    lo, hi = (float(alpha.min()), float(alpha.max())) if stretch else (0.0, 1.0)
    if hi - lo < 1e-3:
        lo, hi = lo - 5e-4, hi + 5e-4
    resized = cv2.resize(alpha, image.shape[1::-1], interpolation=cv2.INTER_LINEAR)
    ax.imshow(image)
    shown = ax.imshow(resized, cmap="inferno", vmin=lo, vmax=hi, alpha=opacity)
    ax.set_title(title, fontsize=9)
    ax.axis("off")
    return shown


def plot_comparison(images, truths, outputs: dict, axes=None):
    """For each image: the image with ground truth (green) and, per model, its quality map and best grasp.

    ``outputs[name][i]`` is model ``name``'s raw 4 x H x W output on image ``i``; the
    best grasp is decoded with :func:`agn_lite.maps.decode` and ``detect_grasps``.
    The paper's Fig. 3 (FCN) vs Fig. 8 (AGN).
    """
    from .maps import decode, detect_grasps

    names = list(outputs)
    if axes is None:
        _, axes = plt.subplots(len(images), 1 + len(names), figsize=(3 * (1 + len(names)), 3 * len(images)),
                               squeeze=False)
    for row, (image, truth) in enumerate(zip(images, truths)):
        axes[row][0].imshow(image)
        plot_rectangles(axes[row][0], truth, color="lime")
        axes[row][0].set_title("image + ground truth", fontsize=9)
        for col, name in enumerate(names, start=1):
            q, angle, width = decode(*outputs[name][row])
            ax = axes[row][col]
            ax.imshow(q, cmap="viridis", vmin=0, vmax=1)
            plot_rectangles(ax, detect_grasps(q, angle, width), color="orange")
            ax.set_title(f"{name}: quality + best grasp", fontsize=9)
        for ax in axes[row]:
            ax.axis("off")
    return axes
