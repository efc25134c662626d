"""Figures of the lessons: notebook 04: attention."""

from __future__ import annotations

import cv2
import matplotlib.pyplot as plt
import numpy as np

from ... import checks
from ...analysis.alpha import GATES, alpha_inside_outside, alpha_mask, attention_maps
from ...maps import decode, detect_grasps
from .common import GT_COLOUR, PRED_COLOUR, _colorbar, _off
from .representation import plot_rectangles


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
    _off(ax)
    return shown


def _alpha_range(alpha: np.ndarray, stretch: bool) -> tuple[float, float]:
    """Colour limits for an alpha map: its own min..max when stretched, else (or when constant) 0..1."""
    lo, hi = float(alpha.min()), float(alpha.max())
    return (lo, hi) if stretch and hi - lo >= 1e-3 else (0.0, 1.0)


def _image_with_labels(ax, image, truths, title: str) -> None:
    ax.imshow(image)
    plot_rectangles(ax, truths, linewidth=0.8)
    ax.set_title(title, fontsize=9)
    _off(ax)


def draw_attention_grid(
    models, data, count: int = 3, opacity: float = 0.6, stretch: bool = True, numbers: bool = False
):
    """For ``count`` images: the image with its labels, then alpha2 and alpha1 of each model over it.

    ``models`` is one AGN or ``{label: AGN}``, side by side (notebook 04 and ``reproduce``'s
    attention.png: the AGN and the AGN trained with the attention loss). ``data`` holds
    ``images``, ``inputs``, ``truths`` and ``ids``, as :func:`agn_lite.lessons.examples.collect`
    returns them. With ``stretch`` each map's colours span its own range, else 0..1 (see
    :func:`overlay_attention`). ``numbers`` adds each map's mean alpha inside the labels
    and elsewhere under its title (:func:`agn_lite.analysis.alpha.alpha_inside_outside`).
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
    checks.gated(model, "draw_alpha_scales: model")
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
            _off(ax)
            _colorbar(shown, ax)
    fig.tight_layout()
    return fig


#: The gate settings of :func:`draw_gate_ablations`: (column title, gate mode).
ABLATION_PANELS = (
    ("alpha as trained", None),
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
    checks.not_empty(models, "draw_gate_ablations: models", "{name: AGN} entries")
    from ...models import switch_gates  # noqa: PLC0415 (torch: only when an ablation is drawn)

    image, truths, x = data.images[index], data.truths[index], data.inputs[index]
    fig, axes = plt.subplots(len(models), 1 + len(ABLATION_PANELS), figsize=(10, 2.6 * len(models)), squeeze=False)
    for row, (label, model) in enumerate(models.items()):
        _image_with_labels(axes[row][0], image, truths, f"{label}: image {index} + labels")
        for col, (title, mode) in enumerate(ABLATION_PANELS, start=1):
            with switch_gates(model, mode, 1, 2):
                output, _ = attention_maps(model, x)
            q, angle, width = decode(*output)
            ax = axes[row][col]
            shown = ax.imshow(q, cmap="viridis", vmin=0, vmax=1)
            grasps = detect_grasps(q, angle, width)
            if grasps:
                plot_rectangles(ax, grasps[:1], color=PRED_COLOUR)
            ax.set_title(f"{title}\nquality up to {q.max():.2f}", fontsize=9)
            _off(ax)
            ax.figure.colorbar(shown, ax=ax, fraction=0.046, pad=0.03, extend="max")
    fig.tight_layout()
    return fig


def plot_alpha_histograms(model, data, axes=None):
    """For each gate, the distribution of alpha inside the labelled rectangles and elsewhere, over ``data``'s images.

    ``data`` as for :func:`draw_attention_grid`. Notebook 04. Returns the axes.
    """
    checks.gated(model, "plot_alpha_histograms: model")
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
