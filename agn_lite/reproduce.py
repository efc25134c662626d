"""``python -m agn_lite reproduce``: the main job -- the paper's two tables, measured here.

Generates the synthetic set if needed, trains FCN and AGN under the same budget (same
data, splits, epochs, batches, augmentation, seed) and GG-CNN on the same protocol with
fewer batches (see ``BUDGETS``), evaluates each on the held-out
test split under both crop protocols, benchmarks their speed, and writes
``report.md`` with the paper's numbers beside ours, plus the training curves and
grasp-map figures. A run folder that already holds a finished model is reused, and
an interrupted one resumes, so no work is lost.
"""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # the report is written to files, with or without a display

import matplotlib.pyplot as plt  # noqa: E402
import torch  # noqa: E402

from . import paper  # noqa: E402
from .bench import benchmark  # noqa: E402
from .checkpoint import load_model, read_checkpoint  # noqa: E402
from .data import GraspDataset  # noqa: E402
from .evaluate import evaluate_model  # noqa: E402
from .grasp import GraspRectangle  # noqa: E402
from .inference import predict_maps  # noqa: E402
from .plotting import overlay_attention, plot_comparison, plot_history, to_display  # noqa: E402
from .train import TrainConfig, make_splits, train  # noqa: E402

MODELS = ("fcn", "agn", "ggcnn")
# FCN and AGN get the same budget. GG-CNN costs ~12x more per training step on a CPU
# (full-resolution 32-channel transposed convolutions), so within the 15-minute job it
# gets fewer batches per epoch; the report says so. Quick mode is a ~2-minute smoke test.
BUDGETS = {
    "full": dict(epochs=30, batches_per_epoch=50, ggcnn_batches_per_epoch=10, bench_runs=200),
    "quick": dict(epochs=3, batches_per_epoch=5, ggcnn_batches_per_epoch=2, bench_runs=30, max_images=60),
}


def _train_or_reuse(config: TrainConfig, run_dir: Path, device: str) -> dict:
    last = run_dir / "last.pt"
    if last.is_file():
        payload = read_checkpoint(last)
        same = all(payload["config"].get(k) == v for k, v in vars(config).items() if k != "extra")
        if same and payload["epoch"] >= config.epochs:
            print(f"{config.model}: reusing the finished run in {run_dir}")
            return json.loads(payload["history"])
        if same:
            print(f"{config.model}: resuming {run_dir} from epoch {payload['epoch']}")
            return train(config, run_dir, device=device, resume=True)
    print(f"training {config.model} ({config.epochs} epochs x {config.batches_per_epoch} batches)")
    return train(config, run_dir, device=device)


def _pct(x) -> str:
    return "–" if x is None else f"{x:.1f}"


def reproduce(data=None, quick: bool = False, out_dir="runs/reproduce", device: str = "auto") -> Path:
    """Run the whole comparison and write ``out_dir/report.md``; return its path."""
    from .synthetic import ensure_dataset

    out_dir = Path(out_dir)
    data_dir = str(data or ensure_dataset())
    budget = BUDGETS["quick" if quick else "full"]
    histories, results, models = {}, {}, {}
    common = {k: v for k, v in budget.items() if k not in ("ggcnn_batches_per_epoch", "bench_runs")}
    for name in MODELS:
        config = TrainConfig(data=data_dir, model=name, **common)
        if name == "ggcnn":
            config.batches_per_epoch = budget["ggcnn_batches_per_epoch"]
        histories[name] = _train_or_reuse(config, out_dir / name, device)
        models[name], _ = load_model(out_dir / name / "best.pt")
        test = make_splits(config)[2]
        results[name] = {crop: evaluate_model(models[name], GraspDataset(test, crop=crop))
                         for crop in ("gt_centre", "image_centre")}
    speed = benchmark(device=device, runs=budget["bench_runs"], warmup=max(1, budget["bench_runs"] // 10))
    _figures(out_dir, histories, models, make_splits(TrainConfig(data=data_dir, **common))[2])
    report = out_dir / "report.md"
    report.write_text(_report(data_dir, quick, budget, histories, results, speed, histories["agn"]["config"]))
    (out_dir / "results.json").write_text(json.dumps(
        {"data": data_dir, "quick": quick, "budget": budget, "speed": speed,
         "accuracy": {m: {c: {k: v for k, v in r.items() if k != "images"} for c, r in rs.items()}
                      for m, rs in results.items()}}, indent=2))
    return report


def _figures(out_dir: Path, histories, models, test_samples):
    plot_history({n.upper(): h for n, h in histories.items()})
    plt.gcf().savefig(out_dir / "curves.png", dpi=110, bbox_inches="tight")
    plt.close("all")
    dataset = GraspDataset(test_samples[:3])
    items = [dataset[i] for i in range(len(dataset))]
    inputs = torch.stack([x for x, _, _ in items])
    images = [to_display(x.numpy()) for x in inputs]
    truths = [[GraspRectangle(c) for c in corners.numpy()] for _, _, corners in items]
    plot_comparison(images, truths, {n.upper(): predict_maps(models[n], inputs) for n in ("fcn", "agn")})
    plt.gcf().savefig(out_dir / "grasp_maps.png", dpi=90, bbox_inches="tight")
    plt.close("all")
    with torch.inference_mode():
        _, alphas = models["agn"](inputs, return_attention=True)
    fig, axes = plt.subplots(len(images), len(alphas), figsize=(3 * len(alphas), 3 * len(images)), squeeze=False)
    for row, image in enumerate(images):
        for col, alpha in enumerate(alphas):
            overlay_attention(axes[row][col], image, alpha[row, 0].numpy(), title=f"gate {col + 1} attention")
    fig.savefig(out_dir / "attention.png", dpi=90, bbox_inches="tight")
    plt.close("all")


def _report(data_dir, quick, budget, histories, results, speed, config) -> str:
    cols = paper.JACCARD_COLUMNS
    head = "| method | source | " + " | ".join(f"J > {j:.2f}" for j in cols) + " |"
    rule = "|" + "---|" * (len(cols) + 2)
    lines = [
        "# AGN-lite reproduction report", "",
        f"Data: `{data_dir}`. {config['split_description']} split: "
        f"{histories['agn']['n_train']} training, {histories['agn']['n_val']} validation (model selection), "
        f"{histories['agn']['n_test']} test images (reported below, never used for selection).",
        f"Budget: {budget['epochs']} epochs x {budget['batches_per_epoch']} batches of 8 augmented 224 x 224 crops "
        f"for FCN and AGN alike; **GG-CNN only {budget['ggcnn_batches_per_epoch']} batches per epoch** (it is ~12x "
        "slower per step on a CPU), so its numbers are a lower bound. Adam lr 0.001 with cosine decay, "
        f"positive-pixel loss weight 10, seed 0.{' **QUICK MODE: a smoke test, not a result.**' if quick else ''}",
        "Rectangle metric: top-1 grasp, angle within 30 deg and IoU strictly above the threshold.",
        "", "**Paper** rows are copied from the paper (Cornell, image-wise). **Measured** rows were measured "
        "here by this run on the data above; they are not comparable to the paper's dataset.", "",
        "## Table I: accuracy (%) at each Jaccard threshold", "", head, rule,
    ]
    for method, row in paper.TABLE_I.items():
        lines.append(f"| {method} | paper | " + " | ".join(_pct(v) for v in row) + " |")
    for crop, note in (("gt_centre", "crop on labels (standard, leaks position)"), ("image_centre", "image-centred crop")):
        for name in MODELS:
            acc = results[name][crop]["accuracy"]
            lines.append(f"| {name.upper()} | measured, {note} | "
                         + " | ".join(_pct(100 * acc[f"{j:.2f}"]) for j in cols) + " |")
    lines += ["", "## Table II: accuracy and speed", "",
              f"Speed measured here with `python -m agn_lite bench` on **{speed['device']}** (batch 1, 224 x 224, "
              "median): end-to-end = preprocess + forward + post-processing. The paper's fps are on its GPU.", "",
              "| method | source | accuracy (%) | fps | params | forward ms | post ms | end-to-end ms |",
              "|---|---|---|---|---|---|---|---|"]
    for method, (acc, fps) in paper.TABLE_II.items():
        lines.append(f"| {method} | paper | {_pct(acc)} | {fps if fps is not None else '–'} | | | | |")
    for name in MODELS:
        s, acc = speed["models"][name], results[name]["gt_centre"]["accuracy"]["0.25"]
        lines.append(f"| {name.upper()} | measured | {100 * acc:.1f} | {1000 / s['end_to_end_ms']:.1f} | {s['params']} "
                     f"| {s['forward_ms']:.2f} | {s['post_ms']:.2f} | {s['end_to_end_ms']:.2f} |")
    lines += ["", "## Does attention help here?", ""]
    for crop in ("gt_centre", "image_centre"):
        agn, fcn = results["agn"][crop]["accuracy"], results["fcn"][crop]["accuracy"]
        verdict = ", ".join(f"J {j}: AGN {100 * agn[j]:.1f} vs FCN {100 * fcn[j]:.1f} "
                            f"({'better' if agn[j] > fcn[j] else 'equal' if agn[j] == fcn[j] else 'worse'})"
                            for j in agn)
        wins = all(agn[j] > fcn[j] for j in agn)
        lines.append(f"- {crop}: {'AGN beats FCN at every threshold' if wins else 'AGN does NOT beat FCN at every threshold'}"
                     f" — {verdict}.")
    lines += ["", f"With {histories['agn']['n_test']} test images one image is "
              f"{100 / max(histories['agn']['n_test'], 1):.1f} percentage points: small differences are noise.",
              "", "## Figures", "", "- `curves.png`: training loss and validation accuracy per epoch (the paper's Fig. 7)",
              "- `grasp_maps.png`: FCN vs AGN quality maps and best grasps on test images (Fig. 3 vs Fig. 8)",
              "- `attention.png`: AGN's attention coefficients per gate", ""]
    return "\n".join(lines)
