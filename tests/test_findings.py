"""The lessons' measured sentences are computed from the results they are given, verdicts by the kit's rule."""

from agn_lite.analysis.over_seeds import spread
from agn_lite.checkpoint import budget_study, pretrained_path, read_checkpoint, shipped_results
from agn_lite.lessons import findings
from agn_lite.metrics import JACCARDS

KEYS = [f"{j:.2f}" for j in JACCARDS]


def config(model, seed, epochs=60, lr=3e-3, schedule="warmup-cosine", batches=50):
    """A run's config, the settings findings reads (the default: reproduce's new recipe)."""
    recipe = dict(epochs=epochs, batches_per_epoch=batches, batch_size=8, lr=lr, schedule=schedule)
    return dict(model=model, seed=seed, split_seed=0, **recipe)


def scored(acc):
    return {"n_images": 50, "accuracy": {k: acc for k in KEYS}}


def fake_results(accuracy: dict, image: dict | None = None, ablated=(0.5, 0.3), ratio=(0.4, 0.5), **recipe):
    """A reproduce results.json: ``accuracy[model]`` one gt_centre accuracy per seed (every threshold alike)."""
    image = image or accuracy
    runs, configs = {}, {}
    for model, values in accuracy.items():
        for seed, (acc, honest) in enumerate(zip(values, image[model])):
            name = f"{model}_seed{seed}"
            configs[name] = config("agn" if model == "agn+att" else model, seed, **recipe)
            runs[name] = {"model": model, "seed": seed, "accuracy": {"gt_centre": scored(acc)}}
            runs[name]["accuracy"]["image_centre"] = scored(honest)
            if model.startswith("agn"):
                alpha = {"inside": ratio[0] * 0.5, "elsewhere": 0.5}
                runs[name]["alpha"] = {g: alpha | {"ratio": r} for g, r in zip(("gate1", "gate2"), ratio)}
                runs[name]["gates_mean"], runs[name]["gates_ones"] = scored(ablated[0]), scored(ablated[1])
    summary = {
        m: {
            c: {k: spread(100 * a for a in values) for k in KEYS}
            for c, values in (("gt_centre", v), ("image_centre", image[m]))
        }
        for m, v in accuracy.items()
    }
    return {
        "budget": {"seeds": list(range(len(accuracy["agn"]))), "select": "last"},
        "split": {"n_test": 50},
        "configs": configs,
        "runs": runs,
        "summary": summary,
        "label_ceiling": {"gt_centre": 100.0},
    }


APART = {"fcn": [0.80, 0.82, 0.84], "agn": [0.92, 0.94, 0.96], "agn+att": [0.90, 0.90, 0.92]}
OVERLAP = {"fcn": [0.86, 0.90, 0.90], "agn": [0.88, 0.90, 0.92], "agn+att": [0.88, 0.88, 0.90]}


def test_the_recipe_is_read_from_the_configs():
    text = findings.reproduce_recipe(fake_results(OVERLAP))
    assert "60 epochs × 50 = 3,000 batches of 8" in text and "lr 0.003" in text and "warmup-cosine" in text
    assert "not the paper's recipe (30 epochs × 50 = 1,500 batches" in text
    paper = findings.reproduce_recipe(fake_results(OVERLAP, epochs=30, lr=1e-3, schedule="cosine"))
    assert "1,500 batches" in paper and "the paper's recipe." in paper and "not the paper's" not in paper
    shipped = config("agn", 0, epochs=100, lr=1e-3, schedule="cosine")
    assert "5,000 batches" in findings.reproduce_recipe(fake_results(OVERLAP), shipped)
    assert "not among these runs" in findings.reproduce_recipe(fake_results(OVERLAP), shipped)
    assert "one of these runs" in findings.reproduce_recipe(fake_results(OVERLAP), config("agn", 0))
    mixed = fake_results(OVERLAP)
    mixed["configs"]["fcn_seed1"]["lr"] = 1e-3
    assert "with different recipes" in findings.reproduce_recipe(mixed)
    assert "the same 50 test images" in findings.reproduce_recipe(fake_results(OVERLAP))
    mixed["configs"]["fcn_seed1"]["split_seed"] = 1  # another test split: not the same images
    assert "the same 50 test images" not in findings.reproduce_recipe(mixed)


def test_the_agn_fcn_verdict_follows_the_rule():
    apart, overlap = findings.agn_vs_fcn(fake_results(APART)), findings.agn_vs_fcn(fake_results(OVERLAP))
    assert "10 of the 10 comparisons" in apart and "every AGN seed beats every FCN seed: evidence" in apart
    assert "92–96% against 80–84%" in apart
    assert "0 of the 10 comparisons" in overlap and "No evidence either way" in overlap
    one_win = fake_results(OVERLAP, image=APART)  # beyond the spread on the image-centred crop only
    assert "no clear evidence here that attention helps" in findings.agn_vs_fcn(one_win)
    assert "AGN better, beyond the spread" in findings.summary_03(fake_results(APART), STUDY)
    assert "within the spread" in findings.summary_03(fake_results(OVERLAP), STUDY)


def test_the_training_milestones_read_the_history():
    history = {
        "config": {"batches_per_epoch": 50},
        "epochs": [{"epoch": e, "val_accuracy": e / 10} for e in (1, 2, 3, 4)],
    }
    assert findings.training_milestones({"AGN": history}, 100) == (
        "Validation accuracy, AGN: 20% after 100 batches, 40% at its end (200)."
    )
    assert "10% after 50 batches" in findings.training_milestones({"AGN": history}, 2)  # shorter than an epoch


def test_the_seed_spread_names_the_numbers():
    text = findings.seed_spread(fake_results({**OVERLAP, "agn": [0.90, 0.92, 0.98]}))
    assert "one test image is 2 points" in text
    assert "AGN's seeds span 8 points (4 test images), 90–98%, mean 93.3%" in text


STUDY = {
    "runs": [
        {"model": m, "seed": s, "steps": n, "accuracy": a}
        for m, n, accs in [
            ("agn", 1500, (90, 90, 92)),
            ("agn", 3000, (94, 96, 98)),
            ("fcn", 1500, (86, 90, 90)),
            ("fcn", 3000, (92, 94, 96)),
        ]
        for s, a in enumerate(accs)
    ]
}


def test_the_budget_findings_follow_the_study():
    text = findings.budget_findings(STUDY, fake_results(OVERLAP), {"agn": config("agn", 0, epochs=30, lr=1e-3)})
    assert "1,500 → 3,000: +5.3 points on average, beyond the spread" in text  # AGN: 94-98 above 90-92
    assert "AGN vs FCN at 3,000 batches: within the spread" in text
    assert "The shipped AGN (seed 0, 1,500 batches) is one of these runs" in text
    assert "96.0% at 3,000 batches, is 4.0 points below a perfect network" in text
    # reproduce's own recipe beside the study's runs of the same length (3,000 batches)
    assert "gives the AGN 90.0 ± 2.0% (88–92), the study's 96.0 ± 2.0% (94–98): the study's better" in text
    slower = {"runs": [dict(r, accuracy=r["accuracy"] - 6 * (r["steps"] == 3000)) for r in STUDY["runs"]]}
    assert "1,500 → 3,000: -0.7 points on average, within the spread" in findings.budget_findings(slower)


def test_the_alpha_and_ablation_findings_follow_the_runs():
    below = findings.alpha_findings(fake_results(OVERLAP, ratio=(0.4, 0.5)))
    assert "ratio 0.40, below 1 on every seed" in below
    assert "above 1 on every seed" in findings.alpha_findings(fake_results(OVERLAP, ratio=(9.0, 11.0)))
    costly = findings.ablation_findings(fake_results(OVERLAP, ablated=(0.5, 0.3)))
    assert "88 → 50 → 30, 90 → 50 → 30, 92 → 50 → 30%" in costly
    assert "α := mean costs accuracy beyond the spread (50.0 ± 0.0% (50–50))" in costly
    harmless = findings.ablation_findings(fake_results(OVERLAP, ablated=(0.9, 0.9)))
    assert "α := mean changes it within the spread" in harmless
    assert "AGN 93.3" not in harmless and "AGN 90.0 ± 2.0% (88–92), within the spread" in harmless
    assert "AGN 94.0 ± 2.0% (92–96), AGN better, beyond the spread" in findings.ablation_findings(fake_results(APART))


def test_the_crop_leak_and_the_ggcnn_budget():
    leak = findings.crop_leak(fake_results(APART, image=OVERLAP))
    assert "AGN (3 seeds, J > 0.25): 94.0 ± 2.0% (92–96) with the crop on the labels" in leak
    assert "flattered by +4, +4, +4 points seed by seed (positive on every seed)" in leak
    fcn, agn = leak.splitlines()
    assert agn.endswith("within the spread.") and fcn.endswith("the image-centred crop better, beyond the spread.")
    results = fake_results(OVERLAP)
    results["configs"]["ggcnn_seed0"] = config("ggcnn", 0, batches=10)
    text = findings.ggcnn_budget(config("ggcnn", 0, batches=10), results, config("agn", 0, epochs=100))
    assert (
        "the GG-CNN that `reproduce` trained" in text and "1/5 of the batches" in text and "12% of the shipped" in text
    )
    assert "not trained with the recipe" in findings.ggcnn_budget(
        config("ggcnn", 0, epochs=30, batches=10), results, config("agn", 0)
    )
    assert findings.budget_label("GG-CNN", config("ggcnn", 0, batches=10)) == "GG-CNN (600 batches)"


def test_the_shipped_files_read():
    """Every sentence builds from the shipped results, whatever their numbers."""
    results, study = shipped_results(), budget_study()
    shipped = {m: read_checkpoint(pretrained_path(m))["config"] for m in ("agn", "fcn", "ggcnn")}
    texts = [
        findings.reproduce_recipe(results, shipped["agn"]),
        findings.seed_spread(results),
        findings.agn_vs_fcn(results),
        findings.budget_findings(study, results, {m: shipped[m] for m in ("agn", "fcn")}),
        findings.summary_03(results, study),
        findings.alpha_findings(results),
        findings.ablation_findings(results),
        findings.ggcnn_budget(shipped["ggcnn"], results, shipped["agn"]),
        findings.crop_leak(results),
    ]
    assert all(texts) and not any("nan" in t for t in texts)
