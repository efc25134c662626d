"""Accuracy on new objects: k-fold runs summarised over folds, over seeds and over objects (a bootstrap).

The spread over seeds of one cross-validation is measured on the same images: it says
how much training varies, not how accuracy varies from one set of objects to another.
What a user's new objects will score is better told by resampling the objects: whole
objects, since images of one object succeed or fail together. Pure numpy, like
:mod:`agn_lite.analysis.over_seeds`, which gives the spreads.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from .over_seeds import spread

#: Real Cornell records no object per image, but consecutive ids mostly show one object
#: (885 images of 240 objects, so about 4 ids an object): a block of 8 ids holds about two
#: objects, so the blocks' edges, which fall anywhere in an object, cut few of them.
OBJECT_BLOCK = 8
LEVEL, RESAMPLES, SEED = 0.95, 10_000, 0  # the interval's level, bootstrap draws, and their seed (fixed)


def object_groups(samples, block: int = OBJECT_BLOCK) -> dict[str, str]:
    """``{image id: object}``: the recorded ``object_id`` of each sample, else its block of ``block`` consecutive ids.

    Blocks follow the ids' sorted order, as the kit's object-wise folds do (:func:`agn_lite.splits.k_folds`).
    """
    if all(s.object_id is not None for s in samples):
        return {s.id: f"object {s.object_id}" for s in samples}
    ids = sorted({s.id for s in samples})  # each image once, however many runs scored it
    groups = {}
    for start in range(0, len(ids), block):
        members = ids[start : start + block]
        groups |= {id_: f"ids {members[0]}-{members[-1]}" for id_ in members}
    return groups


def bootstrap_interval(hits, groups, level: float = LEVEL, resamples: int = RESAMPLES, seed: int = SEED) -> dict:
    """The percentile bootstrap interval of an accuracy in % (the mean of ``hits``), resampling whole groups.

    ``hits``: one number per image (1 hit, 0 miss, or a mean over seeds); ``groups``: each
    image's object. Each draw takes as many objects as there are, with replacement, and
    scores the images of those drawn: an object drawn twice counts twice.
    """
    hits, groups = np.asarray(hits, float), np.asarray(groups)
    if hits.shape != groups.shape or not len(hits):
        raise InputError(f"bootstrap_interval: expected one group per hit, got {len(groups)} for {len(hits)}")
    _, index = np.unique(groups, return_inverse=True)
    sums, counts = np.bincount(index, weights=hits), np.bincount(index)
    draws = np.random.default_rng(seed).integers(0, len(sums), (resamples, len(sums)))
    accuracy = 100 * sums[draws].sum(axis=1) / counts[draws].sum(axis=1)
    low, high = np.percentile(accuracy, [50 * (1 - level), 50 * (1 + level)])
    return {
        "level": level,
        "low": round(float(low), 6),
        "high": round(float(high), 6),
        "n_objects": len(sums),
        "resamples": resamples,
        "seed": seed,
    }


def over_folds(runs: list[dict], groups: dict[str, str]) -> dict:
    """One cross-validation (k folds, one or more seeds) summarised per Jaccard threshold.

    ``runs``: one per checkpoint, each with ``seed``, ``fold`` and ``images`` (the per-image
    rows of :func:`agn_lite.evaluate.evaluate_model` on that fold's test images); every seed
    must have every fold. ``groups``: image id -> object (:func:`object_groups`).
    Per threshold: ``per_fold`` (each fold's accuracy in %, the mean over seeds), ``over_folds``
    and ``over_seeds`` (:func:`~agn_lite.analysis.over_seeds.spread` of the folds' and of each
    seed's pooled accuracy) and ``over_objects`` (:func:`bootstrap_interval` of the pooled
    accuracy, each image's hits averaged over the seeds).
    """
    seeds = sorted({r["seed"] for r in runs})
    folds = sorted({r["fold"] for r in runs})
    by_run = {(r["seed"], r["fold"]): r["images"] for r in runs}
    if len(by_run) != len(runs) or len(by_run) != len(seeds) * len(folds):
        raise InputError(
            f"a cross-validation needs every fold once for every seed; got {len(runs)} runs "
            f"for seeds {seeds} and folds {[f + 1 for f in folds]}"
        )
    ids = sorted(im["id"] for fold in folds for im in by_run[seeds[0], fold])
    summary = {}
    for key in runs[0]["images"][0]["correct"]:
        hit = {run: [im["correct"][key] for im in images] for run, images in by_run.items()}
        per_fold = [float(np.mean([100 * np.mean(hit[seed, fold]) for seed in seeds])) for fold in folds]
        per_seed = [100 * float(np.mean([h for fold in folds for h in hit[seed, fold]])) for seed in seeds]
        per_image: dict[str, list] = {}
        for images in by_run.values():
            for im in images:
                per_image.setdefault(im["id"], []).append(im["correct"][key])
        summary[key] = {
            "per_fold": [round(a, 6) for a in per_fold],
            "over_folds": spread(per_fold),
            "over_seeds": spread(per_seed),
            "over_objects": bootstrap_interval([np.mean(per_image[i]) for i in ids], [groups[i] for i in ids]),
        }
    return {"seeds": seeds, "folds": len(folds), "n_images": len(ids), "accuracy": summary}
