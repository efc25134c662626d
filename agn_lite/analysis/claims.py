"""The paper's claims, each beside the kit's measurement over seeds and a verdict (``reproduce``; notebooks 03, 05).

Pure numpy on a ``reproduce`` results dict. The verdicts follow the kit's evidence rule:
a difference counts only when every seed of one model beats every seed of the other;
anything less is "within the spread". A number the paper states is "reached" when the
mean over seeds is at or above it, "not reached" when even the best seed is below it.
"""

from __future__ import annotations

import numpy as np

from ..metrics import STANDARD_KEY, jaccard_key
from ..paper import JACCARDS, TABLE_I, TABLE_II
from .over_seeds import beyond_spread, runs_of, spread


def _versus(a: list[float], b: list[float], lower_is_better: bool = False) -> str:
    """The verdict on "a beats b" from per-seed values (needs at least 2 runs a side)."""
    if min(len(a), len(b)) < 2:
        return "too few runs for a verdict"
    if lower_is_better:
        a, b = [-v for v in a], [-v for v in b]
    return {1: "supported (every seed)", -1: "contradicted (every seed)", 0: "within the spread"}[
        beyond_spread(spread(a), spread(b))
    ]


def _level(values: list[float], claimed: float) -> str:
    if np.mean(values) >= claimed:
        return "reached"
    return "not reached" if max(values) < claimed else "within the spread"


def _cell(values: list[float], digits: int = 1) -> str:
    s = spread(values)
    mean, low, high = (f"{s[k]:.{digits}f}" for k in ("mean", "min", "max"))
    if s["sd"] is None:
        return f"{mean} (1 seed)"
    return f"{mean} ± {s['sd']:.{digits}f} ({low}–{high}), {s['n']} seeds"


def paper_claims(results: dict, crop: str = "gt_centre") -> list[dict]:
    """Rows ``{"claim", "paper", "kit", "verdict"}``: the paper's claims tested on the runs of ``results``."""
    agn, fcn = runs_of(results["runs"], "agn"), runs_of(results["runs"], "fcn")
    rows = []
    for j, claimed in zip(JACCARDS, TABLE_I["AGN (paper)"]):
        acc = [100 * r["accuracy"][crop]["accuracy"][jaccard_key(j)] for r in agn]
        rows.append(
            {
                "claim": f"AGN accuracy (%) at J > {j:.2f}",
                "paper": f"{claimed}",
                "kit": _cell(acc),
                "verdict": _level(acc, claimed),
            }
        )
    a = [100 * r["accuracy"][crop]["accuracy"][STANDARD_KEY] for r in agn]
    b = [100 * r["accuracy"][crop]["accuracy"][STANDARD_KEY] for r in fcn]
    rows.append(
        {
            "claim": "attention beats the gate-less FCN (J > 0.25)",
            "paper": "97.8 vs FCN lower",
            "kit": f"AGN {_cell(a)} vs FCN {_cell(b)}",
            "verdict": _versus(a, b),
        }
    )
    a = [r["mean_train_loss"] for r in agn]
    b = [r["mean_train_loss"] for r in fcn]
    rows.append(
        {
            "claim": "the training loss decreases faster than without attention",
            "paper": "Fig. 7",
            "kit": f"mean training loss over the run: AGN {_cell(a, 3)} vs FCN {_cell(b, 3)}",
            "verdict": _versus(a, b, lower_is_better=True),
        }
    )
    # Overfitting shows as a validation loss that rises again: last epoch vs the run's lowest.
    rise = [100 * (r["final_val_loss"] / r["min_val_loss"] - 1) for r in agn]
    rows.append(
        {
            "claim": "not easy to overfit",
            "paper": "stated",
            "kit": f"AGN validation loss, last epoch vs its lowest, % higher: {_cell(rise)}",
            "verdict": "supported" if max(rise) < 5 else "not supported",
        }
    )
    a = [r["accuracy"][crop]["mean_iou"] for r in agn]
    b = [r["accuracy"][crop]["mean_iou"] for r in fcn]
    rows.append(
        {
            "claim": "higher IoU than without attention",
            "paper": "stated",
            "kit": f"mean best IoU: AGN {_cell(a, 3)} vs FCN {_cell(b, 3)}",
            "verdict": _versus(a, b),
        }
    )
    speed, fps = results["speed"], TABLE_II["AGN (paper)"][1]
    ms, claimed_ms = speed["models"]["agn"]["end_to_end_ms"], 1000 / fps  # the paper's 22 ms is its 45.46 fps
    gpu = "cuda" in speed["device"].lower() or "gpu" in speed["device"].lower()
    rows.append(
        {
            "claim": f"{claimed_ms:.0f} ms per frame ({fps:.1f} fps) on a GPU",
            "paper": f"{claimed_ms:.0f} ms",
            "kit": f"{ms:.1f} ms end-to-end, batch 1, 224 × 224, on {speed['device']}",
            "verdict": ("reached" if ms <= claimed_ms else "not reached")
            if gpu
            else "not comparable (measured on a CPU; the paper timed a GPU)",
        }
    )
    return rows
