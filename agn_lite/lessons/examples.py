"""The data behind the lessons' figures and explorers: a run's test split, display crops, the models' outputs.

* :func:`held_out_dataset` -- the held-out test split a checkpoint was never trained on
  (notebooks 03-05);
* :func:`collect` -- every model of a comparison run once on the same images, with the
  images, inputs and labels beside their outputs: what the figures of
  :mod:`agn_lite.lessons.figures` and the explorers of :mod:`agn_lite.lessons.explorers` draw (notebooks 03-05);
* :func:`crop_image` / :func:`augmented_crop` -- the crop the network sees, as an
  image to look at (notebooks 02-05);
* :func:`attention_summary` (notebook 04) and :func:`explain` (notebook 05): the
  numbers behind a table and behind the metric explorer's verdicts;
* :func:`gate_ablations` and :func:`reproduced_gate_ablations` (notebook 04): accuracy
  with the gates switched, measured here and over the seeds of the shipped ``reproduce`` run.

The crops go through the dataset's own transforms (:func:`agn_lite.data.crop_transform`,
:meth:`agn_lite.data.GraspDataset.transform`), so what a lesson shows is what the
network is fed.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import torch

from .. import checks
from ..analysis.alpha import alpha_inside_outside, attention_maps
from ..analysis.over_seeds import spread
from ..checkpoint import load_history, load_model, shipped_results
from ..data import GraspDataset, crop_transform, warp_crop
from ..evaluate import evaluate_model
from ..grasp import GraspRectangle, as_rectangle
from ..images import MAX_CROP_SIDE
from ..inference import grasps_from_output, predict_maps
from ..metrics import ANGLE_TOLERANCE_DEG, best_iou, match_table
from ..models import switch_gates
from ..synthetic import ensure_dataset
from ..training.train import held_out_samples
from .figures import depth_to_rgb


def held_out_dataset(config: dict, crop: str = "gt_centre", data=None, limit=None) -> GraspDataset:
    """The held-out test split of the training run described by a checkpoint's ``config``.

    The split is rebuilt from the run's settings (seed, split kind, fractions, image
    count) on ``data`` -- by default the kit's data folder, which is the synthetic set
    or ``$AGN_LITE_DATA`` (see :func:`agn_lite.synthetic.ensure_dataset`). Returns a
    non-augmented :class:`~agn_lite.data.GraspDataset` with the given ``crop`` centring,
    of the split's first ``limit`` images when ``limit`` is given (quick mode).
    Notebooks 03-05.
    """
    if limit is not None:
        checks.count(limit, "held_out_dataset: limit")
    test = held_out_samples(config, data or ensure_dataset(progress=False))[:limit]
    return GraspDataset(test, config.get("output_size", 224), config.get("input", "rgb"), crop)


def crop_image(dataset: GraspDataset, index: int) -> np.ndarray:
    """The RGB crop (H x W x 3, uint8) that ``dataset[index]`` feeds the network, for display.

    A depth-only dataset shows its depth crop as grey levels. Notebooks 03-05 (via :func:`collect`).
    """
    rgb, depth = dataset.images(index)
    if rgb is None:
        rgb = depth_to_rgb(depth)
    return warp_crop(rgb, dataset.transform(index), dataset.output_size)


def augmented_crop(
    image: np.ndarray, rectangles, rotation_deg: float = 0.0, zoom: float = 1.0, centre=None, size: int = 224
):
    """A ``size`` crop of ``image`` rotated and zoomed about ``centre``, with the rectangles moved along.

    ``centre`` defaults to the mean of the rectangles' corners (the standard crop).
    Image and rectangles go through the same 2 x 3 affine map
    (:func:`agn_lite.data.crop_transform`), which is why the maps drawn from the moved
    rectangles still fit the moved image. Returns ``(crop, rectangles_in_crop, matrix)``.
    Notebook 02.
    """
    checks.image(image, "augmented_crop: image")
    checks.not_empty(rectangles, "augmented_crop: rectangles", "grasp rectangles")
    rectangles = [as_rectangle(r) for r in rectangles]
    checks.count(size, "augmented_crop: size", maximum=MAX_CROP_SIDE)
    checks.finite(rotation_deg, "augmented_crop: rotation_deg")
    checks.positive(zoom, "augmented_crop: zoom")
    if centre is None:
        centre = np.concatenate([r.corners for r in rectangles]).mean(axis=0)
    centre = checks.point(centre, "augmented_crop: centre")
    matrix = crop_transform(centre, size, math.radians(rotation_deg), zoom)
    return warp_crop(image, matrix, size), [r.transformed(matrix) for r in rectangles], matrix


def collect(models: dict, dataset: GraspDataset, indices=None, top_n: int = 1, batch_size: int = 16) -> SimpleNamespace:
    """Run each model of ``models`` (``{name: model}``) on images of ``dataset`` once.

    Returns a namespace: ``indices``, ``ids``, ``images`` (RGB crops), ``inputs`` (the
    network inputs, C x H x W arrays), ``truths`` (ground-truth rectangles per image),
    ``outputs[name]`` (raw 4 x H x W maps per image) and ``grasps[name]`` (the
    ``top_n`` best grasps per image). The explorers and the comparison figures share it.
    Notebooks 03-05 and ``reproduce``'s figures.
    """
    checks.not_empty(models, "collect: models", "{name: model} entries")
    if indices is not None:
        checks.not_empty(indices, "collect: indices", "image indices")
    indices = list(range(len(dataset))) if indices is None else [int(i) for i in indices]
    items = [dataset[i] for i in indices]
    inputs = torch.stack([x for x, _, _ in items])
    result = SimpleNamespace(
        indices=indices,
        ids=[dataset.samples[i].id for i in indices],
        images=[crop_image(dataset, i) for i in indices],
        inputs=[x.numpy() for x in inputs],
        truths=[[GraspRectangle(c) for c in corners.numpy()] for _, _, corners in items],
        outputs={},
        grasps={},
    )
    for name, model in models.items():
        model.eval()
        batches = [predict_maps(model, inputs[i : i + batch_size]) for i in range(0, len(inputs), batch_size)]
        outputs = np.concatenate(batches) if batches else []
        result.outputs[name] = list(outputs)
        result.grasps[name] = [grasps_from_output(o, n=top_n) for o in outputs]
    return result


def attention_summary(model, data: SimpleNamespace) -> list[list]:
    """Per image of ``data``: its id, then for gate 2 and gate 1 the mean alpha inside / outside the labels.

    ``data`` comes from :func:`collect`. Notebook 04's table.
    """
    checks.gated(model, "attention_summary: model")
    rows = []
    for k, (x, image, truths) in enumerate(zip(data.inputs, data.images, data.truths)):
        _, alphas = attention_maps(model, x)
        rows.append(
            [
                data.ids[k],
                *alpha_inside_outside(alphas[2], truths, image.shape),
                *alpha_inside_outside(alphas[1], truths, image.shape),
            ]
        )
    return rows


#: The gate settings of :func:`gate_ablations`: (row label, gate mode, gates).
GATE_ABLATIONS = (
    ("as trained (both gates attend)", None, ()),
    ("gate 1 off: alpha1 := 1", "ones", (1,)),
    ("gate 2 off: alpha2 := 1", "ones", (2,)),
    ("both off: alpha := 1", "ones", (1, 2)),
    ("alpha1 := its mean", "mean", (1,)),
    ("alpha2 := its mean", "mean", (2,)),
    ("both: alpha := their mean", "mean", (1, 2)),
)


def gate_ablations(models: dict, dataset: GraspDataset, jaccard: str = "0.25") -> list[list]:
    """Accuracy (%, J > ``jaccard``) on every image of ``dataset`` of each ``{label: AGN}`` with its
    gates set as in each row of :data:`GATE_ABLATIONS` (:func:`agn_lite.models.switch_gates`).

    Returns one row per setting: its label, then one accuracy per model. The models'
    gates are left as they were. Notebook 04's ablation table.
    """
    checks.not_empty(models, "gate_ablations: models", "{name: AGN} entries")
    rows = []
    for label, mode, gates in GATE_ABLATIONS:
        row = [label]
        for model in models.values():
            with switch_gates(model, mode, *gates):
                row.append(100 * evaluate_model(model, dataset)["accuracy"][jaccard])
        rows.append(row)
    return rows


def reproduced_gate_ablations(path=None, jaccard: str = "0.25") -> list[list]:
    """Per AGN run of a ``reproduce`` ``results.json`` (default: the shipped
    ``agn_lite/weights/reproduce_results.json``, the run behind the shipped weights):
    ``[run, accuracy %, accuracy with alpha := its mean, with alpha := 1, alpha ratio
    inside / elsewhere of gate 1, of gate 2]`` (J > ``jaccard``, gt_centre crop).

    The spread over seeds that notebook 04's single checkpoints cannot show.
    """
    results = json.loads(Path(path).read_text()) if path else shipped_results()
    rows = []
    for name, run in results["runs"].items():
        if "alpha" not in run:
            continue  # FCN, GG-CNN: no gates
        measured = (run["accuracy"]["gt_centre"], run["gates_mean"], run["gates_ones"])
        accuracy = [100 * m["accuracy"][jaccard] for m in measured]
        rows.append([name, *accuracy, run["alpha"]["gate1"]["ratio"], run["alpha"]["gate2"]["ratio"]])
    return rows


def explain(
    grasps, truths, jaccard: float = 0.25, angle_tol_deg: float = ANGLE_TOLERANCE_DEG
) -> tuple[bool, float, str]:
    """Why an image passes or fails the rectangle metric: ``(passed, best_iou, reason)``.

    ``best_iou`` is :func:`agn_lite.metrics.best_iou`, the number the metric compares
    with the threshold. When the image fails only for the angle (some label overlaps
    enough, but none within the tolerance), the reason says how far off that label's
    angle is (from :func:`agn_lite.metrics.match_table`). Notebook 05.
    """
    checks.between(jaccard, "explain: jaccard", 0, 1)
    checks.between(angle_tol_deg, "explain: angle_tol_deg", 0, 90, inclusive=True)
    if not grasps:
        return False, 0.0, "no grasp found"
    best = best_iou(grasps, truths, angle_tol_deg)
    if best > jaccard:
        return True, best, f"IoU {best:.2f} > {jaccard:.2f}"
    # the label that overlaps most, whatever its angle
    ious, angles = max((match_table(g, truths) for g in grasps), key=lambda table: table[0].max(initial=0.0))
    if ious.max(initial=0.0) > jaccard:
        k = int(ious.argmax())
        return False, best, f"angle {angles[k]:.0f} deg off (IoU {ious[k]:.2f})"
    return False, best, f"best IoU {best:.2f} <= {jaccard:.2f}"


def seed_table(accuracies: dict) -> tuple[list, list]:
    """``(header, rows)`` of the per-seed table: each model, its accuracy per seed, mean ± sd and min–max.

    ``accuracies`` is :func:`agn_lite.analysis.over_seeds.per_seed`'s ``{label: {seed: accuracy %}}``
    (every model with the same seeds); the spread is :func:`agn_lite.analysis.over_seeds.spread`.
    For :func:`agn_lite.lessons.explorers.format_table`. Notebook 03.
    """
    seeds = list(next(iter(accuracies.values())))
    header = ["model", *(f"seed {s}" for s in seeds), "mean ± sd", "min–max"]
    rows = []
    for label, by_seed in accuracies.items():
        s = spread(by_seed.values())
        rows.append(
            [
                label,
                *by_seed.values(),
                f"{s['mean']:.1f}" + ("" if s["sd"] is None else f" ± {s['sd']:.1f}"),
                f"{s['min']:.0f}–{s['max']:.0f}",
            ]
        )
    return header, rows


def score_runs(checkpoints: dict, jaccards=("0.25", "0.35"), data=None, limit=None) -> tuple[list, list, str]:
    """Score each checkpoint on its own held-out test split: ``(header, rows, caption)`` for a table.

    ``checkpoints`` maps a label to a checkpoint path (with its training history beside
    it, :func:`agn_lite.checkpoint.load_history`). Each row: the label, the training
    budget (epochs × batches per epoch = batches), the best epoch (the one ``best.pt``
    kept, chosen on validation), the number of test images, the accuracy in % per
    Jaccard threshold and the mean IoU (:func:`agn_lite.evaluate.evaluate_model`). Every
    run is scored on the test split its own config describes (:func:`held_out_dataset`
    on ``data``), never on images it trained on; the caption says whether all runs share
    those images (the same ``split_seed`` and data: they do, whatever their ``seed``).
    ``limit`` scores the first images of each split only (quick mode). Notebook 03.
    """
    header = [
        "model",
        "trained (batches)",
        "best epoch",
        "test images",
        *(f"accuracy % (J > {j})" for j in jaccards),
        "mean IoU",
    ]
    rows, splits = [], []
    for label, path in checkpoints.items():
        model, config = load_model(path)
        history = load_history(path)
        test = held_out_dataset(config, data=data, limit=limit)
        result = evaluate_model(model, test)
        epochs, per_epoch = config["epochs"], config["batches_per_epoch"]
        rows.append(
            [
                label,
                f"{epochs} × {per_epoch} = {epochs * per_epoch:,}",
                history["best_epoch"],
                len(test),
                *(100 * result["accuracy"][j] for j in jaccards),
                result["mean_iou"],
            ]
        )
        splits.append([s.id for s in test.samples])
    same = all(ids == splits[0] for ids in splits)
    caption = (
        f"every run on the same {len(splits[0])} held-out test images"
        if same
        else "each run on its own held-out test split (not the same images: compare with care)"
    )
    return header, rows, caption
