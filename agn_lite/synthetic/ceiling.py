"""How well any model can score on these labels: the labeller's random sample of grasps sets a ceiling."""

from __future__ import annotations

import numpy as np

from ..grasp import Grasp
from ..metrics import best_iou
from .labels import label_positives
from .scene import placed_object
from .streams import IMAGE_STREAM, stream


def label_ceiling(indices, seed: int = 0, resamples: int = 20) -> tuple[float, float]:
    """Bounds on the best top-1 accuracy (J > 0.25) that *any* model can expect on images ``indices``.

    The labeller marks a random sample of each object's feasible grasps (2-10 of them),
    so a perfectly placed grasp can still miss every label of an image. For each image
    the labels are drawn again ``2 * resamples`` times, and every grasp of the first
    half (with the predicted length = width / 2 that the metric gives a network's) is
    scored against the first half's label sets. The best one's score there is an upper
    estimate (chosen and scored on the same draws); its score on the second half a lower
    bound. Returns ``(lower, upper)``, each the mean over the images; ``reproduce``
    reports them for the test split (about 1 s per image at ``resamples=20``).
    """
    lower, upper = [], []
    for index in indices:
        _, shape, matrix, layer, _, _ = placed_object(int(index), seed)
        # fresh label draws: streams of their own, beside the image's
        draws = [
            label_positives(shape, matrix, layer, stream(seed, IMAGE_STREAM, int(index), 1, k))
            for k in range(2 * resamples)
        ]
        pick, judge = draws[:resamples], draws[resamples:]
        grasps = [
            Grasp(g.x, g.y, g.angle, g.width, g.width / 2) for labels in pick for g in (r.to_grasp() for r in labels)
        ]
        hits = [np.mean([best_iou(g, labels) > 0.25 for labels in pick]) for g in grasps]
        best = grasps[int(np.argmax(hits))]
        upper.append(max(hits))
        lower.append(np.mean([best_iou(best, labels) > 0.25 for labels in judge]))
    return float(np.mean(lower)), float(np.mean(upper))
