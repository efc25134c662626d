"""``python -m agn_lite reproduce``: the main job -- the paper's two tables, measured here, over seeds.

Generates the synthetic set if needed, then trains on the same data, splits and budget:

* **FCN** and **AGN** -- the paper's comparison -- each with seeds 0, 1 and 2 (the seed
  sets initialisation, augmentation and batch order; every run is scored on the same
  held-out test images);
* **AGN+att** -- the AGN trained with the kit's attention loss (``--attention-loss``,
  an extension, not the paper's method), same seeds;
* **GG-CNN**, one seed, with fewer batches per epoch (``BUDGETS``): it costs many times more
  per step on a CPU (its multiply-adds against the AGN's: ``bench``), so its row is a lower
  bound, and the report says so.

On a CPU the runs go in parallel, one process per core with one thread each (measured
here: two single-thread processes do more work than one process with two threads, and
do not collapse when the machine is busy); on a GPU one after another. Each model is
evaluated on the test split under both crop protocols; the report gives, per model, the
mean, standard deviation and range over the seeds, says in words whether AGN vs FCN is
beyond that spread, measures what the gates attend to (α inside the labels vs
elsewhere), runs the fair gates-off ablation, times inference and training and, on the
measures what a perfect network would score on the test labels
(:func:`~agn_lite.evaluate.label_ceiling`). Every number of the report is also in
``results.json``. A run folder that holds a finished
run is reused and an interrupted one resumes, so no work is lost.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import dataclasses
import json
import multiprocessing
import multiprocessing.managers
import os
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from tqdm.auto import tqdm

from ..analysis.alpha import alpha_statistics
from ..analysis.claims import paper_claims
from ..analysis.over_seeds import RUN_LABELS, by_budget, compare_runs, runs_of, summarise_runs
from ..checkpoint import atomic_write, budget_study, load_model, read_checkpoint, write_json
from ..data import CROPS, GraspDataset
from ..errors import InputError
from ..evaluate import evaluate_model, label_ceiling
from ..lessons.examples import collect
from ..lessons.figures import draw_attention_grid, plot_comparison, plot_history
from ..models import switch_gates
from ..synthetic import ensure_dataset
from ..training.device import resolve_device, use_threads
from ..training.runs import changed_settings
from ..training.train import RESUME_KEYS, TrainConfig, as_trained, train
from ..workers import exit_with_parent, job, start_worker
from .bench import benchmark, training_speed
from .report import LABELS, markdown_report

#: The models compared: name -> the settings that differ from ``TrainConfig``'s defaults.
MODELS = {
    "fcn": dict(model="fcn"),
    "agn": dict(model="agn"),
    "agn+att": dict(model="agn", attention_loss=0.5),
    "ggcnn": dict(model="ggcnn"),
}
# The recipe of every run: twice the paper's steps, at three times its learning rate reached by a
# warm-up (Adam's moment estimates settle first). Why, over three seeds: the model card's "The main job's recipe".
RECIPE = dict(epochs=60, lr=3e-3, schedule="warmup-cosine")
# Full: every model with RECIPE. Quick: a smoke test of a few steps, not a result.
BUDGETS = {
    "full": RECIPE
    | dict(
        select="last",  # best.pt = the end of the schedule (see training/train.py: measured better here)
        seeds=(0, 1, 2),
        ggcnn_seeds=(0,),
        ggcnn_batches_per_epoch=10,
        bench_runs=200,
        train_steps=60,
    ),
    "quick": RECIPE
    | dict(
        select="last",
        seeds=(0, 1),
        ggcnn_seeds=(0,),
        ggcnn_batches_per_epoch=2,
        bench_runs=30,
        train_steps=10,
        epochs=3,
        batches_per_epoch=5,
        max_images=60,
    ),
}
_RUN_SETTINGS = ("seeds", "ggcnn_seeds", "ggcnn_batches_per_epoch", "bench_runs", "train_steps")


def _jobs(data_dir: str, budget: dict) -> dict:
    """``{run name: TrainConfig}``, e.g. ``"agn_seed1"``: every training run of the comparison."""
    common = {k: v for k, v in budget.items() if k not in _RUN_SETTINGS}
    jobs = {}
    for name, settings in MODELS.items():
        seeds = budget["ggcnn_seeds"] if name == "ggcnn" else budget["seeds"]
        for seed in seeds:
            config = TrainConfig(data=data_dir, seed=seed, **(common | settings))
            if name == "ggcnn":
                config.batches_per_epoch = budget["ggcnn_batches_per_epoch"]
            jobs[f"{name}_seed{seed}"] = config
    return jobs


def _state(config: TrainConfig, run_dir: Path) -> tuple[str, int]:
    """``("done" | "resume" | "new", epochs already trained)`` for ``run_dir``; another run there is an error."""
    last = run_dir / "last.pt"
    if not last.is_file():
        return "new", 0  # at most a best.pt from an interrupted first epoch: nothing worth keeping
    payload = read_checkpoint(last)
    changed = changed_settings(as_trained(payload["config"]), dataclasses.asdict(config), RESUME_KEYS + ("epochs",))
    if changed:
        raise InputError(
            f"'{run_dir}' holds a run with other settings ({', '.join(changed)}): "
            f"use another --out, or delete that folder to retrain it"
        )
    return ("done" if payload["epoch"] >= config.epochs else "resume"), payload["epoch"]


def _train_job(config: TrainConfig, run_dir: str, device: str, state: str, threads: int, events=None) -> str:
    """One training run, in a worker process or in this one; ``events`` gets the run's name after each epoch."""
    if threads:
        use_threads(threads)
    name = Path(run_dir).name
    on_epoch = (lambda record: events.put(name)) if events is not None else None
    with job():  # Ctrl+C interrupts the run, its clean-up included (in a worker: see workers.quiet_interrupts)
        train(
            config,
            run_dir,
            device=device,
            resume=state == "resume",
            overwrite=state == "new",
            progress=False,
            on_epoch=on_epoch,
        )
    return name


def _train_all(jobs: dict, out_dir: Path, device: str) -> None:
    """Train every unfinished job: in parallel on a CPU (a process per core), in turn on a GPU."""
    todo, epochs_left = {}, 0
    for name, config in jobs.items():
        state, done = _state(config, out_dir / name)
        if state == "done":
            print(f"{name}: reusing the finished run in {out_dir / name}")
            continue
        todo[name] = (config, state)
        epochs_left += config.epochs - done
        print(
            f"{name}: {'resuming' if state == 'resume' else 'training'} "
            f"({config.epochs} epochs x {config.batches_per_epoch} batches)"
        )
    if not todo:
        return
    cores = os.cpu_count() or 1
    workers = 1 if device.startswith("cuda") else min(cores, len(todo))
    bar = tqdm(total=epochs_left, desc=f"training {len(todo)} runs, {workers} at a time", unit="epoch")
    if workers == 1:
        for name, (config, state) in todo.items():
            _train_job(config, str(out_dir / name), device, state, threads=0, events=_Ticker(bar))
        bar.close()
        return
    # spawn: a clean interpreter per worker (fork after torch has started its threads can hang)
    context = multiprocessing.get_context("spawn")
    manager = multiprocessing.managers.SyncManager(ctx=context)
    manager.start(exit_with_parent, (os.getpid(),))  # the manager, too, goes when this process does
    pool = concurrent.futures.ProcessPoolExecutor(
        workers, mp_context=context, initializer=start_worker, initargs=(os.getpid(),)
    )
    try:
        with manager, pool:
            events = manager.Queue()
            futures = [
                pool.submit(_train_job, config, str(out_dir / name), device, state, max(1, cores // workers), events)
                for name, (config, state) in todo.items()
            ]
            pending = set(futures)
            while pending:
                done, pending = concurrent.futures.wait(pending, timeout=0.5)
                while not events.empty():
                    events.get()
                    bar.update()
                for future in done:
                    future.result()  # re-raises a worker's error here
    except concurrent.futures.process.BrokenProcessPool:
        # a worker was killed (by a user, or by the system when memory ran out): every epoch
        # finished so far is in its run's last.pt, and a rerun resumes from there
        raise InputError(
            f"a training worker of 'reproduce' was killed before its run finished: the epochs done are "
            f"kept in {out_dir}; run the same command again to resume"
        ) from None
    finally:
        bar.close()


class _Ticker:
    """Stands in for the event queue when the runs train in this process: each event ticks the bar."""

    def __init__(self, bar):
        self.bar = bar

    def put(self, _name):
        self.bar.update()


def _evaluate_runs(jobs: dict, out_dir: Path) -> dict:
    """Per run: accuracy on the test split under both crops and, for AGNs, α and the gate ablations."""
    runs, datasets = {}, {}
    for name, config in jobs.items():
        model, _ = load_model(out_dir / name / "best.pt")
        test = config.splits()[2]
        key = (tuple(str(s.rgb) for s in test), config.output_size, config.input)  # the runs share their test split
        if key not in datasets:  # so its images are read once
            datasets[key] = {crop: GraspDataset(test, config.output_size, config.input, crop) for crop in CROPS}
        sets = datasets[key]
        run = {
            "model": config.model,
            "seed": config.seed,
            "attention_loss": config.attention_loss,
            "accuracy": {crop: evaluate_model(model, sets[crop]) for crop in CROPS},
        }
        if config.model == "agn":
            run["alpha"] = alpha_statistics(model, sets["gt_centre"])
            for mode in ("mean", "ones"):
                with switch_gates(model, mode, 1, 2):
                    run[f"gates_{mode}"] = evaluate_model(model, sets["gt_centre"])
        runs[name] = run
    return runs


def reproduce(data=None, quick: bool = False, out_dir="runs/reproduce", device: str = "auto") -> Path:
    """Run the whole comparison and write ``out_dir/report.md`` and ``results.json``; return the report's path."""
    out_dir = Path(out_dir)
    device = resolve_device(device)  # "auto" on a GPU machine: one run after another on the GPU
    data_dir = str(data or ensure_dataset())
    budget = BUDGETS["quick" if quick else "full"]
    jobs = _jobs(data_dir, budget)
    for config in jobs.values():
        config.validate()
    next(iter(jobs.values())).splits()  # a wrong or too small data folder fails here, before any worker starts
    new_folder = not out_dir.exists()
    try:
        _train_all(jobs, out_dir, device)
    except BaseException:  # (a full disk, Ctrl+C): each run removes its own empty folder, this one goes too
        if new_folder:
            with contextlib.suppress(OSError):  # not empty: runs wrote epochs there, kept for a rerun
                out_dir.rmdir()
        raise
    histories = {name: json.loads(read_checkpoint(out_dir / name / "last.pt")["history"]) for name in jobs}
    runs = _evaluate_runs(jobs, out_dir)
    for name, run in runs.items():  # the curves' summaries that the paper's claims are tested on
        epochs = histories[name]["epochs"]
        run["mean_train_loss"] = float(np.mean([e["train_loss"] for e in epochs]))
        run["final_val_loss"] = epochs[-1]["val_loss"]
        run["min_val_loss"] = min(e["val_loss"] for e in epochs)
    summary = {
        model: {crop: summarise_runs([r["accuracy"][crop] for r in runs_of(runs, model)]) for crop in CROPS}
        for model in MODELS
    }
    comparison = {crop: compare_runs("AGN", summary["agn"][crop], "FCN", summary["fcn"][crop]) for crop in CROPS}
    print("measuring speed (inference, then training)")
    speed = benchmark(device=device, runs=budget["bench_runs"], warmup=max(1, budget["bench_runs"] // 10))
    train_speed = training_speed(device=device, steps=budget["train_steps"])
    _figures(out_dir, histories, jobs)
    first = histories[next(iter(jobs))]
    test_split = next(iter(jobs.values())).splits()[2]  # how high can a perfect network get on these labels?
    ceiling = {crop: 100 * label_ceiling(GraspDataset(test_split, crop=crop, warn=False)) for crop in CROPS}
    results = {
        "data": data_dir,
        "quick": quick,
        "budget": {k: list(v) if isinstance(v, tuple) else v for k, v in budget.items()},
        "split": {
            "description": first["config"]["split_description"],
            "n_train": first["n_train"],
            "n_val": first["n_val"],
            "n_test": first["n_test"],
        },
        "configs": {name: vars(config) for name, config in jobs.items()},
        "runs": _without_images(runs),
        "summary": summary,
        "agn_vs_fcn": comparison,
        "speed": speed,
        "training_speed": train_speed,
        "label_ceiling": ceiling,
        # measured once, with longer runs than this one (weights/budget_study.json): shipped, not this run's
        "more_training": {m: {str(k): v for k, v in b.items()} for m, b in by_budget(budget_study()).items()},
    }
    results["paper_claims"] = paper_claims(results)
    write_json(out_dir / "results.json", results)
    report = out_dir / "report.md"
    atomic_write(report, lambda f: f.write(markdown_report(results).encode()))
    return report


def _without_images(value):
    """``value`` with every per-image list dropped (those stay out of results.json)."""
    if isinstance(value, dict):
        return {k: _without_images(v) for k, v in value.items() if k != "images"}
    return value


def _save(fig, path: Path, dpi: int) -> None:
    """``fig`` as a PNG at ``path``, whole or not at all; a full disk is one line, as in ``train``."""
    atomic_write(path, lambda f: fig.savefig(f, format="png", dpi=dpi, bbox_inches="tight"))


def _figures(out_dir: Path, histories: dict, jobs: dict) -> None:
    """curves.png (every run), grasp_maps.png (FCN vs AGN, seed 0), attention.png (AGN vs AGN+att α)."""
    plot_history({name.replace("_seed", " s"): h for name, h in histories.items()})
    _save(plt.gcf(), out_dir / "curves.png", dpi=110)
    plt.close("all")
    config = next(iter(jobs.values()))
    dataset = GraspDataset(config.splits()[2][:3], config.output_size, config.input)
    seed = min(c.seed for c in jobs.values())
    models = {name: load_model(out_dir / f"{name}_seed{seed}" / "best.pt")[0] for name in ("fcn", "agn", "agn+att")}
    data = collect({LABELS[n]: models[n] for n in ("fcn", "agn")}, dataset)
    plot_comparison(data.images, data.truths, data.outputs)
    _save(plt.gcf(), out_dir / "grasp_maps.png", dpi=90)
    plt.close("all")
    gated = {RUN_LABELS[n]: models[n] for n in ("agn", "agn+att")}
    fig = draw_attention_grid(gated, data, count=len(dataset), opacity=0.5, stretch=False)  # α on one 0..1 scale
    _save(fig, out_dir / "attention.png", dpi=90)
    plt.close("all")
