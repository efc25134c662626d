"""Figures of the lessons: shared helpers."""

from __future__ import annotations

GT_COLOUR, PRED_COLOUR = "lime", "orange"  # labels and predictions, in every figure
PASS_COLOUR, FAIL_COLOUR = "#2a9d3f", "#d62728"
PRED_RGB = (255, 200, 0)  # predictions drawn into an image's pixels


def _off(*axes) -> None:
    for ax in axes:
        ax.axis("off")


def _colorbar(shown, ax) -> None:
    """A slim colorbar beside ``ax`` for the image ``shown`` on it."""
    ax.figure.colorbar(shown, ax=ax, fraction=0.046, pad=0.03)
