"""Evaluate a network on a dataset with the rectangle metric (notebook 05; ``python -m agn_lite evaluate``)."""

from __future__ import annotations

import math

import numpy as np
import torch

from .data import FULL, GraspDataset
from .grasp import GraspRectangle
from .inference import GraspDetector, full_image_maps, grasps_from_output, network_stride, predict_maps
from .loss import grasp_loss
from .metrics import (
    ANGLE_TOLERANCE_DEG,
    JACCARDS,
    angle_error,
    best_iou,
    jaccard_key,
    jaccard_thresholds,
    point_correct,
)


def evaluate_model(
    model: torch.nn.Module,
    dataset: GraspDataset,
    jaccards=JACCARDS,
    angle_tol_deg: float = ANGLE_TOLERANCE_DEG,
    top_n: int = 1,
    batch_size: int = 16,
) -> dict:
    """Rectangle-metric accuracy of ``model`` on every image of ``dataset`` (never augmented).

    Returns ``n_images``, ``accuracy`` (``{"0.25": ...}``, keys from
    :func:`~agn_lite.metrics.jaccard_key`), ``point_accuracy`` (centre within 20 px),
    ``mean_iou`` (of each image's :func:`~agn_lite.metrics.best_iou`), ``loss`` and
    ``images``: per image its id, top grasp (x, y, angle in radians, width, length), best IoU,
    pass/fail per threshold and ``angle_error`` (degrees, :func:`~agn_lite.metrics.angle_error`;
    None without a grasp). A ``crop="full"`` dataset is scored as
    :class:`~agn_lite.inference.GraspDetector` (``predict``) runs: BatchNorm folded, each
    whole image padded to the network's stride.
    """
    if dataset.augmentation is not None:
        raise ValueError("evaluation must not use an augmented dataset")
    keys = {jaccard_key(j): j for j in jaccard_thresholds(jaccards)}  # exact keys: 0.251 and 0.254 stay apart
    full = dataset.crop == FULL
    if full:  # whole images differ in size: one at a time, as predict runs them
        detector, batch_size = GraspDetector(model, dataset.input), 1
    model.eval()
    loader = torch.utils.data.DataLoader(
        dataset, batch_size=batch_size, shuffle=False, num_workers=0, collate_fn=GraspDataset.collate
    )
    images, losses = [], []
    for inputs, targets, corners in loader:
        if full:
            outputs = full_image_maps(detector.network, inputs[0].numpy(), network_stride(model))[None]
        else:
            outputs = predict_maps(model, inputs)
        losses.append(float(grasp_loss(torch.from_numpy(outputs), targets)) * len(inputs))
        for output, rect_corners in zip(outputs, corners):
            truth = [GraspRectangle(c) for c in rect_corners.numpy()]
            grasps = grasps_from_output(output, n=top_n)
            best = best_iou(grasps, truth, angle_tol_deg)  # correct at J exactly when best > J
            images.append(
                {
                    "id": dataset.samples[len(images)].id,
                    "grasp": None
                    if not grasps
                    else [
                        round(v, 2)
                        for v in (grasps[0].x, grasps[0].y, grasps[0].angle, grasps[0].width, grasps[0].length)
                    ],
                    "best_iou": best,
                    "correct": {key: best > j for key, j in keys.items()},
                    "point_correct": point_correct(grasps, truth),
                    "angle_error": round(angle_error(grasps[0], truth), 2) if grasps else None,
                }
            )
    n = len(images)
    return {
        "n_images": n,
        "accuracy": {key: float(np.mean([im["correct"][key] for im in images])) for key in keys},
        "point_accuracy": float(np.mean([im["point_correct"] for im in images])),
        "mean_iou": float(np.mean([im["best_iou"] for im in images])),
        "loss": sum(losses) / n,
        "angle_tol_deg": angle_tol_deg,
        "crop": dataset.crop,
        "images": images,
    }


def per_image_rows(result: dict, checkpoint: str = "") -> list[dict]:
    """One flat row per image of an :func:`evaluate_model` result, for a CSV or JSON file (``evaluate --per-image``).

    Columns: ``checkpoint``, ``id``, ``hit_<J>`` per threshold, ``best_iou``, ``angle_error_deg``
    and the top grasp's ``grasp_x``, ``grasp_y`` (px), ``grasp_angle_deg``, ``grasp_width`` (px);
    the grasp's columns are empty (None) where the network found none.
    """
    rows = []
    for image in result["images"]:
        x, y, angle, width = image["grasp"][:4] if image["grasp"] else (None,) * 4
        rows.append(
            {"checkpoint": checkpoint, "id": image["id"]}
            | {f"hit_{key}": hit for key, hit in image["correct"].items()}
            | {
                "best_iou": round(image["best_iou"], 4),
                "angle_error_deg": image["angle_error"],
                "grasp_x": x,
                "grasp_y": y,
                "grasp_angle_deg": None if angle is None else round(math.degrees(angle), 2),
                "grasp_width": width,
            }
        )
    return rows


def label_ceiling(dataset: GraspDataset, jaccard: float = JACCARDS[0]) -> float:
    """The accuracy of a perfect network on ``dataset``: its own target maps, decoded as a network's output.

    What no training can beat: one angle and width per pixel (overlapping labels overwrite
    each other), a blurred decoding, one peak, and a jaw of half the opening in the metric.
    """
    if dataset.target_stride != 1 or dataset.augmentation is not None:
        raise ValueError("the label ceiling needs full-resolution targets of an unaugmented dataset")
    hits = []
    for index in range(len(dataset)):
        _, targets, corners = dataset[index]
        grasps = grasps_from_output(targets.numpy())
        hits.append(best_iou(grasps, [GraspRectangle(c) for c in corners.numpy()]) > jaccard)
    return float(np.mean(hits))
