"""Figures of the lessons: notebook 02: grasp maps."""

from __future__ import annotations

import cv2
import matplotlib.pyplot as plt
import numpy as np

from ...grasp import GraspRectangle
from .common import _off
from .representation import plot_rectangles

NO_GRASP = "0.55"  # the grey of the pixels where q = 0 in notebook 02's angle and width maps
ANGLE_TICKS = (-90, -45, 0, 45, 90)


def _map_panel(ax, image, cmap, limits, title, q=None, note="", ticks=None):
    """One map and its colorbar; given ``q``, only the pixels where q > 0, grey (``NO_GRASP``) elsewhere.

    ``note`` is written under the panel. Notebook 02.
    """
    if q is not None:
        image = np.where(np.asarray(q) > 0, image, np.nan)
    shown = ax.imshow(image, cmap=plt.get_cmap(cmap).with_extremes(bad=NO_GRASP), vmin=limits[0], vmax=limits[1])
    ax.set_title(title, fontsize=9)
    ax.set(xticks=[], yticks=[])
    ax.spines[:].set_visible(False)
    ax.set_xlabel(note, fontsize=8)
    ax.figure.colorbar(shown, ax=ax, fraction=0.046, pad=0.03, ticks=ticks)


def _row(count: int, axes, height: float = 2.9):
    """``axes`` when given, else a row of ``count`` panels 10 in wide, laid out so that no colorbar overlaps."""
    return axes if axes is not None else plt.figure(figsize=(10, height), layout="constrained").subplots(1, count)


MAP_TITLES = ("image", "quality", "angle (deg)", "width (px)")


def show_maps(q, angle, width, rgb=None, axes=None, title: str = "", masked: bool = True):
    """Quality, angle and width maps side by side (with the image first when given) (notebook 02).

    With ``masked`` the angle and width are shown only where q > 0 and grey elsewhere:
    :func:`agn_lite.maps.draw_maps` writes 0 there, a filler that would look like a 0 deg
    grasp. The angle's colours are cyclic ('twilight' over [-90, 90) deg), so -90 and
    +90 deg, one grasp, look alike. ``masked=False`` shows the stored values everywhere.
    """
    axes = _row(3 + (rgb is not None), axes)
    image, quality, angle_title, width_title = (f"{title} {name}".strip() for name in MAP_TITLES)
    if rgb is not None:
        axes[0].imshow(rgb)
        axes[0].set_title(image, fontsize=9)
        _off(axes[0])
    where, note = (q, "grey: q = 0, no grasp") if masked else (None, "")
    _map_panel(axes[-3], q, "viridis", (0, 1), quality)
    _map_panel(axes[-2], np.degrees(angle), "twilight", (-90, 90), angle_title, where, note, ANGLE_TICKS)
    _map_panel(axes[-1], width, "magma", (0, 150), width_title, where, note)
    return axes


def show_targets(targets, axes=None, masked: bool = True):
    """The network's 4 targets (:func:`agn_lite.maps.encode`): quality, cos 2θ, sin 2θ, width / 150 (notebook 02).

    With ``masked`` the last three are shown only where the quality is above 0 and grey
    elsewhere; the note under each says what the target holds there (cos 2θ = 1,
    sin 2θ = 0, width 0: the filler angle 0, encoded -- the loss counts those pixels
    too). ``masked=False`` shows the stored values everywhere. Returns the axes.
    """
    targets = np.asarray(targets)
    q, axes = targets[0], _row(4, axes, 2.7)
    _map_panel(axes[0], q, "viridis", (0, 1), "quality")
    names, cmaps = ("cos 2θ", "sin 2θ", "width / 150"), ("coolwarm", "coolwarm", "magma")
    for ax, channel, name, cmap, low in zip(axes[1:], targets[1:], names, cmaps, (-1, -1, 0)):
        outside = np.unique(channel[q <= 0])
        stored = f"{outside[0]:.3g}" if outside.size == 1 else "various"
        note = f"grey: q = 0, target {stored} there" if masked and outside.size else ""
        _map_panel(ax, channel, cmap, (low, 1), name, q if masked else None, note)
    return axes


def show_quality_maps(crop: np.ndarray, rectangles, quality_maps: dict):
    """The crop with its rectangles, then each quality map of ``quality_maps`` (``{name: map}``) (notebook 02).

    Each title counts the map's pixels with q > 0. Returns the figure.
    """
    fig, axes = plt.subplots(1, 1 + len(quality_maps), figsize=(10, 3.4), layout="constrained")
    axes[0].imshow(crop)
    plot_rectangles(axes[0], rectangles, linewidth=1)
    axes[0].set_title("crop + rectangles", fontsize=10)
    for ax, (name, q) in zip(axes[1:], quality_maps.items()):
        ax.imshow(q, cmap="viridis", vmin=0, vmax=1)
        ax.set_title(f"{name}: {int((np.asarray(q) > 0).sum())} pixels", fontsize=10)
    _off(*axes)
    return fig


def show_augmentations(dataset, index: int = 0, count: int = 4):
    """``count`` draws of sample ``index`` of an augmenting dataset: inputs with rectangles, over their quality targets.

    ``dataset`` is a :class:`agn_lite.data.GraspDataset` with ``augment=True``: every
    ``dataset[index]`` is a fresh random transform. The inputs are shown with
    :func:`to_display`, each panel kept to its crop (rectangles may cross its edge).
    Notebook 02. Returns the figure.
    """
    fig, axes = plt.subplots(2, count, figsize=(10, 5), layout="constrained", squeeze=False)
    for col in range(count):
        x, y, corners = (np.asarray(item) for item in dataset[index])
        image = to_display(x)
        axes[0, col].imshow(image)
        plot_rectangles(axes[0, col], [GraspRectangle(c) for c in corners], linewidth=0.8)
        axes[0, col].set(xlim=(-0.5, image.shape[1] - 0.5), ylim=(image.shape[0] - 0.5, -0.5))
        axes[0, col].set_title(f"draw {col + 1}: input", fontsize=9)
        axes[1, col].imshow(y[0], cmap="viridis", vmin=0, vmax=1)
        axes[1, col].set_title("its quality target", fontsize=9)
    _off(*axes.flat)
    return fig


def draw_maps_view(crop: np.ndarray, rectangles, maps, shrink: float):
    """The crop with its rectangles (and their shrunk centre parts, dashed) next to the three maps.

    ``maps`` is ``(quality, angle, width)`` as :func:`agn_lite.maps.draw_maps` returns
    them, drawn by :func:`show_maps` (angle and width grey where q = 0). The maps
    explorer's figure (notebook 02). Returns the figure.
    """
    axes = _row(4, None)
    axes[0].imshow(crop)
    plot_rectangles(axes[0], rectangles, linewidth=1)
    for r in rectangles:
        c = r.scaled_width(shrink).corners
        axes[0].plot(*np.vstack([c, c[:1]]).T, "--", color="white", linewidth=0.8)
    axes[0].set(xlim=(-0.5, crop.shape[1] - 0.5), ylim=(crop.shape[0] - 0.5, -0.5))  # rectangles may cross the edge
    axes[0].set_title(f"crop, labels (dashed: x{shrink:.2f})", fontsize=9)
    _off(axes[0])
    show_maps(*maps, axes=axes[1:])
    return axes[0].figure


def depth_to_rgb(depth: np.ndarray) -> np.ndarray:
    """A depth image (H x W, metres) as grey levels (H x W x 3 uint8), its nearest-to-farthest range stretched."""
    grey = cv2.normalize(depth, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)
    return cv2.cvtColor(grey, cv2.COLOR_GRAY2RGB)


def to_display(x: np.ndarray) -> np.ndarray:
    """A preprocessed input tensor (C x H x W, mean-subtracted) back to a displayable H x W x 3 image (notebook 02)."""
    x = np.asarray(x)
    image = x[:3].transpose(1, 2, 0) if x.shape[0] >= 3 else np.repeat(x[:1].transpose(1, 2, 0), 3, axis=2)
    return np.clip((image - image.min()) / max(float(np.ptp(image)), 1e-6), 0, 1)
