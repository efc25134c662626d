"""Training: ``python -m agn_lite train`` (notebook 03 calls :func:`train` directly).

Defaults follow the paper: Adam, learning rate 0.001, batch 8, 30 epochs, a 90/10
train/test split. Choices the paper leaves open are made explicit here:

* **What an epoch is.** With 54 training images, one pass is 7 batches: far too
  little to learn from. An epoch here is ``batches_per_epoch`` (default 50) batches
  of freshly augmented crops drawn with replacement, as GG-CNN does (it uses 1000).
* **Loss and schedule.** MSE on the 4 maps with the pixels inside a grasp counted
  ``positive_weight`` (10) times, and a cosine decay of the learning rate. Measured on
  the synthetic set: with plain MSE and a constant rate the 7k-parameter net predicts
  quality below the detection threshold everywhere for the whole CPU budget.
* **Where the model is selected.** The test split (``test_fraction``, or one of
  ``folds``) is set aside first and never looked at. From the rest, ``val_fraction``
  becomes a validation split, scored after every epoch. ``best.pt`` holds the epoch with
  the best validation accuracy (``select="validation"``, the default), or the last
  epoch's (``select="last"``: the end of the cosine schedule). Measured (model card):
  fine-tuning on a few dozen real images overfits, and the validation choice scored
  better on held-out objects; from scratch on the 450-image synthetic set the last
  epoch did, so ``reproduce`` and the shipped synthetic weights use it. (The reference
  codebases select on the split they report: a leak.)
* **Two seeds.** ``split_seed`` decides which images are test and validation;
  ``seed`` the initial weights, the augmentation and the batch order. Runs that differ
  only in ``seed`` are scored on the same images, so their spread is the spread of
  the training itself (``reproduce`` reports it).
* **The loss on the coarse grid.** The AGN's maps are computed at a quarter of the
  input size and upsampled at the end; training compares them *before* that last,
  parameter-free step with targets drawn on the same grid (the upsampling adds no
  information; 16x fewer pixels, see :mod:`agn_lite.loss`), and runs the convolutions
  in the channels-last memory layout. Both measured faster on a CPU.
* **Extensions (off by default).** ``init`` starts from a checkpoint's weights
  (fine-tuning, e.g. the shipped synthetic AGN on a small real set);
  ``attention_loss`` adds the kit's supervision of the gates (not the paper's method).

Everything is seeded: on a CPU two runs with the same config and thread count give
identical weights. Each epoch writes ``last.pt`` (weights, optimiser, history) and, when
better, ``best.pt``, plus ``history.json``, atomically and together (a full disk changes
none of them); ``resume=True`` carries
on from ``last.pt``. Under ``torchrun`` the same code runs DistributedDataParallel
(gloo on CPU, nccl on GPU): each process draws its own share of every epoch's
batches, and rank 0 validates and writes the files.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
import torch.distributed as dist
from tqdm.auto import tqdm

from . import checks
from .checkpoint import atomic_write_all, checkpoint_writer, json_writer, load_model, load_weights, write_json
from .config import EMBEDDED_DATA, stored_data_dir, stored_data_path
from .data import CROPS, INPUT_CHANNELS, GraspDataset, check_datasets
from .device import resolve_device, use_threads
from .errors import InputError
from .evaluate import evaluate_model
from .loss import attention_loss, grasp_loss
from .models import MODEL_NAMES, build_model, count_parameters
from .runs import RUN_FILES, changed_settings, read_last_checkpoint, repair_history, run_folder
from .splits import SPLIT_KINDS, SPLIT_SETTINGS, make_splits, split_description

SCHEDULES = ("cosine", "constant")
SELECTIONS = ("last", "validation")  # what best.pt holds: the last epoch, or the best on the validation split
# The settings that take one of a few names: TrainConfig.validate and the command line both read them here.
CHOICES = {
    "model": MODEL_NAMES,
    "input": tuple(INPUT_CHANNELS),
    "split": SPLIT_KINDS,
    "crop": CROPS,
    "schedule": SCHEDULES,
    "select": SELECTIONS,
}


@dataclass
class TrainConfig:
    """Everything that defines a training run; stored in every checkpoint."""

    data: str
    model: str = "agn"
    input: str = "rgb"
    epochs: int = 30
    batches_per_epoch: int = 50
    batch_size: int = 8
    lr: float = 1e-3
    seed: int = 0  # initialisation, augmentation and batch order
    split_seed: int = 0  # which images are test / validation: the same for every ``seed``
    split: str | None = None  # "image" or "object"; None: "object" with folds (hold objects out), else "image"
    test_fraction: float = 0.1
    val_fraction: float = 0.1
    folds: int = 0  # k > 0: k-fold cross-validation, the test split is fold number ``fold`` (replaces test_fraction)
    fold: int = 0
    output_size: int = 224
    crop: str = "gt_centre"
    positive_weight: float = 10.0  # see loss.grasp_loss; 1 = plain MSE
    schedule: str = "cosine"  # cosine decay of the learning rate to 0 over the run, or "constant"
    select: str = "validation"  # best.pt: the best validation accuracy, or "last" (the last epoch)
    attention_loss: float = 0.0  # the kit's extension: weight of loss.attention_loss (0 = the paper's AGN)
    init: str | None = None  # start from this checkpoint's weights (fine-tuning), not from random ones
    max_images: int | None = None  # use only the first N samples (quick runs)

    def __post_init__(self):
        # Cross-validation estimates what a user gets on new objects only when each fold holds its objects out
        # (Cornell photographs each object several times under consecutive ids): object-wise is its default.
        if self.split is None:
            self.split = "object" if self.folds else "image"

    def validate(self) -> TrainConfig:
        """Check every setting (not the data folder) before any work; return self.

        Raises :class:`~agn_lite.errors.InputError` naming the first bad setting by its
        command-line flag and saying what was expected.
        """
        for name, allowed in CHOICES.items():
            if getattr(self, name) not in allowed:
                raise InputError(f"{_flag(name)}: expected one of {', '.join(allowed)}, got {getattr(self, name)!r}")
        for name in ("epochs", "batches_per_epoch", "batch_size", "output_size"):
            checks.count(getattr(self, name), _flag(name))
        for name in ("seed", "split_seed"):  # what every random generator accepts
            checks.count(getattr(self, name), _flag(name), minimum=0, maximum=2**32 - 2)
        checks.positive(self.lr, "--lr")
        checks.positive(self.positive_weight, "--positive-weight")
        if self.test_fraction != 0:  # 0: no test split (train on a whole small set, evaluate elsewhere)
            checks.between(self.test_fraction, "--test-fraction", 0, 1)
        if self.attention_loss != 0:
            checks.positive(self.attention_loss, "--attention-loss")
        if self.init is not None:
            checks.input_file(self.init, "--init")
        checks.between(self.val_fraction, "--val-fraction", 0, 1)
        if self.folds:
            checks.count(self.folds, "--folds", minimum=2)
            checks.count(self.fold, "fold", minimum=0, maximum=self.folds - 1)
        if self.max_images is not None:
            checks.count(self.max_images, "max_images", minimum=3)
        return self

    def splits(self):
        """``(train, val, test)`` sample lists of this run (:func:`agn_lite.splits.make_splits`)."""
        return make_splits(self.data, **{name: getattr(self, name) for name in SPLIT_SETTINGS})


def _flag(name: str) -> str:
    """The command-line flag of setting ``name``: ``batch_size`` -> ``--batch-size`` (output_size has none)."""
    return name if name == "output_size" else "--" + name.replace("_", "-")


def held_out_samples(config: dict, data) -> list:
    """The test split of the run a checkpoint's ``config`` describes, rebuilt on ``data``.

    Used by ``evaluate --subset test`` and the notebooks: only the split settings matter.
    Checkpoints from before ``split_seed`` existed split with their ``seed``. The run's
    own data folder is :func:`run_data`.
    """
    settings = {k: config[k] for k in SPLIT_SETTINGS if k in config}  # the rest: TrainConfig's defaults
    settings["split_seed"] = config.get("split_seed", config.get("seed", 0))
    return TrainConfig(data=str(data), **settings).splits()[2]


def run_data(config: dict, checkpoint) -> Path:
    """The data folder a checkpoint's run was trained on, wherever the command runs.

    The embedded synthetic set is generated if missing (it is the same set again); any
    other folder that is gone is an :class:`~agn_lite.errors.InputError`, never a silent
    switch to another set.
    """
    from .synthetic import ensure_dataset  # (the generator is only needed here)

    stored = config["data"]
    folder = stored_data_dir(stored)
    if stored == EMBEDDED_DATA:
        return ensure_dataset(folder)
    if not folder.is_dir():
        raise InputError(
            f"'{checkpoint}' was trained on '{folder}', which is not found (stored as {stored!r}): "
            f"pass that folder with --data, or evaluate on other data with --data DIR --subset all"
        )
    return folder


def epoch_indices(n_samples: int, config: TrainConfig, epoch: int, rank: int = 0, world: int = 1) -> list[int]:
    """The sample indices of one epoch for one process: seeded by (seed, epoch), sharded by rank.

    This is the distributed sampler: every process computes the same global list and
    takes every ``world``-th entry, so ranks never overlap and a resumed run draws
    exactly what the uninterrupted run would have.
    """
    rng = np.random.default_rng([config.seed, epoch])
    total = config.batches_per_epoch * config.batch_size * world
    return rng.integers(0, n_samples, size=total)[rank::world].tolist()


def _weights_digest(model: torch.nn.Module) -> str:
    digest = hashlib.sha256()
    for value in model.state_dict().values():
        digest.update(value.detach().cpu().numpy().tobytes())
    return digest.hexdigest()[:16]


def _average_buffers(model: torch.nn.Module, world: int) -> None:
    """Average BatchNorm running statistics over the processes (DDP syncs gradients, not these)."""
    for buffer in model.buffers():
        if buffer.is_floating_point():
            dist.all_reduce(buffer)
            buffer /= world
        else:
            dist.broadcast(buffer, 0)


def _setup_distributed(device: str):
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world == 1:
        return 0, 1
    backend = "nccl" if device.startswith("cuda") else "gloo"
    dist.init_process_group(backend)
    return dist.get_rank(), world


def initial_weights(model: torch.nn.Module, config: TrainConfig) -> None:
    """Load ``config.init``'s weights into ``model`` (fine-tuning); the checkpoint must fit the model."""
    if config.init:
        model.load_state_dict(load_model(config.init, model=config.model, input=config.input)[0].state_dict())


def epoch_loader(dataset: GraspDataset, config: TrainConfig, epoch: int, rank: int = 0, world: int = 1):
    """The batches of one epoch: ``batches_per_epoch`` batches of freshly augmented crops."""
    dataset.reseed([config.seed, epoch, rank, 1])  # augmentation seeded per epoch: a resumed run repeats its crops
    return torch.utils.data.DataLoader(
        torch.utils.data.Subset(dataset, epoch_indices(len(dataset), config, epoch, rank, world)),
        batch_size=config.batch_size,
        num_workers=0,
        collate_fn=GraspDataset.collate,
    )


def training_step(net, optimiser, inputs: torch.Tensor, targets: torch.Tensor, config: TrainConfig) -> float:
    """One optimisation step on one batch; returns the loss.

    The loss compares the maps before the network's last (parameter-free) upsampling
    with targets on that grid (the dataset draws them there: ``target_stride``).
    """
    inputs = inputs.contiguous(memory_format=torch.channels_last)  # measured faster for thin convs on a CPU
    output, alphas = net(inputs, return_attention=True, upsample=False)
    loss = grasp_loss(output, targets, config.positive_weight)
    if config.attention_loss:
        loss = loss + config.attention_loss * attention_loss(alphas, targets[:, :1], inputs.shape[-1])
    optimiser.zero_grad(set_to_none=True)
    loss.backward()
    optimiser.step()
    return loss.item()


def train(
    config: TrainConfig,
    out_dir,
    device: str = "auto",
    resume: bool = False,
    progress: bool = True,
    overwrite: bool = False,
    on_epoch=None,
) -> dict:
    """Train one model; write ``best.pt``, ``last.pt`` and ``history.json`` into ``out_dir``.

    The settings are checked first (:meth:`TrainConfig.validate`), then ``out_dir`` is
    held for the run (:func:`agn_lite.runs.run_folder`): a folder in use by another run,
    or holding a finished one, is refused unless ``resume`` continues it or
    ``overwrite`` replaces it. ``on_epoch(record)``, when given, is called after each
    epoch with its history record (``reproduce`` counts epochs with it). Returns the
    history dict (also written to ``history.json``). Introduced in notebook 03.
    """
    config.validate()
    use_threads()  # the kit's CPU thread policy (device.py)
    check_init(config, [out_dir])  # before any image is read, and before the old run is touched
    with run_folder(out_dir, resume=resume, overwrite=overwrite) as run:
        return _train(config, run, device, resume, progress, on_epoch)


def check_init(config: TrainConfig, run_dirs) -> None:
    """Refuse an ``--init`` the run cannot start from, before any work.

    It must hold a model of ``config``'s kind and input mode, and must not be a file of
    a run this command writes (in ``run_dirs``): ``--overwrite`` would replace the very
    weights it starts from, and another fold's ``best.pt`` would be retrained under it.
    """
    if not config.init:
        return
    init = Path(config.init).resolve()
    for folder in run_dirs:
        if init.parent == Path(folder).resolve() and init.name in RUN_FILES:
            raise InputError(
                f"--init '{config.init}' is a file of the run in '{folder}', which this command writes: "
                f"copy it elsewhere first, or choose another --out"
            )
    load_model(config.init, model=config.model, input=config.input)


def _train(config: TrainConfig, run, device: str, resume: bool, progress: bool, on_epoch) -> dict:
    """The training run itself, in the :class:`~agn_lite.runs.RunFolder` that :func:`train` holds."""
    out_dir = run.path
    device = resolve_device(device)
    rank, world = _setup_distributed(device)
    if device == "cuda" and world > 1:
        device = f"cuda:{int(os.environ.get('LOCAL_RANK', 0))}"
    torch.manual_seed(config.seed)
    train_samples, val_samples, test_samples = config.splits()
    model = build_model(config.model, config.input)
    dataset = GraspDataset(
        train_samples,
        config.output_size,
        config.input,
        config.crop,
        augment=True,
        warn=False,
        target_stride=model.output_stride,
    )  # targets on the grid of the maps the loss compares
    val_set = GraspDataset(val_samples, config.output_size, config.input, config.crop, warn=False)
    check_datasets(dataset, val_set)  # every image read now, one warning for the run's dropped labels
    initial_weights(model, config)
    model = model.to(device, memory_format=torch.channels_last)
    optimiser = torch.optim.Adam(model.parameters(), lr=config.lr)
    saved_config = dataclasses.asdict(config) | {
        "data": stored_data_path(config.data),  # means the same from any working folder
        "init": None if config.init is None else os.path.abspath(config.init),
        "parameters": count_parameters(model),
        "split_description": split_description(train_samples + val_samples + test_samples, config.split),
    }
    history = {
        "config": saved_config,
        "epochs": [],
        "best_epoch": None,
        "n_train": len(dataset),
        "n_val": len(val_set),
        "n_test": len(test_samples),
    }
    start = 0
    if resume:
        start, history = _resume(out_dir / "last.pt", saved_config, model, optimiser, device)
        if rank == 0:  # the writing process: a kill between the last.pt and history.json writes is put right
            repair_history(out_dir, history)
    run.start()  # every check passed: only now does --overwrite move the old run aside

    def save(record):  # after each epoch, on the writing process: the run's files, then the caller's hook
        history["epochs"].append(record)
        best = config.select == "last" or history["best_epoch"] is None
        best = best or _better(record, history["epochs"][history["best_epoch"] - 1])
        files = {}  # written together (a full disk changes none of them), renamed in this order
        if best:
            history["best_epoch"] = record["epoch"]
            files[out_dir / "best.pt"] = checkpoint_writer(
                model, saved_config, epoch=record["epoch"], validation=record
            )
        files[out_dir / "last.pt"] = checkpoint_writer(
            model, saved_config, epoch=record["epoch"], optimizer=optimiser.state_dict(), history=json.dumps(history)
        )
        files[out_dir / "history.json"] = json_writer(history)
        atomic_write_all(files)
        run.checkpoint_written()  # the run --overwrite replaced can go now
        if on_epoch is not None:
            on_epoch(record)
        if progress:
            tqdm.write(
                f"epoch {record['epoch']:3d}/{config.epochs}  loss {record['train_loss']:.4f}  "
                f"val loss {record['val_loss']:.4f}  val acc@0.25 {record['val_accuracy']:.3f}  "
                f"val IoU {record['val_iou']:.3f}{'  *best' if best else ''}"
            )

    fit(model, optimiser, dataset, val_set, config, device, start, rank, world, progress, save)
    if world > 1:
        digests = [None] * world
        dist.all_gather_object(digests, _weights_digest(model))
        if rank == 0:
            history["ddp_weight_digests"] = digests
            write_json(out_dir / "history.json", history)
        dist.barrier()  # leave together, so no process tears gloo down while another still talks to it
        dist.destroy_process_group()
    return history


def fit(
    model, optimiser, dataset, val_set, config, device="cpu", start_epoch=0, rank=0, world=1, progress=True, save=None
):
    """The training loop: epochs of freshly augmented batches, one optimiser step each.

    After each epoch the first process scores ``val_set`` and passes the epoch's record
    to ``save`` (:func:`train` writes the run's checkpoints there). Under ``torchrun``
    (``world`` > 1) the model is wrapped in DistributedDataParallel. Notebook 03.
    """
    net = torch.nn.parallel.DistributedDataParallel(model) if world > 1 else model
    schedule = lr_schedule(optimiser, config, start_epoch * config.batches_per_epoch)
    for epoch in range(start_epoch, config.epochs):
        net.train()
        batches = tqdm(
            epoch_loader(dataset, config, epoch, rank, world),
            desc=f"epoch {epoch + 1}/{config.epochs}",
            leave=False,
            disable=not (progress and rank == 0),
        )
        losses = []
        for inputs, targets, _ in batches:
            losses.append(training_step(net, optimiser, inputs.to(device), targets.to(device), config))
            schedule.step()
            batches.set_postfix(loss=f"{np.mean(losses):.4f}")
        if world > 1:
            _average_buffers(model, world)  # DDP syncs the gradients, not BatchNorm's running statistics
        if rank == 0:
            result = evaluate_model(model, val_set)
            record = {
                "epoch": epoch + 1,
                "train_loss": float(np.mean(losses)),
                "val_loss": result["loss"],
                "val_accuracy": result["accuracy"]["0.25"],
                "val_iou": result["mean_iou"],
            }
            if save is not None:
                save(record)
    # (the DDP wrapper, which holds the process group, is freed on return: before train() destroys the group)


def lr_schedule(optimiser, config: TrainConfig, start_step: int = 0) -> torch.optim.lr_scheduler.LambdaLR:
    """torch's ``LambdaLR`` for the run's schedule (constant, or a cosine decay to 0), at ``start_step``.

    Set from the step number, so a resumed run continues the schedule exactly.
    """
    total = config.epochs * config.batches_per_epoch

    def factor(step):
        return 0.5 * (1 + math.cos(math.pi * min(step / total, 1.0))) if config.schedule == "cosine" else 1.0

    for group in optimiser.param_groups:
        group.setdefault("initial_lr", config.lr)
    return torch.optim.lr_scheduler.LambdaLR(optimiser, factor, last_epoch=start_step - 1)


def _better(a: dict, b: dict) -> bool:
    """Validation accuracy first; the lower validation loss breaks ties (small splits tie often)."""
    return (a["val_accuracy"], -a["val_loss"]) > (b["val_accuracy"], -b["val_loss"])


# What a resumed run must share with its last.pt: every setting but the length (see _resume).
RESUME_KEYS = tuple(f.name for f in dataclasses.fields(TrainConfig) if f.name != "epochs")


def _resume(path: Path, config: dict, model, optimiser, device):
    if not path.is_file():
        raise InputError(f"--resume: no '{path}' to resume from (start without --resume)")
    payload = read_last_checkpoint(path, map_location=device)
    old = {"select": "validation"} | payload["config"]  # runs from before select existed chose on validation
    # A constant learning rate lets a finished run be extended; a cosine schedule depends on the total.
    keys = RESUME_KEYS + (("epochs",) if config.get("schedule") == "cosine" else ())
    changed = changed_settings(old, config, keys)
    if changed:
        raise InputError(f"--resume: '{path}' was trained with different settings (" + ", ".join(changed) + ")")
    load_weights(model, payload, path)
    optimiser.load_state_dict(payload["optimizer"])
    history = json.loads(payload["history"])
    history["config"]["epochs"] = config["epochs"]  # resuming may extend a run
    return payload["epoch"], history
