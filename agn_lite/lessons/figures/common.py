"""Figures of the lessons: shared helpers."""

from __future__ import annotations

GT_COLOUR, PRED_COLOUR = "lime", "orange"  # labels and predictions, in every figure
PASS_COLOUR, FAIL_COLOUR = "#2a9d3f", "#d62728"
PRED_RGB = (255, 200, 0)  # predictions drawn into an image's pixels


def _off(*axes) -> None:
    """Hide the frame and ticks of picture panels.

    The tick lists are emptied first: with only ``axis("off")`` matplotlib still lays out
    the hidden ticks at every redraw, which made the explorers' updates slower.
    """
    for ax in axes:
        ax.set(xticks=[], yticks=[])
        ax.axis("off")


def _colorbar(shown, ax) -> None:
    """A slim colorbar beside ``ax`` for the image ``shown`` on it."""
    ax.figure.colorbar(shown, ax=ax, fraction=0.046, pad=0.03)
