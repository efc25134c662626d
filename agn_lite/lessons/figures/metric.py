"""Figures of the lessons: notebook 05: the rectangle metric."""

from __future__ import annotations

import math

import matplotlib.pyplot as plt
import numpy as np

from ... import checks
from ...paper import JACCARDS
from .common import FAIL_COLOUR, GT_COLOUR, PASS_COLOUR, PRED_COLOUR, _off
from .representation import plot_rectangles


def plot_jaccard_sweep(results: dict, paper: dict | None = None, ax=None):
    """Accuracy (%) against the Jaccard threshold: measured runs solid, the paper's dashed (Table I, notebook 05).

    ``results`` maps a name to ``{threshold: accuracy}`` (keys 0.25 or "0.25");
    ``paper`` maps a name to its Table I row (:data:`agn_lite.paper.TABLE_I`). The
    legend sits outside the axes, on the right, so that it covers no curve.
    """
    checks.not_empty(results, "plot_jaccard_sweep: results", "{model name: results} entries")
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


def thumbnails(passed, show: int) -> list[int]:
    """The ``show`` images the metric view draws, in image order: the failing ones first, then passing ones.

    A good model passes most images, so the first few would all pass and no miss would be
    seen; a quarter of the places (or more, when few images fail) still go to passing ones,
    for comparison.
    """
    fails = [k for k, p in enumerate(passed) if not p]
    passes = [k for k, p in enumerate(passed) if p]
    n_pass = min(len(passes), max(show // 4, show - len(fails)))
    return sorted(fails[: show - n_pass] + passes[:n_pass])


def draw_metric_view(name: str, images, truths, grasps, results, jaccard: float, show: int = 8):
    """The metric explorer's figure (notebook 05): each image's best IoU as a bar, then ``show`` thumbnails.

    ``results`` holds per image ``(passed, best IoU, reason)`` (:func:`agn_lite.lessons.examples.explain`)
    for model ``name``'s ``grasps``; bars are green where the image passes, red where it
    fails, and a red x marks an image whose best IoU is 0 (no bar to see). The legend,
    in one row under the bars, says so and names the thumbnails' colours (labels,
    prediction). The thumbnails are the misses first (:func:`thumbnails`), each titled with
    its number on the bars. Returns the figure; its first axes are the bars.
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
    for place, k in enumerate(thumbnails([r[0] for r in results], show)):
        a = fig.add_subplot(grid[1 + place // cols, place % cols])
        a.imshow(images[k])
        plot_rectangles(a, truths[k], linewidth=0.8)
        plot_rectangles(a, grasps[k][:1], color=PRED_COLOUR, linewidth=1.2)
        passed, _, reason = results[k]
        verdict, colour = ("PASS", PASS_COLOUR) if passed else ("FAIL", FAIL_COLOUR)
        a.set_title(f"image {k}: {verdict}\n{reason}", fontsize=8, color=colour)
        _off(a)
    fig.tight_layout()
    return fig


def draw_failure_gallery(panels, cols: int = 4):
    """The worst images of an evaluation (``evaluate --gallery``): each with its labels and the top-1 grasp.

    ``panels``: dicts with ``image`` (H x W x 3), ``truths`` (the labelled rectangles),
    ``grasp`` (the predicted grasp, or None where the network found none) and ``title``.
    Returns the figure.
    """
    checks.not_empty(panels, "draw_failure_gallery: panels", "panels (image, truths, grasp, title)")
    cols = min(cols, len(panels))
    rows = math.ceil(len(panels) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 2.8 * rows + 0.4), squeeze=False, layout="constrained")
    for ax, panel in zip(axes.flat, panels):
        ax.imshow(panel["image"])
        plot_rectangles(ax, panel["truths"], linewidth=0.8)
        plot_rectangles(ax, [panel["grasp"]] if panel["grasp"] is not None else [], color=PRED_COLOUR, linewidth=1.2)
        ax.set_title(panel["title"], fontsize=8)
    _off(*axes.flat)
    handles = [
        plt.Line2D([], [], color=GT_COLOUR, linewidth=1.5, label="labels"),
        plt.Line2D([], [], color=PRED_COLOUR, linewidth=1.5, label="top-1 grasp"),
    ]
    fig.legend(handles=handles, loc="outside lower center", ncols=2, fontsize=8)
    return fig
