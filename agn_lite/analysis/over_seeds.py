"""Results over several runs (seeds, folds): the spread, summaries, and comparisons that call a gap inside it noise.

Pure numpy (no torch), so lessons and reports can use it on recorded results. One run
is not a result: on a few dozen test images a seed moves an accuracy by many points
(notebook 03, ``reproduce``, ``evaluate`` with several checkpoints).
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..metrics import STANDARD_KEY


def spread(values) -> dict:
    """Mean, standard deviation (n - 1), min and max of a few numbers, e.g. one accuracy over seeds.

    Rounded to 6 decimals (100 * 0.58 is 57.99999999999999 in floating point). One value
    has no spread: its ``sd`` is None, not a reassuring 0.
    """
    values = np.asarray(list(values), float)
    if not len(values):
        raise InputError("spread: expected at least one value, got none")
    return {
        "n": len(values),
        "mean": round(float(values.mean()), 6),
        "sd": round(float(values.std(ddof=1)), 6) if len(values) > 1 else None,
        "min": round(float(values.min()), 6),
        "max": round(float(values.max()), 6),
    }


def summarise_runs(results: list[dict]) -> dict:
    """Accuracy in % over several runs (e.g. seeds), per Jaccard threshold: ``{"0.25": spread(...), ...}``.

    ``results`` are :func:`agn_lite.evaluate.evaluate_model` results (or summaries with an ``accuracy``
    dict), e.g. seeds on one test split, or k folds each on its own.
    """
    if not results:
        raise InputError("summarise_runs: expected a list of results, got an empty one")
    return {j: spread(100 * r["accuracy"][j] for r in results) for j in results[0]["accuracy"]}


def summarise_by_kind(summaries: list[dict]) -> list[dict]:
    """One summary per model kind, input and training data, in order of first appearance (``evaluate``).

    Pooling an AGN with an FCN, RGB with RGB-D runs, or runs trained on real photos with
    runs trained on the synthetic set would make a spread out of different methods. Each
    of ``summaries`` needs ``kind``, ``input``, ``checkpoint``, ``images`` (what it was
    scored on), ``accuracy`` and ``trained_on`` (its training data folder, or None when
    not recorded). A group of one run gets no spread (``accuracy`` None); ``same_images``
    says whether its runs were scored on the same images.
    """
    groups: dict[tuple, list] = {}
    for summary in summaries:
        groups.setdefault((summary["kind"], summary["input"], summary.get("trained_on")), []).append(summary)
    return [
        {
            "kind": kind,
            "input": input,
            "trained_on": trained_on,
            "n": len(runs),
            "checkpoints": [r["checkpoint"] for r in runs],
            "same_images": len({r["images"] for r in runs}) == 1,
            "accuracy": summarise_runs(runs) if len(runs) > 1 else None,
        }
        for (kind, input, trained_on), runs in groups.items()
    ]


def beyond_spread(a: dict, b: dict) -> int:
    """The evidence rule on two :func:`spread` results: 1 (every run of ``a`` beats every run of ``b``), -1, or 0."""
    return 1 if a["min"] > b["max"] else -1 if b["min"] > a["max"] else 0


def compare_runs(name_a: str, a: dict, name_b: str, b: dict) -> str:
    """One sentence comparing two :func:`summarise_runs` summaries at each threshold, honestly.

    A difference counts as *beyond the spread* only when every run of one model beats
    every run of the other (min of one above max of the other); anything less is noise
    at this number of runs. With fewer than 2 runs a side it gives no verdict.
    """
    n = min(s["n"] for s in (*a.values(), *b.values()))
    if n < 2:  # one run against one run is exactly the claim notebook 03 teaches never to make
        return (
            f"{name_a} vs {name_b}: no verdict from {n} run(s) a side; a spread needs at least 2 runs "
            "of each (3 are better: seeds or folds)."
        )
    verdicts = {
        1: f"{name_a} better, beyond the spread",
        -1: f"{name_b} better, beyond the spread",
        0: "within the spread (no evidence either way)",
    }
    parts = []
    for j in a:
        sa, sb = a[j], b[j]
        verdict = verdicts[beyond_spread(sa, sb)]
        parts.append(f"J {j}: {sa['mean']:.1f} vs {sb['mean']:.1f}, {verdict}")
    return f"{name_a} vs {name_b} over {n} run(s) each — " + "; ".join(parts) + "."


#: How the runs of a ``reproduce`` results.json are named in the lessons' tables and figures.
RUN_LABELS = {"fcn": "FCN", "agn": "AGN", "agn+att": "AGN+att", "ggcnn": "GG-CNN"}


def runs_of(runs: dict, model: str) -> list[dict]:
    """The runs of one model in a ``reproduce`` results' ``runs`` (named ``"<model>_seed<k>"``)."""
    return [r for name, r in runs.items() if name.rsplit("_seed", 1)[0] == model]


def per_seed(
    results: dict, models=("fcn", "agn", "agn+att"), crop: str = "gt_centre", jaccard: str = STANDARD_KEY
) -> dict:
    """Accuracy in % of every seed of each model in a ``reproduce`` results.json, at one crop and threshold.

    Returns ``{label: {seed: accuracy}}``, e.g. ``{"FCN": {0: 74.0, 1: 74.0, 2: 72.0}, ...}``,
    the labels of :data:`RUN_LABELS`, seeds in order. ``results`` is what
    :func:`agn_lite.checkpoint.shipped_results` returns. Notebook 03 (one run is not a result).
    """
    table = {}
    for model in models:
        runs = runs_of(results["runs"], model)
        if not runs:
            raise KeyError(f"no runs of {model!r} in these results (runs: {', '.join(results['runs'])})")
        runs.sort(key=lambda r: r["seed"])
        table[RUN_LABELS.get(model, model)] = {
            r["seed"]: round(100 * r["accuracy"][crop]["accuracy"][jaccard], 6) for r in runs
        }
    return table


def by_budget(study: dict) -> dict:
    """``{model: {steps: spread of its runs' accuracies}}`` of a budget study (``weights/budget_study.json``).

    Steps ascending; notebook 03's figure and ``reproduce``'s report read it.
    """
    groups: dict[str, dict[int, list]] = {}
    for run in sorted(study["runs"], key=lambda r: (r["model"], r["steps"])):
        groups.setdefault(run["model"], {}).setdefault(run["steps"], []).append(run["accuracy"])
    return {model: {steps: spread(a) for steps, a in budgets.items()} for model, budgets in groups.items()}
