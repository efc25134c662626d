"""Figures of the lessons: notebook 03: training and the two networks' maps."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from ... import checks
from ...analysis.over_seeds import by_budget, spread
from ...maps import decode, detect_grasps
from .common import PRED_COLOUR, _off
from .representation import plot_rectangles

#: plot_history's x axis turns logarithmic when the longest run is this many times the shortest.
LOG_X_RATIO = 5


def plot_history(histories: dict, axes=None):
    """Training loss, validation accuracy and validation mean IoU of several runs (the paper's Fig. 7).

    ``histories`` maps a run's name to its history dict (``train``'s return value or
    :func:`agn_lite.checkpoint.load_history`). The x axis counts training batches
    (epochs x batches per epoch), so runs with epochs of different lengths line up; it is
    logarithmic when one run is at least :data:`LOG_X_RATIO` times longer than another.
    Notebook 03 and ``reproduce``'s curves.png.
    """
    checks.not_empty(histories, "plot_history: histories", "{run name: history} entries")
    fig = None
    if axes is None:
        fig, axes = plt.subplots(1, 3, figsize=(10, 3.3))
    lengths = []
    for name, history in histories.items():
        per_epoch = history["config"]["batches_per_epoch"]
        x = [e["epoch"] * per_epoch for e in history["epochs"]]
        lengths.append(x[-1] if x else 0)
        style = {"marker": "o", "markersize": 3, "label": name}  # a one-epoch run is a single point
        axes[0].plot(x, [e["train_loss"] for e in history["epochs"]], **style)
        axes[1].plot(x, [100 * e["val_accuracy"] for e in history["epochs"]], **style)
        axes[2].plot(x, [e["val_iou"] for e in history["epochs"]], **style)
    axes[0].set(ylabel="training loss", yscale="log", title="training loss")
    axes[1].set(ylabel="accuracy (%)", ylim=(0, 101), title="validation accuracy (IoU > 0.25)")
    axes[2].set(ylabel="mean IoU", ylim=(0, 1), title="validation IoU")
    sizes = {h["config"].get("batch_size") for h in histories.values()}
    crops = f" (of {sizes.pop()} crops)" if len(sizes) == 1 and None not in sizes else ""
    # on a linear axis a 200-batch run beside a 5,000-batch one would sit in its first 4%
    log_x = min(lengths) > 0 and max(lengths) >= LOG_X_RATIO * min(lengths)
    for ax in axes:
        ax.set_xlabel(f"training batches{crops}" + (", log scale" if log_x else ""))
        ax.set_xscale("log" if log_x else "linear")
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
    checks.not_empty(images, "plot_comparison: images", "image crops")
    checks.not_empty(outputs, "plot_comparison: outputs", "{model name: outputs} entries")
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
    _off(ax)


def plot_seed_spread(accuracies: dict, ax=None, n_images: int | None = None, jaccard: str = "0.25"):
    """Each model's accuracy per seed as dots, with its mean ± sd as a bar (notebook 03: one run is not a result).

    ``accuracies`` is :func:`agn_lite.analysis.over_seeds.per_seed`'s ``{label: {seed: accuracy %}}``;
    each dot is labelled with its seed. ``n_images`` (the test images each run was
    scored on), when given, adds a scale bar of one image (100 / n points). Returns the axes.
    """
    checks.not_empty(accuracies, "plot_seed_spread: accuracies", "{model: {seed: accuracy}} entries")
    if ax is None:
        _, ax = plt.subplots(figsize=(6.4, 3.6))
    highest = -float("inf")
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
        sd = "" if s["sd"] is None else f" ± {s['sd']:.1f}"  # one seed has no spread
        top = max([s["mean"] + (s["sd"] or 0.0), *by_seed.values()])
        # centred above its own column (its dots and bar), in its colour: never beside a neighbour's dots
        ax.annotate(
            f"{s['mean']:.1f}{sd}",
            (k, top),
            xytext=(0, 7),
            textcoords="offset points",
            ha="center",
            va="bottom",
            fontsize=8,
            color=f"C{k}",
        )
        highest = max(highest, top)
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
    low, high = ax.get_ylim()
    lowest = min(min(v.values()) for v in accuracies.values())
    margin = 0.12 * (high - low)  # room for the labels above the columns, and no dot on the frame below
    ax.set_ylim(min(low, lowest - margin / 2), max(high, highest + margin))
    ax.set_xticks(range(len(accuracies)), list(accuracies))
    ax.set_xlim(-0.5, len(accuracies) + 0.2)  # the scale bar's text stays inside the frame
    ax.set(ylabel=f"test accuracy (%), J > {jaccard}", title=title)
    ax.title.set_fontsize(9)
    ax.grid(axis="y", alpha=0.3)
    # no legend: the title says what the bar is, and a legend box would sit on some column's label
    return ax


def plot_budget(study: dict, ax=None):
    """Test accuracy against training steps, one dot per run and the mean per model (notebook 03).

    ``study`` is :func:`agn_lite.checkpoint.budget_study`'s dict. A budget with one run shows
    its dot alone: one run is not a result.
    """
    checks.not_empty(study.get("runs") if isinstance(study, dict) else study, "study['runs']", "training runs")
    ax = ax or plt.subplots(figsize=(5.5, 3.6), constrained_layout=True)[1]
    # a marker of its own per model, hollow and of different sizes: where two models' runs score
    # the same, both dots stay visible (colours alone would blend into one)
    styles = (("tab:blue", "o", 9), ("tab:orange", "s", 5), ("tab:green", "^", 7))
    for (model, budgets), (colour, marker, size) in zip(by_budget(study).items(), styles):
        rows = [r for r in study["runs"] if r["model"] == model]
        dots = {"marker": marker, "markersize": size, "markerfacecolor": "none", "color": colour}
        ax.plot(
            [r["steps"] for r in rows],
            [r["accuracy"] for r in rows],
            linestyle="none",
            label=f"{model}: one run",
            **dots,
        )
        ax.plot(list(budgets), [s["mean"] for s in budgets.values()], "-", color=colour, label=f"{model}: mean")
    ax.set_xscale("log")
    ax.set_xlabel("training steps (batches of 8)")
    ax.set_ylabel("test accuracy at J > 0.25 (%)")
    ax.set_title("What more training buys (synthetic test split)")
    ax.legend()
    return ax.figure
