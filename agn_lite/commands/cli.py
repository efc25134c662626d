"""The command line: ``python -m agn_lite <command>`` (see ``--help``).

Every user mistake (a wrong path, a corrupt image, a checkpoint of the wrong kind, a
bad option value) is reported on one line with exit status 2, never as a traceback,
and before any work starts where it can be checked up front. Warnings are one line
each, too.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import dataclasses
import hashlib
import io
import json
import math
import os
import sys
import typing
import warnings
from pathlib import Path

import cv2
import matplotlib

from .. import checks
from ..analysis.over_objects import OBJECT_BLOCK, object_groups, over_folds
from ..analysis.over_seeds import summarise_by_kind
from ..checkpoint import atomic_write, load_model, pretrained_path
from ..cornell import find_cornell_samples, load_images
from ..data import EVAL_CROPS, FULL, GraspDataset
from ..environment import stored_data_dir
from ..errors import InputError
from ..evaluate import evaluate_model, per_image_rows
from ..grasp import Grasp, GraspRectangle
from ..images import shrink_for_network
from ..inference import GraspDetector
from ..lessons.figures import depth_to_rgb, draw_grasps
from ..metrics import ANGLE_TOLERANCE_DEG, JACCARDS, jaccard_thresholds
from ..runtime import RUNTIME_CHOICES, RUNTIMES, TOLERANCE, export_checkpoint
from ..splits import split_description
from ..synthetic import DEFAULT_N, ensure_dataset, generate_dataset
from ..synthetic.dataset import check_complete
from ..training.device import resolve_device, use_threads
from ..training.runs import RUN_FILES, replacement_in_progress
from ..training.train import (
    CHOICES,
    FINE_TUNE_LR,
    PAPER_LR,
    TrainConfig,
    check_init,
    check_stored_config,
    held_out_samples,
    run_data,
    train,
)
from .bench import (
    MAX_RUNS,
    SCALING_SIZES,
    benchmark,
    format_benchmark,
    format_scaling,
    format_training_speed,
    plot_scaling,
    scaling,
    training_speed,
)
from .doctor import doctor
from .reproduce import reproduce

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")  # what predict --out can write


def _synth(args):
    generate_dataset(args.out, n=args.n, seed=args.seed)
    print(f"wrote {args.n} Cornell-format samples to {args.out}")


def _data_dir(path):
    """A user-given folder as is (a typo must fail, not fill with synthetic data), else the synthetic set."""
    if path:
        return path
    return str(ensure_dataset())


def _train(args):
    resolve_device(args.device)
    given = {name: getattr(args, name) for name in TRAIN_FLAGS if getattr(args, name) is not None}
    if "test_fraction" in given and args.folds:
        raise InputError(
            "--test-fraction and --folds: with --folds K each fold in turn is the test split, "
            "so --test-fraction would not be used; pass only one of them"
        )
    config = TrainConfig(**given | {"data": args.data})
    config.validate()  # before the synthetic set may be generated
    config.data = _data_dir(args.data)
    # k-fold cross-validation: one run per fold, OUT/fold1 ... OUT/foldK, each tested on its own fold
    runs = (
        [(config, Path(args.out))]
        if not args.folds
        else [(dataclasses.replace(config, fold=k), Path(args.out) / f"fold{k + 1}") for k in range(args.folds)]
    )
    # Everything checked before the first run starts or any old run is moved aside:
    checks.output_dir(args.out, "--out")
    check_init(config, [out for _, out in runs])
    for run_config, _ in runs:
        run_config.splits()  # the data folder, and --folds against its number of images
    resumes = _fold_resumes(runs, args) if args.folds else [args.resume]
    if args.folds:
        print(f"{args.folds} folds, {split_description(find_cornell_samples(config.data), config.split)}")
    for (run_config, out), resume in zip(runs, resumes):
        if args.folds:
            print(f"fold {run_config.fold + 1} of {args.folds} -> {out}" + (" (resumed)" if resume else ""))
        history = train(run_config, out, device=args.device, resume=resume, overwrite=args.overwrite)
        if history.get("best_epoch"):
            best = history["epochs"][history["best_epoch"] - 1]
            print(f"best epoch {best['epoch']}: validation accuracy {best['val_accuracy']:.3f}; checkpoints in {out}")
    if args.folds:
        print(f"accuracy over the folds: python -m agn_lite evaluate --checkpoint {Path(args.out)}/fold*/best.pt")


def _fold_resumes(runs, args) -> list[bool]:
    """Which folds of a cross-validation to resume: with ``--resume``, every fold that holds a run
    (the others start); without it, a partly or fully trained cross-validation is refused,
    saying how to continue it."""
    started = [any((out / name).exists() for name in RUN_FILES) for _, out in runs]
    if args.resume:
        return started if any(started) else [True] * len(runs)  # nothing at all: fold1 says so
    if any(started) and not args.overwrite:
        done = [out.name for (_, out), s in zip(runs, started) if s]
        raise InputError(
            f"--out '{args.out}' already holds {len(done)} of the {len(runs)} folds of this cross-validation "
            f"({', '.join(done)}): continue every unfinished fold with the same command and --resume, "
            f"replace them all with --overwrite, or choose another --out"
        )
    return [False] * len(runs)


def _evaluate(args):
    args.jaccard = jaccard_thresholds(args.jaccard, "--jaccard")
    checks.between(args.angle, "--angle", 0, 90, inclusive=True)
    checks.count(args.object_block, "--object-block")
    _check_evaluate_outputs(args)
    device = resolve_device(args.device)
    for checkpoint in args.checkpoint:  # every file checked before any work
        checks.input_file(checkpoint, "checkpoint")
        if replacement_in_progress(Path(checkpoint).parent):  # its files are of neither run
            raise InputError(
                f"'{checkpoint}' is in a run folder half-way through an --overwrite (killed, or still in its first "
                f"epoch): once no train runs on it, run 'train' on it again, which first puts the old run back"
            )
    _refuse_repeats(args.checkpoint, [Path(c).resolve() for c in args.checkpoint], "is the same file as")
    loaded = [load_model(checkpoint, map_location=device) for checkpoint in args.checkpoint]
    # a copy of a checkpoint under another name would fake a zero spread just as well
    _refuse_repeats(args.checkpoint, [_weights_digest(model) for model, _ in loaded], "holds the same weights as")
    evaluated = [_evaluate_one(c, model, config, args) for c, (model, config) in zip(args.checkpoint, loaded)]
    summaries = [summary for summary, _, _ in evaluated]
    groups = summarise_by_kind(summaries) if len(summaries) > 1 else None
    folds = _cross_validations(evaluated, args.object_block)
    if args.per_image:
        _write_per_image(args.per_image, evaluated)
    if args.gallery:
        _write_gallery(args.gallery, evaluated, args.gallery_n or GALLERY_N)
    if args.json:
        if groups is None:
            print(json.dumps(summaries[0]))
        else:
            print(json.dumps({"runs": summaries, "over_runs": groups, "cross_validations": folds}))
        return
    for summary in summaries:
        print(
            f"{summary['checkpoint']}: {summary['kind']} ({summary['input']}) on {summary['n_images']} images: "
            f"{summary['split']}; crop {args.crop}"
        )
        for j, acc in summary["accuracy"].items():
            print(f"  Jaccard > {j}, angle <= {args.angle:g} deg: {100 * acc:5.1f}%")
        print(f"  point metric (centre within 20 px): {100 * summary['point_accuracy']:.1f}%")
    if args.crop == "gt_centre":
        print("(gt_centre crops are centred on the labels: the standard protocol, which leaks their position)")
    if args.crop == FULL:
        print("(full: the whole image as predict and the instructor page see it, the top-1 grasp of its map)")
    kinds = [(group["kind"], group["input"]) for group in groups or ()]
    for group in groups or ():
        what = f"{group['kind']} ({group['input']})"
        if kinds.count((group["kind"], group["input"])) > 1:  # the same kind trained on other data: say which
            what += f" trained on {group['trained_on']}"
        if group["accuracy"] is None:  # one run is not a spread
            print(f"{what}: 1 checkpoint, no spread (give several runs of the same model and input for one)")
            continue
        images = "all on the same test images" if group["same_images"] else "each on its own images"
        print(f"{what} over the {group['n']} checkpoints (mean ± sd, min-max; {images}):")
        for j, s in group["accuracy"].items():
            print(f"  Jaccard > {j}: {s['mean']:5.1f} ± {s['sd']:.1f}% ({s['min']:.1f}-{s['max']:.1f})")
    for cv in folds:
        _print_cross_validation(cv)
    for flag, path in (("per-image rows", args.per_image), ("gallery of the worst images", args.gallery)):
        if path:
            print(f"{flag} written to {path}")


GALLERY_N = 8  # images in --gallery unless --gallery-n says otherwise


def _check_evaluate_outputs(args) -> None:
    """``--per-image`` and ``--gallery``: writable files of the right kind (so never the same file), and
    ``--gallery-n`` only with a gallery."""
    if args.gallery_n is not None:
        if not args.gallery:
            raise InputError("--gallery-n: it sets how many images --gallery shows; pass --gallery OUT.png too")
        checks.count(args.gallery_n, "--gallery-n")
    if args.per_image:
        checks.output_file(args.per_image, "--per-image", overwrite=args.overwrite, suffixes=(".csv", ".json"))
    if args.gallery:
        checks.output_file(args.gallery, "--gallery", overwrite=args.overwrite, suffixes=(".png",))


def _write_per_image(path, evaluated) -> None:
    """One row per image and checkpoint (:func:`~agn_lite.evaluate.per_image_rows`), as CSV or JSON by the suffix."""
    rows = [row for summary, result, _ in evaluated for row in per_image_rows(result, summary["checkpoint"])]
    if Path(path).suffix.lower() == ".json":
        text = json.dumps(rows, indent=1)
    else:
        buffer = io.StringIO()
        writer = csv.DictWriter(buffer, fieldnames=list(rows[0]), lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)
        text = buffer.getvalue()
    atomic_write(path, lambda f: f.write(text.encode()))


def _write_gallery(path, evaluated, n: int) -> None:
    """The ``n`` images of lowest best IoU over every checkpoint, drawn as the network saw them."""
    matplotlib.use("Agg")  # a file, with or without a display
    import matplotlib.pyplot as plt

    from ..lessons.figures import draw_failure_gallery, to_display

    rows = [(im, s, dataset, k) for s, result, dataset in evaluated for k, im in enumerate(result["images"])]
    panels = []
    for image, summary, dataset, k in sorted(rows, key=lambda row: row[0]["best_iou"])[:n]:
        inputs, _, corners = dataset[k]
        run = f"{Path(*Path(summary['checkpoint']).parts[-3:])}: " if len(evaluated) > 1 else ""
        panels.append(
            {
                "image": to_display(inputs.numpy()),
                "truths": [GraspRectangle(c) for c in corners.numpy()],
                "grasp": None if image["grasp"] is None else Grasp(*image["grasp"]),
                "title": f"{run}pcd{image['id']}\nbest IoU {image['best_iou']:.2f}",
            }
        )
    figure = draw_failure_gallery(panels)
    atomic_write(path, lambda f: figure.savefig(f, format="png", dpi=100))
    plt.close(figure)


def _refuse_repeats(checkpoints, keys, relation: str) -> None:
    """One line naming the first two of ``checkpoints`` whose ``keys`` are equal."""
    first = {}
    for checkpoint, key in zip(checkpoints, keys):
        if key in first:
            raise InputError(
                f"--checkpoint '{checkpoint}' {relation} '{first[key]}': give each run once "
                "(a repeat would count as another run and fake a zero spread)"
            )
        first[key] = checkpoint


def _weights_digest(model) -> str:
    """A hash of a model's weights: two files with equal weights are one run."""
    digest = hashlib.sha256()
    for name, tensor in model.state_dict().items():
        digest.update(name.encode())
        digest.update(tensor.detach().cpu().contiguous().numpy().tobytes())
    return digest.hexdigest()


def _images_digest(samples) -> str:
    """What a run was scored on, as a short hash of its image files: equal for runs that share their images."""
    paths = "\n".join(sorted(str(sample.rgb.resolve()) for sample in samples))
    return hashlib.sha256(paths.encode()).hexdigest()[:12]


def _evaluate_one(checkpoint, model, config, args) -> tuple:
    """Evaluate one loaded checkpoint as ``evaluate`` was asked to; return its summary dict, the
    :func:`~agn_lite.evaluate.evaluate_model` result and the dataset it was scored on."""
    check_stored_config(config, checkpoint)  # before its data, split and output size are used
    trained_on = config.get("data")  # None in checkpoints that do not record it
    if trained_on is not None:
        trained_on = str(stored_data_dir(trained_on))  # the same folder from any working folder
    # Without --data: the checkpoint's own data (refused if it is gone), else the kit's default set.
    data = args.data or (str(run_data(config, checkpoint)) if trained_on else _data_dir(None))
    same = trained_on is None or Path(data).resolve() == Path(trained_on).resolve()
    subset = args.subset or ("test" if same else "all")  # another folder has no test split of this run
    if subset == "test":  # on the run's own folder, its splits must come back as they were
        samples = held_out_samples(config, data, checkpoint if trained_on is not None and same else None)
        if not samples:
            raise InputError(
                f"'{checkpoint}' was trained without a test split (--test-fraction 0): "
                f"evaluate it on other data with --data DIR --subset all"
            )
        split = (
            f"test split of the checkpoint's run ({config.get('split_description', config.get('split'))})"
            if trained_on is not None and same
            else f"split of {data} made with the checkpoint's split settings, not its run's test split "
            f"({'it does not record its training data' if same else f'it was trained on {trained_on}'})"
        )
    else:
        check_complete(data)  # a half-generated synthetic set is never scored on
        samples = find_cornell_samples(data)
        split = f"all {len(samples)} samples in {data}" + (
            ""
            if trained_on is None
            else " (the checkpoint's training images included)"
            if same
            else f" (the checkpoint was trained on {trained_on})"
        )
    dataset = GraspDataset(samples, config.get("output_size", 224), config["input"], args.crop)
    result = evaluate_model(model, dataset, jaccards=args.jaccard, angle_tol_deg=args.angle)
    summary = {
        "model": config["model"],
        # the kind of run: an AGN trained with the attention loss is another method than the paper's AGN
        "kind": config["model"] + ("+att" if config.get("attention_loss") else ""),
        "input": config["input"],
        "checkpoint": str(checkpoint),
        "images": _images_digest(dataset.samples),
        "data": data,
        "trained_on": trained_on,
        "subset": subset,
        "split": split,
        "crop": args.crop,
        "n_images": result["n_images"],
        "accuracy": result["accuracy"],
        "point_accuracy": result["point_accuracy"],
        "mean_iou": result["mean_iou"],
        "angle_tol_deg": args.angle,
        "seed": config.get("seed"),
        "folds": config.get("folds", 0),  # k of a k-fold run, 0 for others; its fold in "fold" (from 0)
        "fold": config.get("fold", 0),
        "split_seed": config.get("split_seed", config.get("seed")),  # (as held_out_samples reads it)
    }
    return summary, result, dataset


def _cross_validations(evaluated, block: int) -> list[dict]:
    """The k-fold runs among the checkpoints, each scored on its own fold, summarised over folds, seeds and objects.

    Runs of one model kind, input, data and split settings make one cross-validation
    (:func:`~agn_lite.analysis.over_objects.over_folds`); one that lacks a fold is left out, with a warning.
    """
    groups: dict[tuple, list] = {}
    for summary, result, dataset in evaluated:
        if summary["folds"] and summary["subset"] == "test":
            key = (summary["kind"], summary["input"], summary["data"], summary["folds"], summary["split"])
            key += (summary["split_seed"],)  # the same folds for every seed
            groups.setdefault(key, []).append((summary, result, dataset))
    summaries = []
    for (kind, input, data, k, split, _), runs in groups.items():
        seeds = sorted({s["seed"] for s, _, _ in runs})
        if len(runs) != k * len(seeds) or len({(s["seed"], s["fold"]) for s, _, _ in runs}) != len(runs):
            warnings.warn(
                f"{kind} ({input}): {len(runs)} checkpoints of {k}-fold runs with seeds {seeds}: no estimate over "
                f"folds and objects without every fold's best.pt once for each seed (RUN/fold*/best.pt)",
                stacklevel=2,
            )
            continue
        samples = [sample for _, _, dataset in runs for sample in dataset.samples]
        folds = over_folds(
            [{"seed": s["seed"], "fold": s["fold"], "images": r["images"]} for s, r, _ in runs],
            object_groups(samples, block),
        )
        objects = "recorded object ids" if samples[0].object_id is not None else f"blocks of {block} consecutive ids"
        summaries.append({"kind": kind, "input": input, "data": data, "split": split, "objects": objects} | folds)
    return summaries


def _print_cross_validation(cv: dict) -> None:
    """A cross-validation's accuracy three ways, and which to read for new objects."""
    print(
        f"{cv['kind']} ({cv['input']}), {cv['folds']}-fold cross-validation, seeds {', '.join(map(str, cv['seeds']))}, "
        f"{cv['n_images']} images, each held out once per seed:"
    )
    for j, a in cv["accuracy"].items():
        folds, seeds, objects = a["over_folds"], a["over_seeds"], a["over_objects"]
        over_seeds = (
            f"{seeds['mean']:.1f} ± {seeds['sd']:.1f}% ({seeds['min']:.1f}-{seeds['max']:.1f})"
            if seeds["sd"] is not None
            else f"{seeds['mean']:.1f}% (one seed: no spread)"
        )
        print(f"  Jaccard > {j}:")
        print(
            f"    over folds: {' / '.join(f'{x:.1f}' for x in a['per_fold'])}% "
            f"(mean {folds['mean']:.1f}, {folds['min']:.1f}-{folds['max']:.1f})"
        )
        print(f"    over seeds: {over_seeds}")
        print(
            f"    over objects: {100 * objects['level']:g}% interval {objects['low']:.1f}-{objects['high']:.1f}% "
            f"({objects['n_objects']} objects: {cv['objects']}; bootstrap, "
            f"{objects['resamples']} draws, seed {objects['seed']})"
        )
    print(
        "  for new objects read the interval over objects: it resamples whole objects, while the spread "
        "over seeds is measured on these same images"
    )


def _predict(args):
    checks.count(args.n, "--n")
    if args.out:  # never over an input, never over an existing file unless asked
        checks.output_file(
            args.out, "--out", inputs=(args.image, args.depth), overwrite=args.overwrite, suffixes=IMAGE_SUFFIXES
        )
    checkpoint = args.checkpoint or pretrained_path("agn_real", "rgb")  # the AGN that has seen real photos
    detector = GraspDetector.from_checkpoint(checkpoint, runtime=args.runtime)
    if detector.input != "rgb" and not args.depth:
        raise InputError(f"'{checkpoint}' takes {detector.input} input: pass the depth image with --depth")
    if detector.input == "rgb" and args.depth:
        raise InputError(
            f"'{checkpoint}' takes rgb input only, but --depth was given: "
            f"use a depth or rgbd checkpoint, or leave out --depth"
        )
    rgb, depth = load_images(args.image if detector.input != "depth" else None, args.depth)
    # the upload page's step too: a photo larger than the networks' scale is shrunk to it first
    # (at full size a phone photo takes far longer and more memory, and the objects are larger than any trained on)
    small_rgb, small_depth = (None if x is None else shrink_for_network(x) for x in (rgb, depth))
    full, small = (rgb, small_rgb) if rgb is not None else (depth, small_depth)
    factor = full.shape[1] / small.shape[1]  # 1 for an image already at the networks' scale
    if factor > 1 and not args.json:
        print(
            f"'{args.image if rgb is not None else args.depth}' is {full.shape[1]} x {full.shape[0]} px: shrunk to "
            f"{small.shape[1]} x {small.shape[0]} px (the networks' scale) first; grasps are in the original's pixels"
        )
    grasps = [_scaled(g, factor) for g in detector(small_rgb, small_depth, n=args.n)]
    if args.out:
        canvas = rgb if rgb is not None else depth_to_rgb(depth)
        encoded, image = cv2.imencode(
            Path(args.out).suffix.lower(), cv2.cvtColor(draw_grasps(canvas, grasps), cv2.COLOR_RGB2BGR)
        )
        if not encoded:
            raise InputError(f"--out '{args.out}': OpenCV cannot write this image format (use .png)")
        atomic_write(args.out, lambda f: f.write(image.tobytes()))
    rows = [
        {
            "x": g.x,
            "y": g.y,
            "angle_deg": round(math.degrees(g.angle), 2),
            "width": g.width,
            "length": g.length,
            "quality": g.quality,
        }
        for g in grasps
    ]
    if args.json:
        print(
            json.dumps(
                {
                    "image": args.image,
                    "size": [full.shape[1], full.shape[0]],
                    "network_scale": round(1 / factor, 4),
                    "runtime": detector.runtime,
                    "grasps": rows,
                }
            )
        )
    else:
        for i, r in enumerate(rows, 1):
            print(
                f"grasp {i}: centre ({r['x']:.0f}, {r['y']:.0f}) px, angle {r['angle_deg']:.1f} deg, "
                f"width {r['width']:.1f} px, quality {r['quality']:.2f}"
            )
        if not rows:
            print("no grasp above the quality threshold")
        print(f"(the network ran on {detector.runtime})")
        if args.out:
            print(f"overlay written to {args.out}")


def _scaled(grasp: Grasp, factor: float) -> Grasp:
    """A grasp found on the shrunk image, in the original image's pixels."""
    return Grasp(
        grasp.x * factor, grasp.y * factor, grasp.angle, grasp.width * factor, grasp.length * factor, grasp.quality
    )


def _export(args):
    checks.input_file(args.checkpoint, "checkpoint")
    checks.output_file(args.onnx, "--onnx", inputs=(args.checkpoint,), overwrite=args.overwrite, suffixes=(".onnx",))
    written = export_checkpoint(args.checkpoint, args.onnx)
    sides = f"sides multiples of {written['stride']}" if written["stride"] > 1 else "any sides"
    print(
        f"wrote {args.onnx}: {written['model']} for {written['input']} input, BatchNorm folded, any batch and image "
        f"size ({sides}), the checkpoint's config in its metadata; onnxruntime's maps are within "
        f"{written['max_difference']:.1g} of torch's (at most {TOLERANCE:g} allowed)"
    )


def _bench(args):
    study = args.sizes is not None or args.batch is not None or args.plot is not None  # how cost grows
    if args.train and study:
        raise InputError("--train times training steps at batch 8, 224 x 224: leave out --sizes, --batch and --plot")
    if args.runs is None:
        args.runs = 100 if args.train else 20 if study else 200
    checks.count(args.runs, "--runs", maximum=MAX_RUNS)
    for side in args.sizes or []:
        checks.count(side, "--sizes", minimum=16)
    for batch in args.batch or []:
        checks.count(batch, "--batch")
    if args.plot:
        checks.output_file(args.plot, "--plot", overwrite=True, suffixes=(".png", ".pdf", ".svg"))
    resolve_device(args.device)
    if args.train:
        result = training_speed(device=args.device, steps=args.runs)
        print(json.dumps(result) if args.json else format_training_speed(result))
        return
    if study:
        result = scaling(
            device=args.device,
            sizes=args.sizes or SCALING_SIZES,
            batches=args.batch or (1,),
            runtime=args.runtime,
            runs=args.runs,
        )
        print(json.dumps(result) if args.json else format_scaling(result))
        if args.plot:
            plot_scaling(result, args.plot)
            if not args.json:
                print(f"plot written to {args.plot}")
        return
    result = benchmark(device=args.device, runs=args.runs, runtime=args.runtime)
    print(json.dumps(result) if args.json else format_benchmark(result))


def _reproduce(args):
    matplotlib.use("Agg")  # the report's figures go to files, with or without a display
    resolve_device(args.device)
    checks.output_dir(args.out, "--out")
    report = reproduce(data=args.data, quick=args.quick, out_dir=args.out, device=args.device)
    print(f"report written to {report}")


def _doctor(args) -> int:
    return 0 if doctor() else 1  # a problem found: a script (or CI) can tell


def _demo(args):
    """Serve the instructor page with Voila (see agn_lite/commands/demo.py)."""
    from .demo import serve

    limit = {} if args.max_pages is None else {"max_pages": args.max_pages}
    serve(port=args.port, open_browser=not args.no_browser, **limit)


def _text(value: str) -> str:
    """The argparse type of paths and names: any text but an empty one (an empty --out is the current folder)."""
    if not value.strip():
        raise argparse.ArgumentTypeError("expected a path or a name, got an empty string")
    return value


class _Parser(argparse.ArgumentParser):
    """An argument parser whose mistakes are :class:`InputError` s: one line, like every other mistake."""

    def error(self, message):
        raise InputError(f"{message} (see '{self.prog} --help')")


# The TrainConfig settings that are flags of `train`, with their help (defaults and choices come from TrainConfig).
TRAIN_FLAGS = {
    "data": "Cornell-format folder (default: the synthetic set, generated if missing)",
    "model": None,
    "input": None,
    "epochs": None,
    "batches_per_epoch": "an epoch = this many augmented batches",
    "batch_size": None,
    "lr": f"learning rate (Adam; default {PAPER_LR:g}, or {FINE_TUNE_LR:g} with --init)",
    "split": None,
    "test_fraction": "held out for 'evaluate', never trained on",
    "val_fraction": "of the rest, for choosing best.pt",
    "folds": "k-fold cross-validation: train k runs into OUT/fold1..k, each tested on its own fold",
    "crop": None,
    "max_shift": "augmentation: how far the crop centre moves, in pixels",
    "background": "share of training crops centred anywhere in the photo, not on the labels (shows the background)",
    "seed": "initialisation, augmentation and batch order",
    "split_seed": "which images are test and validation (the same for every --seed)",
    "init": "start from this checkpoint's weights (fine-tuning)",
    "attention_loss": "weight of the kit's attention supervision (an extension; 0 = the paper's AGN)",
    "positive_weight": "weight of the pixels inside a grasp in the loss (1 = plain MSE)",
    "schedule": "learning-rate schedule",
    "warmup": "warmup-cosine: the share of the steps over which the learning rate rises from 0",
    "select": "what best.pt holds: the epoch of the best validation accuracy, or the last one",
}


def _add_train_flags(parser: argparse.ArgumentParser) -> None:
    """One ``--flag`` per entry of :data:`TRAIN_FLAGS`, typed like its TrainConfig field.

    Each defaults to None, "not given" (TrainConfig has the defaults), so that ``_train``
    can tell a flag given together with one that makes it unused (``--test-fraction``
    with ``--folds``).
    """
    hints = typing.get_type_hints(TrainConfig)
    for name, help_text in TRAIN_FLAGS.items():
        kind = next(t for t in typing.get_args(hints[name]) or (hints[name],) if t is not type(None))  # X | None: X
        kind = _text if kind is str else kind
        parser.add_argument("--" + name.replace("_", "-"), type=kind, choices=CHOICES.get(name), help=help_text)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="python -m agn_lite", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("synth", help="generate the synthetic Cornell-format dataset")
    p.add_argument("--out", type=_text, required=True)
    p.add_argument("--n", type=int, default=DEFAULT_N)
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(run=_synth)

    p = sub.add_parser("train", help="train AGN, FCN or GG-CNN")
    _add_train_flags(p)
    p.add_argument("--out", type=_text, required=True, help="run folder for best.pt, last.pt and history.json")
    p.add_argument("--device", type=_text, default="auto", help="auto, cpu or cuda")
    p.add_argument("--resume", action="store_true", help="continue from OUT/last.pt")
    p.add_argument("--overwrite", action="store_true", help="replace the run already in --out")
    p.set_defaults(run=_train)

    p = sub.add_parser("evaluate", help="rectangle-metric accuracy of a checkpoint")
    p.add_argument(
        "--checkpoint",
        type=_text,
        nargs="+",
        required=True,
        help="one or more checkpoints (e.g. RUN/fold*/best.pt): several get mean ± spread",
    )
    p.add_argument(
        "--data",
        type=_text,
        help="Cornell-format folder (default: the checkpoint's training data, else the synthetic set)",
    )
    p.add_argument(
        "--subset",
        choices=["test", "all"],
        help="test: the checkpoint run's held-out test split; all: every sample in --data "
        "(default: test on the checkpoint's own data, all on other data)",
    )
    p.add_argument("--jaccard", type=float, nargs="+", default=list(JACCARDS))
    p.add_argument("--angle", type=float, default=ANGLE_TOLERANCE_DEG, help="angle tolerance in degrees")
    p.add_argument(
        "--crop",
        choices=EVAL_CROPS,
        default=TrainConfig.crop,
        help=f"{FULL}: the whole image, shrunk as predict and the instructor page shrink it, top-1 grasp",
    )
    p.add_argument("--device", type=_text, default="auto")
    p.add_argument("--json", action="store_true")
    p.add_argument("--per-image", type=_text, help="write one row per image to this .csv or .json file")
    p.add_argument("--gallery", type=_text, help="draw the worst images (lowest best IoU) into this .png")
    p.add_argument("--gallery-n", type=int, help=f"how many images --gallery shows (default {GALLERY_N})")
    p.add_argument(
        "--object-block",
        type=int,
        default=OBJECT_BLOCK,
        help="k-fold checkpoints: images of one object for the interval over objects, where no object ids are "
        "recorded (real Cornell): this many consecutive ids",
    )
    p.add_argument("--overwrite", action="store_true", help="replace existing --per-image and --gallery files")
    p.set_defaults(run=_evaluate)

    p = sub.add_parser("predict", help="best grasp(s) on any image")
    p.add_argument("image", type=_text)
    p.add_argument("--depth", type=_text, help="depth TIFF, for depth or RGB-D checkpoints")
    p.add_argument("--checkpoint", type=_text, help="default: agn_real_rgb.pt (fine-tuned on real photos)")
    p.add_argument("--n", type=int, default=1, help="how many grasps")
    p.add_argument("--out", type=_text, help="write the image with the grasps drawn (.png, .jpg, ...)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out file (never an input)")
    p.add_argument(
        "--runtime", choices=RUNTIME_CHOICES, default="auto", help="default: onnxruntime when installed, else torch"
    )
    p.add_argument("--json", action="store_true")
    p.set_defaults(run=_predict)

    p = sub.add_parser("export", help="a checkpoint's network as an ONNX file (for onnxruntime, ROS, TensorRT)")
    p.add_argument("checkpoint", type=_text)
    p.add_argument("--onnx", type=_text, required=True, help="the .onnx file to write")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --onnx file")
    p.set_defaults(run=_export)

    p = sub.add_parser("bench", help="time AGN, FCN and GG-CNN: forward, post-processing, end-to-end")
    p.add_argument("--device", type=_text, default="auto")
    p.add_argument(
        "--runs", type=int, help="timed repetitions (default 200; --sizes 20; with --train, 100 training steps)"
    )
    p.add_argument("--train", action="store_true", help="time training steps instead (data included)")
    p.add_argument(
        "--runtime",
        choices=("auto", *RUNTIMES, "both"),
        default="auto",
        help="where the networks run (default: onnxruntime when installed, else torch); both: side by side",
    )
    p.add_argument(
        "--sizes", type=int, nargs="+", help="how cost grows: AGN and GG-CNN on square images of these sides (px)"
    )
    p.add_argument("--batch", type=int, nargs="+", help="with --sizes: these batch sizes (default 1)")
    p.add_argument("--plot", type=_text, help="with --sizes: draw time per frame against image size into this file")
    p.add_argument("--json", action="store_true")
    p.set_defaults(run=_bench)

    p = sub.add_parser("reproduce", help="the main job: train, evaluate and benchmark; write a report")
    p.add_argument(
        "--data", type=_text, help="Cornell-format folder (default: the synthetic set, generated if missing)"
    )
    p.add_argument("--quick", action="store_true", help="a smoke run: fewer steps, seeds and images")
    p.add_argument("--out", type=_text, default="runs/reproduce")
    p.add_argument("--device", type=_text, default="auto")
    p.set_defaults(run=_reproduce)

    p = sub.add_parser("doctor", help="print the versions that matter for widgets and what to do")
    p.set_defaults(run=_doctor)

    p = sub.add_parser("demo", help="the instructor page (Voila, this machine): a photo upload and the explorers")
    p.add_argument("--port", type=int, help="default 8866, or a free port when 8866 is taken")
    p.add_argument("--no-browser", action="store_true", help="only print the page's address (tests, headless)")
    p.add_argument("--max-pages", type=int, help="most pages open at once, a kernel each (default: sized to a laptop)")
    p.set_defaults(run=_demo)
    return parser


def _show_warning(message, category, filename, lineno, file=None, line=None):
    """Print a warning as one line, without the Python source line the default shows."""
    print(f"warning: {message}", file=sys.stderr)


def main(argv=None) -> int:
    with warnings.catch_warnings():  # restores the default display afterwards (tests call main())
        warnings.showwarning = _show_warning
        try:
            args = build_parser().parse_args(argv)
            use_threads()  # the kit's CPU thread policy (training/device.py), for every command
            return args.run(args) or 0
        except BrokenPipeError:  # the reader of the output left early (evaluate --json | head): nothing to say
            with contextlib.suppress(AttributeError, OSError, ValueError):  # nor for Python to flush at exit
                os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            return 1
        except InputError as e:
            print(f"error: {e}".replace("\n", " "), file=sys.stderr)
            return 2
        except KeyboardInterrupt:
            print(
                "\ninterrupted (checkpoints written so far are complete; 'train --resume' continues)", file=sys.stderr
            )
            return 130
