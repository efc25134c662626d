"""What the shipped measurements say, as sentences computed from them at run time (notebooks 03-05).

The lessons type no measured number into their text: each function here reads a
``reproduce`` results.json (:func:`agn_lite.checkpoint.shipped_results`), the budget study
(:func:`agn_lite.checkpoint.budget_study`) or a checkpoint's config, and returns the
sentences (Markdown) that a notebook displays where it discusses them. Rerun the
measurements and the text follows. Every comparison is the kit's evidence rule,
:func:`agn_lite.analysis.over_seeds.beyond_spread`: a gap counts only when every run of
one side beats every run of the other.

* :func:`recipe` -- a run's training recipe in words (notebooks 03, 05);
* :func:`training_milestones`, :func:`reproduce_recipe`, :func:`seed_spread`, :func:`agn_vs_fcn`,
  :func:`budget_findings`, :func:`summary_03` -- notebook 03's sections 3, 6 and 7 and its summary;
* :func:`alpha_findings`, :func:`ablation_findings` -- notebook 04's sections 4 and 5;
* :func:`ggcnn_budget`, :func:`crop_leak` -- notebook 05's sections 3 and 5.
"""

from __future__ import annotations

import dataclasses

from ..analysis.over_seeds import RUN_LABELS, beyond_spread, by_budget, per_seed, runs_of, spread
from ..metrics import STANDARD_KEY
from ..paper import TABLE_I

#: The settings that make a training recipe (with the model and seed they make a run).
RECIPE_KEYS = ("epochs", "batches_per_epoch", "batch_size", "lr", "schedule")


def steps(config: dict) -> int:
    """The batches a run trained: epochs × batches per epoch."""
    return config["epochs"] * config["batches_per_epoch"]


def recipe(config: dict) -> str:
    """A run's recipe in words, from its config: epochs × batches = steps, batch size, learning rate, schedule."""
    return (
        f"{config['epochs']} epochs × {config['batches_per_epoch']} = {steps(config):,} batches of "
        f"{config['batch_size']}, Adam at lr {config['lr']:g} with the {config['schedule']} schedule"
    )


def paper_recipe() -> dict:
    """The paper's recipe: ``train``'s defaults (:class:`agn_lite.training.train.TrainConfig`)."""
    from ..training.train import TrainConfig  # here, not at the top: training loads torch

    return dataclasses.asdict(TrainConfig(data=""))


def same_recipe(a: dict, b: dict) -> bool:
    """Whether two configs train the same recipe (:data:`RECIPE_KEYS`)."""
    return all(a.get(k) == b.get(k) for k in RECIPE_KEYS)


def _percent(s: dict) -> str:
    """A :func:`~agn_lite.analysis.over_seeds.spread` in %: mean ± sd (min–max), or the one value."""
    if s["sd"] is None:
        return f"{s['mean']:.1f}%"
    return f"{s['mean']:.1f} ± {s['sd']:.1f}% ({s['min']:.0f}–{s['max']:.0f})"


def _n_test(results: dict) -> int:
    return results["split"]["n_test"]


def _configs(results: dict, model: str) -> list[dict]:
    """The configs of one model's runs in a ``reproduce`` results.json."""
    return runs_of(results["configs"], model)


def _points(value: float, per_image: float) -> str:
    """A difference in points, and in test images when it is a whole number of them."""
    images = round(value / per_image, 6)
    if not images.is_integer():
        return f"{value:.1f} points"
    return f"{value:.0f} points ({images:.0f} test image{'' if images == 1 else 's'})"


def _range(s: dict, digits: int = 0) -> str:
    """A spread's min–max, or its one value when both read the same at ``digits`` decimals."""
    low, high = f"{s['min']:.{digits}f}", f"{s['max']:.{digits}f}"
    return low if low == high else f"{low}–{high}"


def _listed(names) -> str:
    """``["a", "b", "c"]`` as "a, b and c"."""
    names = list(names)
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]


def training_milestones(histories: dict, batches: int) -> str:
    """Each run's validation accuracy after about ``batches`` batches and at its end, from its training history.

    ``histories`` maps a label to :func:`agn_lite.checkpoint.load_history`'s dict. The epoch
    read is the last one that ends within ``batches`` (the first epoch when none does).
    Notebook 03: where the shipped runs stood at the length of the reader's own short runs.
    """
    parts = []
    for label, history in histories.items():
        per_epoch = history["config"]["batches_per_epoch"]
        epochs = history["epochs"]
        early = max(
            (e for e in epochs if e["epoch"] * per_epoch <= batches), key=lambda e: e["epoch"], default=epochs[0]
        )
        last = epochs[-1]
        parts.append(
            f"{label}: {100 * early['val_accuracy']:.0f}% after {early['epoch'] * per_epoch:,} batches, "
            f"{100 * last['val_accuracy']:.0f}% at its end ({last['epoch'] * per_epoch:,})"
        )
    return "Validation accuracy, " + "; ".join(parts) + "."


def reproduce_recipe(results: dict, shipped: dict | None = None) -> str:
    """How ``reproduce`` trained its runs (notebook 03, section 6), and how that compares with the paper's recipe.

    ``shipped`` (optional) is a shipped checkpoint's config: the sentence then says how it
    trained and whether it is one of these runs.
    """
    models = [m for m in RUN_LABELS if _configs(results, m)]
    recipes = {m: recipe(_configs(results, m)[0]) for m in models}
    seeds = _listed(str(s) for s in results["budget"]["seeds"])
    main = [m for m in models if m != "ggcnn"]
    config = _configs(results, main[0])[0]
    paper = paper_recipe()
    if all(same_recipe(c, config) for m in main for c in _configs(results, m)):
        how = f"each {recipes[main[0]]}"
    else:  # reproduce gives them one recipe; say so when a results.json does not
        how = "with different recipes (" + "; ".join(f"{RUN_LABELS[m]}: {recipes[m]}" for m in main) + ")"
    sentences = [
        f"`reproduce` trained the {_listed(RUN_LABELS[m] for m in main)} with seeds {seeds}, {how}, "
        f"keeping the {results['budget']['select']} epoch; "
        + ("the paper's recipe." if same_recipe(config, paper) else f"not the paper's recipe ({recipe(paper)}).")
    ]
    if "ggcnn" in models:
        sentences.append(f"Its GG-CNN: {recipes['ggcnn']}.")
    if len({c.get("split_seed") for c in results["configs"].values()}) == 1:
        sentences.append(f"Every run was scored on the same {_n_test(results)} test images.")
    if shipped is not None:
        among = any(
            same_recipe(shipped, c) and c["seed"] == shipped["seed"] for c in _configs(results, shipped["model"])
        )
        sentences.append(
            f"The shipped {RUN_LABELS.get(shipped['model'], shipped['model'])} checkpoint trained "
            f"{recipe(shipped)} (seed {shipped['seed']}): "
            + ("one of these runs." if among else "it is not among these runs.")
        )
    return " ".join(sentences)


def seed_spread(results: dict, models=("fcn", "agn", "agn+att"), jaccard: str = STANDARD_KEY) -> str:
    """How far each model's seeds lie apart (notebook 03's seeds figure), in points and test images."""
    per_image = 100 / _n_test(results)
    accuracies = per_seed(results, models, jaccard=jaccard)
    spreads = {label: spread(by_seed.values()) for label, by_seed in accuracies.items()}
    parts = [
        f"{label}'s seeds span {_points(s['max'] - s['min'], per_image)}, {s['min']:.0f}–{s['max']:.0f}%, "
        f"mean {s['mean']:.1f}%"
        for label, s in spreads.items()
    ]
    means = [s["mean"] for s in spreads.values()]
    return (
        f"At J > {jaccard}, one test image is {per_image:g} points. "
        + "; ".join(parts)
        + f". The highest and the lowest mean lie {max(means) - min(means):.1f} points apart."
    )


def _verdict(a: dict, b: dict, name_a: str, name_b: str) -> str:
    return {1: f"{name_a} better, beyond the spread", -1: f"{name_b} better, beyond the spread"}.get(
        beyond_spread(a, b), "within the spread"
    )


def agn_vs_fcn(results: dict, headline: str = STANDARD_KEY) -> str:
    """Where the AGN and the FCN differ beyond the spread, over both crops and every threshold (notebook 03).

    Ends with what that is evidence of: a win at the headline threshold on the standard crop
    is evidence; a win elsewhere among many comparisons is weak, since one can come by chance.
    """
    summary = results["summary"]
    wins, total = [], 0
    for crop, agn in summary["agn"].items():
        fcn = summary["fcn"][crop]
        for j in agn:
            total += 1
            side = beyond_spread(agn[j], fcn[j])
            if side:
                wins.append((crop, j, side, agn[j], fcn[j]))
    n = min(s["n"] for s in summary["agn"]["gt_centre"].values())
    headline_side = beyond_spread(summary["agn"]["gt_centre"][headline], summary["fcn"]["gt_centre"][headline])
    found = [
        f"{'the AGN' if side > 0 else 'the FCN'} at J > {j} on the {crop} crop "
        f"({a['min']:.0f}–{a['max']:.0f}% against {f['min']:.0f}–{f['max']:.0f}%)"
        for crop, j, side, a, f in wins
    ]
    text = f"Over {n} seeds each, {len(wins)} of the {total} comparisons (thresholds × crops) are beyond the spread"
    text += (": " + "; ".join(found) + ". ") if found else ". "
    if headline_side > 0:
        return text + f"At the headline J > {headline} (gt_centre) every AGN seed beats every FCN seed: evidence."
    if headline_side < 0:
        return text + f"At the headline J > {headline} (gt_centre) every FCN seed beats every AGN seed."
    if wins:
        return text + (
            f"At the headline J > {headline} (gt_centre) they are within the spread: **no clear evidence here "
            f"that attention helps**; one win among {total} comparisons over {n} seeds can come by chance."
        )
    return text + "**No evidence either way.**"


def budget_findings(study: dict, results: dict | None = None, shipped: dict | None = None) -> str:
    """What each step of training bought in the budget study, and whether it is beyond the spread (notebook 03).

    With ``results`` (a ``reproduce`` results.json) it also sets the label ceiling, the
    paper's value and ``reproduce``'s own recipe beside the study's runs of the same length;
    ``shipped`` is ``{model: config}`` of the shipped checkpoints, to say which runs they are.
    """
    budgets = by_budget(study)
    lines = []
    for model, by_steps in budgets.items():
        label = RUN_LABELS.get(model, model)
        points = list(by_steps.items())
        parts = [f"{steps_:,} batches {_percent(s)}, {s['n']} run(s)" for steps_, s in points]
        lines.append(f"* {label}: " + "; ".join(parts) + ".")
        for (a_steps, a), (b_steps, b) in zip(points, points[1:]):
            gain = b["mean"] - a["mean"]
            verdict = {1: "beyond the spread", -1: "a loss beyond the spread"}.get(
                beyond_spread(b, a), "within the spread"
            )
            lines.append(f"  * {a_steps:,} → {b_steps:,}: {gain:+.1f} points on average, {verdict}.")
    if "agn" in budgets and "fcn" in budgets:
        both = [
            s for s in budgets["agn"] if s in budgets["fcn"] and min(budgets[m][s]["n"] for m in ("agn", "fcn")) > 1
        ]
        for s in both:
            verdict = _verdict(budgets["agn"][s], budgets["fcn"][s], "AGN", "FCN")
            lines.append(f"* AGN vs FCN at {s:,} batches: {verdict}.")
    if shipped:
        for model, config in shipped.items():
            found = [
                r
                for r in study["runs"]
                if r["model"] == model and r["seed"] == config["seed"] and r["steps"] == steps(config)
            ]
            where = "one of these runs" if found else "not among these runs"
            label = RUN_LABELS.get(model, model)
            lines.append(f"* The shipped {label} (seed {config['seed']}, {steps(config):,} batches) is {where}.")
    if results is not None:
        lines += _budget_context(budgets, results)
    return "\n".join(lines)


def _budget_context(budgets: dict, results: dict) -> list[str]:
    """The study's best mean against the label ceiling and the paper; ``reproduce``'s recipe at the same length."""
    lines = []
    if "agn" in budgets:
        best_steps, best = max(budgets["agn"].items(), key=lambda item: item[1]["mean"])
        paper = TABLE_I["AGN (paper)"][0]
        ceiling = results["label_ceiling"]["gt_centre"]
        side = "below" if best["mean"] < paper else "above"
        lines.append(
            f"* The AGN's best mean, {best['mean']:.1f}% at {best_steps:,} batches, is "
            f"{ceiling - best['mean']:.1f} points below a perfect network on these labels ({ceiling:g}%) and "
            f"{abs(paper - best['mean']):.1f} points {side} the paper's {paper}% (real Cornell, another task)."
        )
    for model in ("agn", "fcn"):
        configs = _configs(results, model)
        ran = steps(configs[0]) if configs else None
        if ran in budgets.get(model, {}) and not same_recipe(configs[0], paper_recipe()):
            mine, theirs = results["summary"][model]["gt_centre"][STANDARD_KEY], budgets[model][ran]
            verdict = _verdict(mine, theirs, "reproduce's recipe", "the study's")
            lines.append(
                f"* At {ran:,} batches `reproduce`'s recipe ({recipe(configs[0])}) gives the "
                f"{RUN_LABELS[model]} {_percent(mine)}, the study's {_percent(theirs)}: {verdict}."
            )
    return lines


def summary_03(results: dict, study: dict) -> str:
    """Notebook 03's measured summary bullets (Markdown): the seeds' spread, the AGN–FCN verdict, the budget."""
    per_image = 100 / _n_test(results)
    seeds = per_seed(results, ("fcn", "agn", "agn+att"))
    moved = max(max(v.values()) - min(v.values()) for v in seeds.values())
    summary = results["summary"]
    headline = _verdict(
        summary["agn"]["gt_centre"][STANDARD_KEY], summary["fcn"]["gt_centre"][STANDARD_KEY], "AGN", "FCN"
    )
    lines = [
        f"* With {_n_test(results)} test images one image is {per_image:g} points; the same recipe moved a "
        f"model by up to {_points(moved, per_image)} between seeds here (section 6).",
        f"* AGN vs FCN over {len(seeds['AGN'])} seeds at the headline J > {STANDARD_KEY}: {headline} (section 6).",
    ]
    for model, by_steps in by_budget(study).items():
        (first, a), (last, b) = next(iter(by_steps.items())), list(by_steps.items())[-1]
        verdict = {1: "beyond the spread"}.get(beyond_spread(b, a), "not beyond the spread")
        lines.append(
            f"* {RUN_LABELS.get(model, model)} from {first:,} to {last:,} batches: "
            f"{a['mean']:.1f} → {b['mean']:.1f}% on average, {verdict} (section 7)."
        )
    return "\n".join(lines)


def _gated(results: dict) -> dict:
    """``{label: [run, ...]}`` of the runs with gates (those that measured alpha), in order of their names."""
    runs = {}
    for name, run in results["runs"].items():
        if "alpha" in run:
            label = RUN_LABELS.get(name.rsplit("_seed", 1)[0], name)
            runs.setdefault(label, []).append(run)
    return runs


def _side_of_one(values) -> str:
    if all(v < 1 for v in values):
        return "below 1 on every seed"
    if all(v > 1 for v in values):
        return "above 1 on every seed"
    return "on both sides of 1"


def alpha_findings(results: dict) -> str:
    """Mean alpha on the labels against elsewhere, per gated model, gate and seed of ``reproduce`` (notebook 04)."""
    lines = []
    for label, runs in _gated(results).items():
        parts = []
        for gate in ("gate1", "gate2"):
            alpha = [r["alpha"][gate] for r in runs]
            inside, elsewhere, ratio = (spread(a[k] for a in alpha) for k in ("inside", "elsewhere", "ratio"))
            parts.append(
                f"{gate.replace('gate', 'gate ')}: mean α {_range(inside, 2)} on the labels vs "
                f"{_range(elsewhere, 2)} elsewhere, ratio {_range(ratio, 2)}, "
                f"{_side_of_one(a['ratio'] for a in alpha)}"
            )
        lines.append(f"* {label} ({len(runs)} seeds): " + "; ".join(parts) + ".")
    return "\n".join(lines)


def ablation_findings(results: dict, jaccard: str = STANDARD_KEY) -> str:
    """What the gate ablations cost each gated model over the seeds of ``reproduce``, and the models against the FCN.

    Per model: its accuracy as trained, with alpha := its mean and alpha := 1, seed by seed,
    and whether each ablation costs beyond the spread (notebook 04, section 5).
    """
    lines = []
    for label, runs in _gated(results).items():
        settings = {
            "as trained": [100 * r["accuracy"]["gt_centre"]["accuracy"][jaccard] for r in runs],
            "α := mean": [100 * r["gates_mean"]["accuracy"][jaccard] for r in runs],
            "α := 1": [100 * r["gates_ones"]["accuracy"][jaccard] for r in runs],
        }
        trained = spread(settings["as trained"])
        per_seed_text = ", ".join(" → ".join(f"{v:.0f}" for v in values) for values in zip(*settings.values()))
        costs = []
        for name in ("α := mean", "α := 1"):
            cost = {1: "costs accuracy beyond the spread", -1: "gains beyond the spread"}.get(
                beyond_spread(trained, spread(settings[name])), "changes it within the spread"
            )
            costs.append(f"{name} {cost} ({_percent(spread(settings[name]))})")
        lines.append(
            f"* {label}, as trained → α := mean → α := 1, seed by seed: {per_seed_text}%. "
            f"As trained {_percent(trained)}; " + "; ".join(costs) + "."
        )
    summary = results["summary"]
    fcn = summary["fcn"]["gt_centre"][jaccard]
    config = _configs(results, "agn")[0]
    versus = []
    for m in ("agn", "agn+att"):
        if m in summary:
            s = summary[m]["gt_centre"][jaccard]
            versus.append(f"{RUN_LABELS[m]} {_percent(s)}, {_verdict(s, fcn, RUN_LABELS[m], 'FCN')}")
    lines.append(
        f"* Against the FCN, {_percent(fcn)} over the same seeds ({steps(config):,} batches, J > {jaccard}): "
        + "; ".join(versus)
        + "."
    )
    return "\n".join(lines)


def budget_label(name: str, config: dict) -> str:
    """A model's label with the batches it trained, e.g. ``"GG-CNN (300 batches)"`` (notebook 05's tables)."""
    return f"{name} ({steps(config):,} batches)"


def _share(part: int, whole: int) -> str:
    """``part`` as a share of ``whole``: "1/5" when it divides evenly, else a percentage."""
    ratio = whole / part
    return f"1/{ratio:g}" if ratio.is_integer() else f"{100 * part / whole:.0f}%"


def ggcnn_budget(ggcnn: dict, results: dict, shipped: dict) -> str:
    """How the shipped GG-CNN trained, against ``reproduce``'s AGN and the shipped AGN (notebook 05, section 3).

    ``ggcnn`` and ``shipped`` are checkpoint configs (the GG-CNN's and the AGN's it is compared with).
    """
    reproduced = _configs(results, "ggcnn")
    agn = _configs(results, "agn")[0]
    origin = (
        "the GG-CNN that `reproduce` trained"
        if any(same_recipe(ggcnn, c) and c["seed"] == ggcnn["seed"] for c in reproduced)
        else "a GG-CNN not trained with the recipe of the `reproduce` results shipped beside it"
    )
    return (
        f"The shipped GG-CNN is {origin}: {recipe(ggcnn)}, seed {ggcnn['seed']}. That is "
        f"{_share(steps(ggcnn), steps(agn))} of the batches of `reproduce`'s FCN and AGN ({steps(agn):,}) and "
        f"{_share(steps(ggcnn), steps(shipped))} of the shipped AGN's ({steps(shipped):,})."
    )


def crop_leak(results: dict, models=("fcn", "agn"), jaccard: str = STANDARD_KEY) -> str:
    """How much the label-centred crop flatters each model over the seeds of ``reproduce`` (notebook 05, section 5)."""
    lines = []
    for model in models:
        runs = sorted(runs_of(results["runs"], model), key=lambda r: r["seed"])
        gt, honest = (
            [100 * r["accuracy"][crop]["accuracy"][jaccard] for r in runs] for crop in ("gt_centre", "image_centre")
        )
        gaps = [a - b for a, b in zip(gt, honest)]
        flattered = ", ".join(f"{g:+.0f}" for g in gaps)
        verdict = _verdict(spread(gt), spread(honest), "the label-centred crop", "the image-centred crop")
        every = " (positive on every seed)" if all(g > 0 for g in gaps) else ""
        lines.append(
            f"* {RUN_LABELS[model]} ({len(runs)} seeds, J > {jaccard}): {_percent(spread(gt))} with the crop on "
            f"the labels, {_percent(spread(honest))} on the image centre; flattered by {flattered} points seed by "
            f"seed{every}: {verdict}."
        )
    return "\n".join(lines)
