"""Evaluate a network on a dataset with the rectangle metric (notebook 05; ``python -m agn_lite evaluate``)."""

from __future__ import annotations

import numpy as np
import torch

from .data import GraspDataset
from .grasp import GraspRectangle
from .inference import grasps_from_output, predict_maps
from .loss import grasp_loss
from .metrics import ANGLE_TOLERANCE_DEG, JACCARDS, best_iou, point_correct


def evaluate_model(model: torch.nn.Module, dataset: GraspDataset, jaccards=JACCARDS, angle_tol_deg: float = ANGLE_TOLERANCE_DEG,
                   top_n: int = 1, batch_size: int = 16) -> dict:
    """Rectangle-metric accuracy of ``model`` on every image of ``dataset`` (never augmented).

    Returns a dict with ``n_images``, ``accuracy`` (``{"0.25": ...}`` per Jaccard
    threshold), ``point_accuracy`` (centre within 20 px), ``mean_iou`` (per image, the
    best IoU with a ground truth within the angle tolerance, averaged), ``loss`` and
    ``images``: per image its id, the top prediction and, per threshold, whether it passed.
    """
    if dataset.augmentation is not None:
        raise ValueError("evaluation must not use an augmented dataset")
    model.eval()
    loader = torch.utils.data.DataLoader(dataset, batch_size=batch_size, shuffle=False, num_workers=0,
                                         collate_fn=GraspDataset.collate)
    images, losses = [], []
    for inputs, targets, corners in loader:
        outputs = predict_maps(model, inputs)
        losses.append(float(grasp_loss(torch.from_numpy(outputs), targets)) * len(inputs))
        for output, rect_corners in zip(outputs, corners):
            truth = [GraspRectangle(c) for c in rect_corners.numpy()]
            grasps = grasps_from_output(output, n=top_n)
            best = best_iou(grasps, truth, angle_tol_deg)  # correct at J exactly when best > J
            images.append({
                "id": dataset.samples[len(images)].id,
                "grasp": None if not grasps else [round(v, 2) for v in (grasps[0].x, grasps[0].y,
                                                                       grasps[0].angle, grasps[0].width)],
                "best_iou": best,
                "correct": {f"{j:.2f}": best > j for j in jaccards},
                "point_correct": point_correct(grasps, truth) if grasps else False,
            })
    n = len(images)
    return {
        "n_images": n,
        "accuracy": {f"{j:.2f}": float(np.mean([im["correct"][f"{j:.2f}"] for im in images])) for j in jaccards},
        "point_accuracy": float(np.mean([im["point_correct"] for im in images])),
        "mean_iou": float(np.mean([im["best_iou"] for im in images])),
        "loss": sum(losses) / n,
        "angle_tol_deg": angle_tol_deg,
        "crop": dataset.crop,
        "images": images,
    }


def spread(values) -> dict:
    """Mean, standard deviation (n - 1), min and max of a few numbers, e.g. one accuracy over seeds."""
    values = np.asarray(list(values), float)
    return {"n": len(values), "mean": float(values.mean()), "sd": float(values.std(ddof=1)) if len(values) > 1 else 0.0,
            "min": float(values.min()), "max": float(values.max())}


def summarise_runs(results: list[dict]) -> dict:
    """Accuracy in % over several runs (e.g. seeds), per Jaccard threshold: ``{"0.25": spread(...), ...}``.

    ``results`` are :func:`evaluate_model` results (or summaries with an ``accuracy``
    dict), e.g. seeds on one test split, or k folds each on its own.
    """
    return {j: spread(100 * r["accuracy"][j] for r in results) for j in results[0]["accuracy"]}


def compare_runs(name_a: str, a: dict, name_b: str, b: dict) -> str:
    """One sentence comparing two :func:`summarise_runs` summaries at each threshold, honestly.

    A difference counts as *beyond the spread* only when every run of one model beats
    every run of the other (min of one above max of the other); anything less is noise
    at this number of runs.
    """
    parts = []
    for j in a:
        sa, sb = a[j], b[j]
        if sa["min"] > sb["max"]:
            verdict = f"{name_a} better, beyond the spread"
        elif sb["min"] > sa["max"]:
            verdict = f"{name_b} better, beyond the spread"
        else:
            verdict = "within the spread (no evidence either way)"
        parts.append(f"J {j}: {sa['mean']:.1f} vs {sb['mean']:.1f}, {verdict}")
    n = min(s["n"] for s in (*a.values(), *b.values()))
    return f"{name_a} vs {name_b} over {n} run(s) each — " + "; ".join(parts) + "."


#: How the runs of a ``reproduce`` results.json are named in the lessons' tables and figures.
RUN_LABELS = {"fcn": "FCN", "agn": "AGN", "agn+att": "AGN+att", "ggcnn": "GG-CNN"}


def per_seed(results: dict, models=("fcn", "agn", "agn+att"), crop: str = "gt_centre", jaccard: str = "0.25") -> dict:
    """Accuracy in % of every seed of each model in a ``reproduce`` results.json, at one crop and threshold.

    Returns ``{label: {seed: accuracy}}``, e.g. ``{"FCN": {0: 74.0, 1: 74.0, 2: 72.0}, ...}``,
    the labels of :data:`RUN_LABELS`, seeds in order. ``results`` is what
    :func:`agn_lite.checkpoint.shipped_results` returns. Notebook 03 (one run is not a result).
    """
    table = {}
    for model in models:
        runs = [r for key, r in results["runs"].items() if key.rsplit("_seed", 1)[0] == model]
        if not runs:
            raise KeyError(f"no runs of {model!r} in these results (runs: {', '.join(results['runs'])})")
        runs.sort(key=lambda r: r["seed"])
        table[RUN_LABELS.get(model, model)] = {
            r["seed"]: round(100 * r["accuracy"][crop]["accuracy"][jaccard], 6) for r in runs
        }
    return table
