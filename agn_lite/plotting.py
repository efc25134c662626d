"""Every figure of the lessons and of the report, one function per figure (notebooks 01-05, ``reproduce``).

Pure drawing on matplotlib: each function takes images, grasps, maps or histories (and,
for the attention figures, the AGN whose gates it shows) and either draws on the
``Axes`` it is given, returning them, or makes a new figure and returns it. The
notebooks call them directly, the views of :mod:`agn_lite.interactive` redraw them
live, and ``reproduce`` saves them for its report.

==============================  ========  ================================================
figure                          notebook  what
==============================  ========  ================================================
:func:`plot_rectangles`         01        rectangles on an axis, jaw plates thicker
:func:`draw_grasp`              01        one grasp: corners p0..p3, opening arrow, centre
:func:`draw_grasp_pair`         01        the whole image and a close-up of one grasp
:func:`draw_labels`             01        an image's positive and negative labels, close up
:func:`draw_grasps`             --        rectangles drawn into the pixels (``predict --out``)
:func:`show_maps`               02        quality, angle and width maps (angle, width grey where q = 0)
:func:`show_targets`            02        the four target channels of ``maps.encode``
:func:`show_quality_maps`       02        a crop and its rectangles beside quality maps
:func:`show_augmentations`      02        random crops of one sample and their quality targets
:func:`draw_maps_view`          02        a crop with its rectangles beside their maps
:func:`to_display`              02        a network input back to a displayable image
:func:`plot_history`            03        training loss, validation accuracy and IoU (Fig. 7)
:func:`plot_comparison`         03        quality map and best grasp per model (Fig. 3 vs 8)
:func:`draw_architecture`       03        the AGN / FCN as boxes and arrows, shapes measured
:func:`plot_seed_spread`        03        accuracy per seed and mean ± sd per model
:func:`overlay_attention`       04        alpha over the image
:func:`draw_attention_grid`     04        alpha2 and alpha1 of one or more AGNs, per image
:func:`plot_alpha_histograms`   04        alpha inside the labels vs elsewhere
:func:`draw_attention_view`     04        the attention explorer's figure
:func:`draw_alpha_scales`       04        alpha alone, on the absolute and a stretched scale
:func:`draw_gate_ablations`     04        the quality map with alpha attending, := its mean, := 1
:func:`plot_jaccard_sweep`      05        accuracy against the Jaccard threshold (Table I)
:func:`draw_metric_view`        05        the metric explorer's figure
==============================  ========  ================================================
"""

from __future__ import annotations

import math

import cv2
import matplotlib.pyplot as plt
import numpy as np

from .attention import GATES, alpha_inside_outside, alpha_mask, attention_maps, gate_mode
from .grasp import GraspRectangle, as_rectangle
from .maps import decode, detect_grasps
from .paper import JACCARDS

GT_COLOUR, PRED_COLOUR = "lime", "orange"  # labels and predictions, in every figure
PASS_COLOUR, FAIL_COLOUR = "#2a9d3f", "#d62728"
PRED_RGB = (255, 200, 0)  # predictions drawn into an image's pixels


def _off(*axes) -> None:
    for ax in axes:
        ax.axis("off")


def _colorbar(shown, ax) -> None:
    """A slim colorbar beside ``ax`` for the image ``shown`` on it."""
    ax.figure.colorbar(shown, ax=ax, fraction=0.046, pad=0.03)


# --- notebook 01: grasps and rectangles -----------------------------------------------------


def draw_grasps(rgb: np.ndarray, items, color=PRED_RGB, thickness: int = 2) -> np.ndarray:
    """A copy of ``rgb`` with grasps/rectangles drawn: thin opening edges, thick jaw plates.

    The jaws are the edges p1->p2 and p3->p0 (see :mod:`agn_lite.grasp`); drawing them
    thicker shows where the gripper's fingers go. Used by ``predict --out``.
    """
    canvas = np.ascontiguousarray(rgb).copy()
    for item in items:
        p = np.round(as_rectangle(item).corners).astype(np.int32)
        cv2.polylines(canvas, [p], True, color, max(1, thickness // 2), cv2.LINE_AA)
        for a, b in ((1, 2), (3, 0)):
            cv2.line(canvas, tuple(map(int, p[a])), tuple(map(int, p[b])), color, thickness + 1, cv2.LINE_AA)
    return canvas


def plot_rectangles(ax, items, color=GT_COLOUR, label: str | None = None, linewidth: float = 1.5):
    """Draw grasps/rectangles on a matplotlib axis; jaw plates drawn thicker (notebook 01)."""
    for i, item in enumerate(items):
        c = as_rectangle(item).corners
        closed = np.vstack([c, c[:1]])
        ax.plot(closed[:, 0], closed[:, 1], color=color, linewidth=linewidth, label=label if i == 0 else None)
        for a, b in ((1, 2), (3, 0)):
            ax.plot(c[[a, b], 0], c[[a, b], 1], color=color, linewidth=linewidth * 2.5)


def draw_grasp(image: np.ndarray, grasp, ax=None, zoom: float | None = None):
    """The image with one grasp: rectangle, corners p0..p3, the opening arrow p0 -> p1 and the centre.

    ``zoom`` (pixels) crops the view to a square of that side around the grasp. Notebook 01.
    """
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
    ax.axis("off")
    return ax


def draw_grasp_pair(image: np.ndarray, grasp, zoom: float | None = None):
    """Two panels: the whole image with the grasp, and a close-up labelling corners p0..p3 (notebook 01).

    The close-up is a square of side ``zoom`` px (default: three times the grasp's
    larger side, at least 90 px) around the grasp. Returns the figure.
    """
    rect = as_rectangle(grasp)
    g = rect.to_grasp()
    zoom = zoom or max(3 * max(g.width, g.length), 90)
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.9), gridspec_kw={"width_ratios": [4, 3]})
    axes[0].imshow(image)
    plot_rectangles(axes[0], [rect])
    x0, y0 = g.x - zoom / 2, g.y - zoom / 2
    axes[0].plot([x0, x0 + zoom, x0 + zoom, x0, x0], [y0, y0, y0 + zoom, y0 + zoom, y0], ":", color="yellow")
    axes[0].set_title(f"the whole image ({image.shape[1]}x{image.shape[0]} px); dotted: the close-up", fontsize=9)
    axes[0].axis("off")
    draw_grasp(image, rect, axes[1], zoom=zoom)
    fig.tight_layout()
    return fig


def draw_labels(image: np.ndarray, positives, negatives=(), margin: float = 25):
    """An image's labels in three panels: the whole image, then close-ups of its positive and negative rectangles.

    Rectangles of one object overlap at full-image scale; the close-ups (one square
    around all of the rectangles, plus ``margin`` px each side) draw them thin and keep
    the two kinds apart. Returns the figure (notebook 01).
    """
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


# --- notebook 02: grasp maps --------------------------------------------------------------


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
        axes[0].axis("off")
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
    axes[0].axis("off")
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


# --- notebook 03: training and the two networks' maps -------------------------------------


def plot_history(histories: dict, axes=None):
    """Training loss, validation accuracy and validation mean IoU of several runs (the paper's Fig. 7).

    ``histories`` maps a run's name to its history dict (``train``'s return value or
    :func:`agn_lite.checkpoint.load_history`). The x axis counts training batches
    (epochs x batches per epoch), so runs with epochs of different lengths line up.
    Notebook 03 and ``reproduce``'s curves.png.
    """
    fig = None
    if axes is None:
        fig, axes = plt.subplots(1, 3, figsize=(10, 3.3))
    for name, history in histories.items():
        per_epoch = history["config"]["batches_per_epoch"]
        x = [e["epoch"] * per_epoch for e in history["epochs"]]
        style = {"marker": "o", "markersize": 3, "label": name}  # a one-epoch run is a single point
        axes[0].plot(x, [e["train_loss"] for e in history["epochs"]], **style)
        axes[1].plot(x, [100 * e["val_accuracy"] for e in history["epochs"]], **style)
        axes[2].plot(x, [e["val_iou"] for e in history["epochs"]], **style)
    axes[0].set(ylabel="training loss", yscale="log", title="training loss")
    axes[1].set(ylabel="accuracy (%)", ylim=(0, 101), title="validation accuracy (IoU > 0.25)")
    axes[2].set(ylabel="mean IoU", ylim=(0, 1), title="validation IoU")
    sizes = {h["config"].get("batch_size") for h in histories.values()}
    crops = f" (of {sizes.pop()} crops)" if len(sizes) == 1 and None not in sizes else ""
    for ax in axes:
        ax.set_xlabel(f"training batches{crops}")
        ax.grid(alpha=0.3)
        ax.title.set_fontsize(9)
        ax.legend(fontsize=7)
    if fig is not None:
        fig.tight_layout()
    return axes


def plot_comparison(images, truths, outputs: dict, axes=None):
    """For each image: the image with ground truth (green) and, per model, its quality map and best grasp.

    ``outputs[name][i]`` is model ``name``'s raw 4 x H x W output on image ``i``; the
    best grasp is decoded with :func:`agn_lite.maps.decode` and ``detect_grasps``.
    The paper's Fig. 3 (FCN) vs Fig. 8 (AGN). Notebook 03 and ``reproduce``'s grasp_maps.png.
    """
    names = list(outputs)
    if axes is None:
        size = (3 * (1 + len(names)), 3 * len(images))
        _, axes = plt.subplots(len(images), 1 + len(names), figsize=size, squeeze=False)
    for row, (image, truth) in enumerate(zip(images, truths)):
        axes[row][0].imshow(image)
        plot_rectangles(axes[row][0], truth)
        axes[row][0].set_title("image + ground truth", fontsize=9)
        for col, name in enumerate(names, start=1):
            q, angle, width = decode(*outputs[name][row])
            ax = axes[row][col]
            ax.imshow(q, cmap="viridis", vmin=0, vmax=1)
            plot_rectangles(ax, detect_grasps(q, angle, width), color=PRED_COLOUR)
            ax.set_title(f"{name}: quality + best grasp", fontsize=9)
        _off(*axes[row])
    return axes


def _block_text(block) -> str:
    """What a block of :mod:`agn_lite.models` does, read off its first layer: ``"sep 3×3, stride 2"`` etc."""
    first = next(iter(block.children()), block)
    k = "×".join(map(str, first.kernel_size))
    kind = "sep " if first.groups > 1 else ("" if k == "1×1" else "conv ")
    text = f"{kind}{k}" + (" conv" if k == "1×1" else "")
    if max(first.stride) > 1:
        text += f", stride {first.stride[0]}"
    if max(first.dilation) > 1:
        text += f", dilation {first.dilation[0]}"
    return text


def _architecture_shapes(model, size: int) -> dict:
    """Output shape ``(C, H, W)`` of each named block of an AGN/FCN, and of each gate's alpha, on one input."""
    import torch  # here: the lessons' other figures need no torch

    shapes, hooks = {}, []
    for name, child in model.named_children():
        if child is None:
            continue

        def keep(module, inputs, output, name=name):
            out = output[1] if isinstance(output, tuple) else output  # a gate returns (f * alpha, alpha)
            shapes[name] = tuple(out.shape[1:])

        hooks.append(child.register_forward_hook(keep))
    was_training = model.training
    try:
        model.eval()
        with torch.no_grad():
            shapes["maps"] = tuple(model(torch.zeros(1, model.in_channels, size, size)).shape[1:])
    finally:
        model.train(was_training)
        for hook in hooks:
            hook.remove()
    shapes["input"] = (model.in_channels, size, size)
    return shapes


def draw_architecture(models, size: int = 224, fontsize: float = 8.5):
    """The AGN (or the FCN) as boxes and arrows: every block, its channels and resolution, the skips and gates.

    ``models`` is one :class:`~agn_lite.models.AGN` / :class:`~agn_lite.models.FCN` or
    ``{title: model}`` for panels side by side. Channel counts and resolutions are
    measured by running the model once on a ``size`` × ``size`` input; the layer kinds
    (sep = depthwise-separable, stride, dilation) are read off its layers. Encoder on
    the left (resolution falling downwards), decoder on the right, the two skips across;
    an AGN's skip passes its gate (orange), which also takes the decoder's upsampled
    ``g``; an FCN's skip goes straight into the concatenation. Notebook 03. Returns the figure.
    """
    models = models if isinstance(models, dict) else {"": models}
    fig, axes = plt.subplots(1, len(models), figsize=(6.6 * len(models), 6.2), squeeze=False)
    for ax, (title, model) in zip(axes[0], models.items()):
        _draw_architecture(ax, model, size, fontsize)
        ax.set_title(title or type(model).__name__, fontsize=fontsize + 3)
    fig.tight_layout()
    return fig


def _draw_architecture(ax, model, size: int, fontsize: float) -> None:
    shapes = _architecture_shapes(model, size)

    def res(name):
        return f"{shapes[name][1]}×{shapes[name][2]}"

    def ch(name):
        return f"{shapes[name][0]} ch · {res(name)}"

    g3, g2 = model.dec3[0].in_channels - shapes["enc3"][0], model.dec2[0].in_channels - shapes["enc2"][0]
    up3 = shapes["enc3"][1] // shapes["mid"][1]
    up2 = shapes["enc2"][1] // shapes["dec3"][1]
    up_out = shapes["maps"][1] // shapes["head"][1]
    f3, f2 = shapes["enc3"][0], shapes["enc2"][0]
    left, middle, right = 0.0, 3.55, 7.1  # encoder, gates, decoder
    boxes = {  # name: (x, y, text, colour); y grows downwards
        "input": (left, 0, f"input\n{ch('input')}", "#e8e8e8"),
        "enc1": (left, 1, f"enc1: {_block_text(model.enc1)}\n{ch('enc1')}", "#cfe2f3"),
        "enc2": (left, 2, f"enc2: {_block_text(model.enc2)}\n{ch('enc2')}", "#cfe2f3"),
        "enc3": (left, 4, f"enc3: {_block_text(model.enc3)}\n{ch('enc3')}", "#cfe2f3"),
        "enc4": (left, 6, f"enc4: {_block_text(model.enc4)}\n{ch('enc4')}", "#cfe2f3"),
        "mid": (middle, 7, f"mid: {_block_text(model.mid)}\n{ch('mid')}", "#cfe2f3"),
        "g3": (right, 5.4, f"g3 = up ×{up3} (bilinear)\n{g3} ch · {res('enc3')}", "#f3f3f3"),
        "dec3": (right, 4, f"dec3: cat, {_block_text(model.dec3)}\n{g3 + f3} → {ch('dec3')}", "#d9ead3"),
        "g2": (right, 2.8, f"g2 = up ×{up2} (bilinear)\n{g2} ch · {res('enc2')}", "#f3f3f3"),
        "dec2": (right, 2, f"dec2: cat, {_block_text(model.dec2)}\n{g2 + f2} → {ch('dec2')}", "#d9ead3"),
        "head": (right, 1, f"head: {_block_text(model.head)}\n{ch('head')}", "#d9ead3"),
        "maps": (right, 0, f"maps = up ×{up_out} (bilinear)\n{ch('maps')}", "#e8e8e8"),
    }
    gates = {"gate2": ("enc3", "g3", "dec3", 4), "gate1": ("enc2", "g2", "dec2", 2)}
    for gate, (_, _, _, y) in gates.items():
        if getattr(model, gate) is not None:
            boxes[gate] = (middle, y, f"{gate.replace('gate', 'gate ')}: α{gate[-1]}\n{ch(gate)}", "#f9cb9c")
    half_w, half_h = 1.45, 0.3
    for x, y, text, colour in boxes.values():
        ax.add_patch(
            plt.Rectangle(
                (x - half_w, y - half_h), 2 * half_w, 2 * half_h, facecolor=colour, edgecolor="#555555", linewidth=0.8
            )
        )
        ax.text(x, y, text, ha="center", va="center", fontsize=fontsize)

    def arrow(a, b, label="", colour="#333333", side=0.0):
        (xa, ya), (xb, yb) = boxes[a][:2], boxes[b][:2]
        if xa == xb:  # vertical: leave and enter through the top/bottom edges
            start, end = (xa, ya + np.sign(yb - ya) * half_h), (xb, yb - np.sign(yb - ya) * half_h)
        elif ya == yb:
            start, end = (xa + np.sign(xb - xa) * half_w, ya), (xb - np.sign(xb - xa) * half_w, yb)
        else:  # diagonal: out of a's side, into b's top or bottom
            start, end = (xa + np.sign(xb - xa) * half_w, ya), (xb, yb - np.sign(yb - ya) * half_h)
        ax.annotate("", xy=end, xytext=start, arrowprops={"arrowstyle": "->", "color": colour, "lw": 1.2})
        if label:
            ax.text(
                (start[0] + end[0]) / 2,
                (start[1] + end[1]) / 2 - 0.12 + side,
                label,
                ha="center",
                va="bottom",
                fontsize=fontsize - 1.5,
                color=colour,
            )

    for a, b in (
        ("input", "enc1"),
        ("enc1", "enc2"),
        ("enc2", "enc3"),
        ("enc3", "enc4"),
        ("enc4", "mid"),
        ("mid", "g3"),
        ("g3", "dec3"),
        ("dec3", "g2"),
        ("g2", "dec2"),
        ("dec2", "head"),
        ("head", "maps"),
    ):
        arrow(a, b)
    for gate, (skip, signal, dec, _) in gates.items():
        f = f"f{skip[-1]}"
        if gate in boxes:
            arrow(skip, gate, f"skip {f}", "#b45f06")
            arrow(gate, dec, f"{f}·α{gate[-1]}", "#b45f06")
            arrow(signal, gate, f"g{skip[-1]}", "#b45f06")
        else:
            arrow(skip, dec, f"skip {f}: no gate", "#1f4e79")
    ax.text(right, -0.38, "quality, cos 2θ, sin 2θ, width / 150", ha="center", va="bottom", fontsize=fontsize - 1.5)
    ax.set_xlim(left - half_w - 0.05, right + half_w + 0.05)
    ax.set_ylim(7.4, -0.65)
    ax.set_aspect("auto")
    ax.axis("off")


def plot_seed_spread(accuracies: dict, ax=None, n_images: int | None = None, jaccard: str = "0.25"):
    """Each model's accuracy per seed as dots, with its mean ± sd as a bar (notebook 03: one run is not a result).

    ``accuracies`` is :func:`agn_lite.evaluate.per_seed`'s ``{label: {seed: accuracy %}}``;
    each dot is labelled with its seed. ``n_images`` (the test images each run was
    scored on), when given, adds a scale bar of one image (100 / n points). Returns the axes.
    """
    from .evaluate import spread

    if ax is None:
        _, ax = plt.subplots(figsize=(6.4, 3.6))
    for k, by_seed in enumerate(accuracies.values()):
        s = spread(by_seed.values())
        ax.errorbar(
            k,
            s["mean"],
            yerr=s["sd"],
            fmt="_",
            color="black",
            markersize=24,
            capsize=8,
            linewidth=1.2,
            label="mean ± sd" if k == 0 else None,
            zorder=2,
        )
        for j, (seed, value) in enumerate(by_seed.items()):
            x = k + 0.16 * (j - (len(by_seed) - 1) / 2)
            ax.plot(x, value, "o", color=f"C{k}", markersize=7, zorder=3)
            ax.annotate(str(seed), (x, value), xytext=(6, -3), textcoords="offset points", fontsize=7)
        ax.text(k + 0.36, s["mean"], f"{s['mean']:.1f} ± {s['sd']:.1f}", va="center", fontsize=8)
    title = "each dot one seed (labelled), bar: mean ± sd"
    if n_images:
        step = 100 / n_images
        x, y = len(accuracies) - 0.3, min(min(v.values()) for v in accuracies.values())
        ax.plot([x, x], [y, y + step], color="grey", linewidth=3, solid_capstyle="butt")
        ax.text(x + 0.05, y + step / 2, f"1 image\n= {step:g} points", fontsize=7, va="center", color="grey")
        values = [v for by_seed in accuracies.values() for v in by_seed.values()]
        if (max(values) - min(values)) / step <= 30:  # a grid line per test image, while they stay apart
            ax.yaxis.set_major_locator(plt.MultipleLocator(step))
            title += f"; grid: one image ({step:g} points)"
    ax.set_xticks(range(len(accuracies)), list(accuracies))
    ax.set_xlim(-0.5, len(accuracies) - 0.05)
    ax.set(ylabel=f"test accuracy (%), J > {jaccard}", title=title)
    ax.title.set_fontsize(9)
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize=8, loc="lower left")
    return ax


# --- notebook 04: attention ----------------------------------------------------------------


def overlay_attention(
    ax, image: np.ndarray, alpha: np.ndarray, opacity: float = 0.5, title: str = "", stretch: bool = False
):
    """Attention coefficients (resized to the image) over the image; returns the mapping for a colorbar.

    ``stretch=False``: colours span alpha's whole range, 0 (suppressed) to 1 (passed).
    ``stretch=True``: they span this map's own min to max, so small variations show
    (the colorbar then shows those actual values). A constant map (a gate switched off:
    alpha = 1) has no range to stretch and keeps the 0..1 scale. Notebook 04.
    """
    alpha = np.asarray(alpha, np.float32)
    lo, hi = _alpha_range(alpha, stretch)
    resized = cv2.resize(alpha, image.shape[1::-1], interpolation=cv2.INTER_LINEAR)
    ax.imshow(image)
    shown = ax.imshow(resized, cmap="inferno", vmin=lo, vmax=hi, alpha=opacity)
    ax.set_title(title, fontsize=9)
    ax.axis("off")
    return shown


def _alpha_range(alpha: np.ndarray, stretch: bool) -> tuple[float, float]:
    """Colour limits for an alpha map: its own min..max when stretched, else (or when constant) 0..1."""
    lo, hi = float(alpha.min()), float(alpha.max())
    return (lo, hi) if stretch and hi - lo >= 1e-3 else (0.0, 1.0)


def _image_with_labels(ax, image, truths, title: str) -> None:
    ax.imshow(image)
    plot_rectangles(ax, truths, linewidth=0.8)
    ax.set_title(title, fontsize=9)
    ax.axis("off")


def draw_attention_grid(
    models, data, count: int = 3, opacity: float = 0.6, stretch: bool = True, numbers: bool = False
):
    """For ``count`` images: the image with its labels, then alpha2 and alpha1 of each model over it.

    ``models`` is one AGN or ``{label: AGN}``, side by side (notebook 04 and ``reproduce``'s
    attention.png: the AGN and the AGN trained with the attention loss). ``data`` holds
    ``images``, ``inputs``, ``truths`` and ``ids``, as :func:`agn_lite.lesson_data.collect`
    returns them. With ``stretch`` each map's colours span its own range, else 0..1 (see
    :func:`overlay_attention`). ``numbers`` adds each map's mean alpha inside the labels
    and elsewhere under its title (:func:`agn_lite.attention.alpha_inside_outside`).
    Returns the figure.
    """
    models = models if isinstance(models, dict) else {"": models}
    count = min(count, len(data.images))
    cols = 1 + 2 * len(models)
    fig, axes = plt.subplots(count, cols, figsize=(8.5 / 3 * cols, 2.5 * count), squeeze=False)
    for row in range(count):
        image = data.images[row]
        _image_with_labels(axes[row][0], image, data.truths[row], f"image {row} (id {data.ids[row]}) + labels")
        for k, (label, model) in enumerate(models.items()):
            _, alphas = attention_maps(model, data.inputs[row])
            for j, gate in enumerate((2, 1)):
                ax = axes[row][1 + 2 * k + j]
                title = f"{label} alpha{gate}: {GATES[gate]}".strip()
                if numbers:  # three short lines: two models side by side leave little width
                    inside, elsewhere = alpha_inside_outside(alphas[gate], data.truths[row], image.shape)
                    title = f"{label}\nalpha{gate}, {GATES[gate]}\ninside {inside:.2f}, elsewhere {elsewhere:.2f}"
                    title = title.lstrip()
                _colorbar(overlay_attention(ax, image, alphas[gate], opacity, title, stretch), ax)
    fig.tight_layout()
    return fig


def draw_alpha_scales(model, data, index: int = 0):
    """Notebook 04: alpha2 and alpha1 of one image alone (no image under them), each on the absolute
    scale (0 suppressed .. 1 passed) and stretched to its own min..max, the labels outlined.

    Each map is drawn at its gate's resolution (28 x 28, 56 x 56 cells), over the image's
    extent, so the labels (in image pixels) fall where they belong. ``data`` as for
    :func:`draw_attention_grid`. Returns the figure: the image, then per gate (2, then 1)
    its absolute and its stretched panel.
    """
    image, truths = data.images[index], data.truths[index]
    _, alphas = attention_maps(model, data.inputs[index])
    fig, axes = plt.subplots(1, 5, figsize=(13, 2.9))
    _image_with_labels(axes[0], image, truths, f"image {index} (id {data.ids[index]}) + labels")
    extent = (-0.5, image.shape[1] - 0.5, image.shape[0] - 0.5, -0.5)
    for k, gate in enumerate((2, 1)):
        alpha = alphas[gate]
        for j, stretch in enumerate((False, True)):
            ax = axes[1 + 2 * k + j]
            lo, hi = _alpha_range(alpha, stretch)
            shown = ax.imshow(alpha, cmap="inferno", vmin=lo, vmax=hi, extent=extent, interpolation="nearest")
            plot_rectangles(ax, truths, linewidth=0.6)
            scale = f"stretched {lo:.2f}..{hi:.2f}" if stretch else "absolute 0..1"
            ax.set_title(f"alpha{gate} ({alpha.shape[1]}x{alpha.shape[0]})\n{scale}", fontsize=9)
            ax.axis("off")
            _colorbar(shown, ax)
    fig.tight_layout()
    return fig


#: The gate settings of :func:`draw_gate_ablations`: (column title, gate mode).
ABLATION_PANELS = (
    ("alpha as trained", "attend"),
    ("alpha := its mean", "mean"),
    ("alpha := 1 (gates off)", "ones"),
)


def draw_gate_ablations(models: dict, data, index: int = 0):
    """Notebook 04: one image's quality map and best grasp for each ``{label: AGN}`` (a row each)
    with both gates as trained, with alpha := its mean over the image, and with alpha := 1.

    The network's quality is an unbounded regression (a 1 x 1 convolution, no sigmoid), so
    it can exceed 1: colours stop at 1 (the colour bar's arrow) and each title gives the
    map's maximum. ``data`` as for :func:`draw_attention_grid`. Returns the figure.
    """
    image, truths, x = data.images[index], data.truths[index], data.inputs[index]
    fig, axes = plt.subplots(len(models), 1 + len(ABLATION_PANELS), figsize=(10, 2.6 * len(models)), squeeze=False)
    for row, (label, model) in enumerate(models.items()):
        _image_with_labels(axes[row][0], image, truths, f"{label}: image {index} + labels")
        for col, (title, mode) in enumerate(ABLATION_PANELS, start=1):
            with gate_mode(model, mode, 1, 2):
                output, _ = attention_maps(model, x)
            q, angle, width = decode(*output)
            ax = axes[row][col]
            shown = ax.imshow(q, cmap="viridis", vmin=0, vmax=1)
            grasps = detect_grasps(q, angle, width)
            if grasps:
                plot_rectangles(ax, grasps[:1], color=PRED_COLOUR)
            ax.set_title(f"{title}\nquality up to {q.max():.2f}", fontsize=9)
            ax.axis("off")
            ax.figure.colorbar(shown, ax=ax, fraction=0.046, pad=0.03, extend="max")
    fig.tight_layout()
    return fig


def plot_alpha_histograms(model, data, axes=None):
    """For each gate, the distribution of alpha inside the labelled rectangles and elsewhere, over ``data``'s images.

    ``data`` as for :func:`draw_attention_grid`. Notebook 04. Returns the axes.
    """
    values = {gate: {"inside": [], "elsewhere": []} for gate in (2, 1)}
    for x, image, truths in zip(data.inputs, data.images, data.truths):
        _, alphas = attention_maps(model, x)
        for gate, alpha in alphas.items():
            mask = alpha_mask(alpha, truths, image.shape)
            values[gate]["inside"].append(alpha[mask])
            values[gate]["elsewhere"].append(alpha[~mask])
    if axes is None:
        _, axes = plt.subplots(1, 2, figsize=(10, 3))
    for ax, gate in zip(axes, (2, 1)):
        everything = np.concatenate(values[gate]["inside"] + values[gate]["elsewhere"])
        bins = np.linspace(everything.min(), everything.max() + 1e-6, 41)  # the values' own range: they can be close
        for where, colour in (("elsewhere", "grey"), ("inside", GT_COLOUR)):
            label = f"{where} the labels"
            ax.hist(np.concatenate(values[gate][where]), bins=bins, density=True, alpha=0.6, color=colour, label=label)
        ax.set(xlabel="alpha", ylabel="density", title=f"alpha{gate}, {GATES[gate]}: {len(data.images)} images")
        ax.title.set_fontsize(9)
        ax.legend(fontsize=8)
    return axes


def draw_attention_view(
    image, truths, alpha, quality, change, grasp=None, index=0, gate=1, off=(), opacity=0.6, stretch=True
):
    """The attention explorer's figure (notebook 04): the image, alpha of ``gate`` over it, the quality map
    with the best ``grasp``, and ``change``, the quality map minus the one with all gates on.

    ``off`` names the gates switched off; a switched-off gate's alpha (1 everywhere) is shown
    on the 0..1 scale. The quality is the network's raw output, which can pass 1: its
    colours stop at 1, and the change's at +-0.5 (the colour bars' arrows). Returns the
    figure; its first four axes are the panels.
    """
    fig, axes = plt.subplots(1, 4, figsize=(10, 2.8))
    _image_with_labels(axes[0], image, truths, f"image {index} + labels")
    title = f"alpha{gate} = 1 (gate {gate} off)" if gate in off else f"alpha{gate} over the image"
    _colorbar(overlay_attention(axes[1], image, alpha, opacity, title, stretch), axes[1])
    q = axes[2].imshow(quality, cmap="viridis", vmin=0, vmax=1)
    if grasp is not None:
        plot_rectangles(axes[2], [grasp], color=PRED_COLOUR)
    switched = f" (gate {', '.join(map(str, off))} off)" if off else ""
    axes[2].set_title(f"quality + best grasp{switched}", fontsize=9)
    fig.colorbar(q, ax=axes[2], fraction=0.046, pad=0.03, extend="max")  # raw quality can pass 1
    d = axes[3].imshow(change, cmap="coolwarm", vmin=-0.5, vmax=0.5)
    axes[3].set_title("quality change vs all gates on", fontsize=9)
    fig.colorbar(d, ax=axes[3], fraction=0.046, pad=0.03, extend="both")  # changes can pass +-0.5
    _off(*axes[2:])
    fig.tight_layout()
    return fig


# --- notebook 05: the rectangle metric -------------------------------------------------------


def plot_jaccard_sweep(results: dict, paper: dict | None = None, ax=None):
    """Accuracy (%) against the Jaccard threshold: measured runs solid, the paper's dashed (Table I, notebook 05).

    ``results`` maps a name to ``{threshold: accuracy}`` (keys 0.25 or "0.25");
    ``paper`` maps a name to its Table I row (:data:`agn_lite.paper.TABLE_I`). The
    legend sits outside the axes, on the right, so that it covers no curve.
    """
    if ax is None:
        _, ax = plt.subplots(figsize=(8.5, 3.6), layout="constrained")
    colours = {}
    for name, accuracy in results.items():
        points = sorted((float(j), 100 * float(a)) for j, a in accuracy.items())
        colours[name.split()[0]] = ax.plot(*zip(*points), "o-", label=name)[0].get_color()
    for name, row in (paper or {}).items():
        pts = [(j, v) for j, v in zip(JACCARDS, row) if v is not None]
        same = [c for key, c in colours.items() if key in name]  # the paper's AGN in our AGN's colour
        label = name if "paper" in name else f"{name} (paper)"
        ax.plot(*zip(*pts), "x--", alpha=0.7, color=same[0] if same else None, label=label)
    ax.set(xlabel="Jaccard threshold", ylabel="accuracy (%)", ylim=(0, 101), title="accuracy vs Jaccard threshold")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.02, 1), borderaxespad=0)
    return ax


def draw_metric_view(name: str, images, truths, grasps, results, jaccard: float, show: int = 8):
    """The metric explorer's figure (notebook 05): each image's best IoU as a bar, then ``show`` images.

    ``results`` holds per image ``(passed, best IoU, reason)`` (:func:`agn_lite.lesson_data.explain`)
    for model ``name``'s ``grasps``; bars are green where the image passes, red where it
    fails, and a red x marks an image whose best IoU is 0 (no bar to see). The legend,
    in one row under the bars, says so and names the thumbnails' colours (labels,
    prediction). Returns the figure; its first axes are the bars.
    """
    show = min(show, len(images))
    cols, rows = 4, math.ceil(show / 4)
    fig = plt.figure(figsize=(10, 2.6 + 2.4 * rows))
    grid = fig.add_gridspec(1 + rows, cols, height_ratios=[1.1] + [1] * rows)
    ax = fig.add_subplot(grid[0, :])
    bests = [r[1] for r in results]
    ax.bar(range(len(bests)), bests, color=[PASS_COLOUR if r[0] else FAIL_COLOUR for r in results])
    zero = [k for k, b in enumerate(bests) if b <= 0]  # no bar to see: mark them
    ax.plot(
        zero, [0.02] * len(zero), "x", color=FAIL_COLOUR, markersize=5, label="best IoU 0 (no angle-ok label overlaps)"
    )
    ax.axhline(jaccard, color="black", linestyle="--", linewidth=1, label=f"Jaccard threshold {jaccard:.2f}")
    ax.set_xticks(range(len(bests)))
    ax.tick_params(labelsize=7)
    accuracy = 100 * float(np.mean([r[0] for r in results]))
    title = f"{name}: accuracy {accuracy:.1f}% (green passes, red fails)"
    ax.set(xlabel="test image", ylabel="best IoU (angle ok)", ylim=(0, 1), title=title)
    handles = ax.get_legend_handles_labels()[0][0 if zero else 1 :]  # the x only where there is one
    handles += [
        plt.Line2D([], [], color=GT_COLOUR, linewidth=1.5, label="labels (images below)"),
        plt.Line2D([], [], color=PRED_COLOUR, linewidth=1.5, label=f"{name}'s best grasp"),
    ]
    ax.legend(handles=handles, fontsize=8, ncols=len(handles), loc="upper center", bbox_to_anchor=(0.5, -0.3))
    for k in range(show):
        a = fig.add_subplot(grid[1 + k // cols, k % cols])
        a.imshow(images[k])
        plot_rectangles(a, truths[k], linewidth=0.8)
        plot_rectangles(a, grasps[k][:1], color=PRED_COLOUR, linewidth=1.2)
        passed, _, reason = results[k]
        verdict, colour = ("PASS", PASS_COLOUR) if passed else ("FAIL", FAIL_COLOUR)
        a.set_title(f"image {k}: {verdict}\n{reason}", fontsize=8, color=colour)
        a.axis("off")
    fig.tight_layout()
    return fig
