"""The ``reproduce`` report: its results.json as Markdown, the paper's tables beside the measured ones.

Every number comes from the results dict (:func:`agn_lite.commands.reproduce.reproduce` writes
both); accuracies over seeds are printed as ``mean ± sd (min–max)``.
"""

from __future__ import annotations

from .. import paper
from ..analysis.over_seeds import RUN_LABELS
from ..data import CROPS
from ..metrics import STANDARD_KEY, jaccard_key

#: How the report and its figures name the runs: it says which row is not the paper's method.
LABELS = RUN_LABELS | {"agn+att": "AGN+att (kit extension)"}


def _cell(s: dict) -> str:
    """``mean ± sd (min–max)`` of one accuracy over seeds; the plain value for a single run."""
    if s["n"] == 1:
        return f"{s['mean']:.1f}"
    return f"{s['mean']:.1f} ± {s['sd']:.1f} ({s['min']:.0f}–{s['max']:.0f})"


def _pct(x) -> str:
    return "–" if x is None else f"{x:.1f}"


def markdown_report(results: dict) -> str:
    """``report.md`` from a ``reproduce`` results.json: the measured tables beside the paper's, over seeds."""
    sections = (_header, _table_i, _claims, _attention, _gates, _more_training, _table_ii, _every_run, _figures)
    return "\n".join(line for section in sections for line in section(results))


def _header(results: dict) -> list[str]:
    """What was trained on which data, with which budget; how to read the cells."""
    budget, split = results["budget"], results["split"]
    configs = results["configs"]
    config = configs["agn_seed0"] if "agn_seed0" in configs else next(iter(configs.values()))
    n_test = split["n_test"]
    seeds = ", ".join(str(s) for s in budget["seeds"])
    return [
        "# AGN-lite reproduction report",
        "",
        f"Data: `{results['data']}`. {split['description']} split: {split['n_train']} training, "
        f"{split['n_val']} validation (model selection), {n_test} test images (reported below, never used for "
        f"selection); one test image is {100 / max(n_test, 1):.1f} percentage points.",
        f"Budget: {config['epochs']} epochs x {config['batches_per_epoch']} batches of {config['batch_size']} "
        f"augmented {config['output_size']} x {config['output_size']} crops for FCN, AGN and AGN+att alike, "
        f"seeds {seeds} each; **GG-CNN: seed {budget['ggcnn_seeds'][0]} only, {budget['ggcnn_batches_per_epoch']} "
        f"batches per epoch** (each of its steps computes {_ggcnn_cost(results)}), so its numbers are a lower bound. "
        f"Adam lr {config['lr']:g}, {config['schedule']} schedule, positive-pixel loss weight "
        f"{config['positive_weight']:g}."
        + (" **QUICK MODE: a smoke test, not a result.**" if results["quick"] else ""),
        "Rectangle metric: top-1 grasp, angle within 30 deg and IoU strictly above the threshold.",
        "Measured cells: mean ± standard deviation over the seeds, (min–max) in brackets.",
        "",
        "**Paper** rows are copied from the paper (Cornell, image-wise). **Measured** rows were measured "
        "here by this run on the data above; they are not comparable to the paper's dataset.",
    ]


def _ggcnn_cost(results: dict) -> str:
    """How much more GG-CNN computes than the AGN, from the run's own speed measurement (its MACs)."""
    models = next(iter(results["speed"]["runtimes"].values()))
    return f"{models['ggcnn']['macs'] / models['agn']['macs']:.0f}x the AGN's multiply-adds"


def _table_i(results: dict) -> list[str]:
    """Accuracy at each Jaccard threshold: the paper's rows, then each model's over seeds, per crop."""
    cols, summary = paper.JACCARDS, results["summary"]
    lines = [
        "",
        "## Table I: accuracy (%) at each Jaccard threshold",
        "",
        "| method | source | " + " | ".join(f"J > {j:.2f}" for j in cols) + " |",
        "|" + "---|" * (len(cols) + 2),
    ]
    for method, row in paper.TABLE_I.items():
        lines.append(f"| {method} | paper | " + " | ".join(_pct(v) for v in row) + " |")
    for crop, note in (
        ("gt_centre", "crop on labels (standard, leaks position)"),
        ("image_centre", "image-centred crop"),
    ):
        for model in summary:
            s = summary[model][crop]
            lines.append(
                f"| {LABELS[model]} | measured, {note}, {s[STANDARD_KEY]['n']} seed(s) | "
                + " | ".join(_cell(s[jaccard_key(j)]) for j in cols)
                + " |"
            )
    if results.get("label_ceiling"):
        c = results["label_ceiling"]
        lines += [
            "",
            "**How high can a perfect network get here?** The test images' own target maps, decoded as if "
            "a network had predicted them (`agn_lite.evaluate.label_ceiling`), score "
            + ", ".join(f"{c[crop]:.1f}% ({crop})" for crop in c)
            + " at J > 0.25: what the map representation, the decoding and the metric allow.",
        ]
    return lines


def _claims(results: dict) -> list[str]:
    """The paper's claims, each with the kit's measurement and a verdict (none in older results)."""
    if not results.get("paper_claims"):
        return []
    return [
        "",
        "## The paper's claims, tested here (gt_centre crops)",
        "",
        "| claim | paper | measured here | verdict |",
        "|---|---|---|---|",
        *[f"| {r['claim']} | {r['paper']} | {r['kit']} | {r['verdict']} |" for r in results["paper_claims"]],
    ]


def _attention(results: dict) -> list[str]:
    """AGN against FCN over the seeds, per crop, by the kit's rule."""
    return [
        "",
        "## Does attention help here?",
        "",
        *[f"- {crop}: {results['agn_vs_fcn'][crop]}" for crop in CROPS],
        "",
        "A difference counts as beyond the spread only when every seed of one model beats every seed "
        "of the other; with a few seeds and "
        f"{results['split']['n_test']} test images, anything less is noise.",
    ]


def _gates(results: dict) -> list[str]:
    """Mean α inside the labels and elsewhere, and the two gate ablations, for every gated run."""
    lines = [
        "",
        "## What the gates attend to",
        "",
        "Mean α on the pixels inside the positive labels and elsewhere, over the test images (gt_centre "
        "crops); ratio > 1: the gate passes more where the grasps are. AGN+att is trained with the kit's "
        "attention loss (an extension, not the paper's method). *Gates α := mean*: every α replaced by "
        'its own mean over the image -- the same overall scaling with no "where" left (the fair '
        "ablation); *α := 1*: the gates switched off, which also rescales the features.",
        "",
        "| run | gate 1 inside / elsewhere (ratio) | gate 2 inside / elsewhere (ratio) | accuracy J>0.25 "
        "| gates α := mean | gates α := 1 |",
        "|---|---|---|---|---|---|",
    ]
    for name, run in results["runs"].items():
        if "alpha" not in run:
            continue
        g = [run["alpha"][f"gate{k}"] for k in (1, 2)]
        lines.append(
            f"| {name} | "
            + " | ".join(f"{x['inside']:.2f} / {x['elsewhere']:.2f} ({x['ratio']:.2f})" for x in g)
            + f" | {100 * run['accuracy']['gt_centre']['accuracy'][STANDARD_KEY]:.1f}"
            f" | {100 * run['gates_mean']['accuracy'][STANDARD_KEY]:.1f}"
            f" | {100 * run['gates_ones']['accuracy'][STANDARD_KEY]:.1f} |"
        )
    return lines


def _more_training(results: dict) -> list[str]:
    """The kit's budget study, shipped beside the weights: what longer runs than this one reached."""
    study = results.get("more_training")
    if not study:
        return []
    steps = sorted({int(k) for budgets in study.values() for k in budgets})
    lines = [
        "",
        "## What more training buys (the kit's budget study, not this run)",
        "",
        "Test accuracy (%) at J > 0.25, gt_centre, on the embedded synthetic set's 50 test images, of runs "
        "of the same recipe trained longer (`agn_lite/weights/budget_study.json`; the shipped checkpoints "
        "are seed 0 of the 5,000-step runs):",
        "",
        "| model | " + " | ".join(f"{s:,} steps" for s in steps) + " |",
        "|" + "---|" * (len(steps) + 1),
    ]
    for model, budgets in study.items():
        cells = [f"{_cell(budgets[k])}, {budgets[k]['n']} run(s)" if k in budgets else "–" for k in map(str, steps)]
        lines.append(f"| {LABELS.get(model, model)} | " + " | ".join(cells) + " |")
    return lines


def _table_ii(results: dict) -> list[str]:
    """Accuracy and speed: the paper's rows, then the benchmark of this machine."""
    speed, tspeed, summary = results["speed"], results["training_speed"], results["summary"]
    lines = [
        "",
        "## Table II: accuracy and speed",
        "",
        f"Speed measured here with `python -m agn_lite bench` on **{speed['device']}**, "
        f"run by {speed.get('runtime', 'torch')} (batch 1, 224 x 224, "
        "median): end-to-end = preprocess + forward + post-processing. The paper's fps are on its GPU. "
        "Accuracy: mean over the seeds, gt_centre.",
        "",
        "| method | source | accuracy (%) | fps | params | forward ms | post ms | end-to-end ms |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for method, (acc, fps) in paper.TABLE_II.items():
        lines.append(f"| {method} | paper | {_pct(acc)} | {fps if fps is not None else '–'} | | | | |")
    for model in ("fcn", "agn", "ggcnn"):
        s, acc = speed["models"][model], summary[model]["gt_centre"][STANDARD_KEY]["mean"]
        lines.append(
            f"| {LABELS[model]} | measured | {acc:.1f} | {1000 / s['end_to_end_ms']:.1f} | {s['params']} "
            f"| {s['forward_ms']:.2f} | {s['post_ms']:.2f} | {s['end_to_end_ms']:.2f} |"
        )
    return lines + [
        "",
        f"Training (`python -m agn_lite bench --train`, {tspeed['device']}): "
        f"{tspeed['steps_per_s']:.1f} steps/s at batch {tspeed['batch_size']}, data included.",
    ]


def _every_run(results: dict) -> list[str]:
    """One row per run: every threshold on gt_centre crops, and J > 0.25 on image-centred ones."""
    cols = paper.JACCARDS
    lines = [
        "",
        "## Every run",
        "",
        "| run | " + " | ".join(f"gt J>{j:.2f}" for j in cols) + " | image-centred J>0.25 |",
        "|" + "---|" * (len(cols) + 2),
    ]
    for name, run in results["runs"].items():
        acc = run["accuracy"]
        lines.append(
            f"| {name} | "
            + " | ".join(f"{100 * acc['gt_centre']['accuracy'][jaccard_key(j)]:.1f}" for j in cols)
            + f" | {100 * acc['image_centre']['accuracy'][STANDARD_KEY]:.1f} |"
        )
    return lines


def _figures(results: dict) -> list[str]:
    """What the figures beside the report show."""
    return [
        "",
        "## Figures",
        "",
        "- `curves.png`: training loss and validation accuracy per epoch, every run (the paper's Fig. 7)",
        "- `grasp_maps.png`: FCN vs AGN quality maps and best grasps on test images, seed 0 (Fig. 3 vs Fig. 8)",
        "- `attention.png`: α of both gates, AGN vs AGN+att, seed 0, on the absolute 0..1 scale",
        "",
    ]
