"""Training: ``python -m agn_lite train`` (notebook 03 calls :func:`train`).

The paper's settings (Adam, learning rate 0.001, batch 8, 30 epochs, 90/10 split) and
the choices it leaves open, made explicit (the model card gives the measurements):

* **An epoch** is ``batches_per_epoch`` (50) batches of freshly augmented crops drawn with
  replacement, as GG-CNN does (it uses 1000): one pass over a few dozen images is too
  little to learn from.
* **Loss and schedule**: MSE on the 4 maps with grasp pixels counted ``positive_weight``
  (10) times, on the AGN's H/4 maps (see :mod:`agn_lite.loss`), and a cosine decay of the
  learning rate.
* **Model selection**: the test split (``test_fraction`` or a fold) is set aside first and
  never looked at. ``best.pt`` is the epoch with the best accuracy on a validation split
  (``select="validation"``) or the last one (``"last"``).
* **Two seeds**: ``split_seed`` picks the test and validation images, ``seed`` the initial
  weights, augmentation and batch order, so runs that differ in ``seed`` are scored on
  the same images.
* **Fine-tuning** (``init``): the learning rate defaults to :data:`FINE_TUNE_LR`, below the
  paper's: never lower on held-out real objects over five seeds, though within the spread
  (the model card).

:func:`fit` is the loop itself. :func:`train` wraps it in a run folder: every epoch
writes ``last.pt``, ``best.pt`` and ``history.json`` atomically and together,
``resume=True`` carries on from ``last.pt``, and under ``torchrun`` the same code runs
DistributedDataParallel (rank 0 validates and writes). Two runs with the same config and
thread count give identical weights on a CPU.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path

import torch
import torch.distributed as dist
from tqdm.auto import tqdm

from .. import checks
from ..checkpoint import atomic_write_all, checkpoint_writer, json_writer, load_model, load_weights, write_json
from ..data import CROPS, INPUT_CHANNELS, Augmentation, GraspDataset, check_datasets
from ..environment import EMBEDDED_DATA, stored_data_dir, stored_data_path
from ..errors import InputError
from ..fit import fit
from ..models import MODEL_NAMES, build_model, count_parameters
from ..splits import SPLIT_KINDS, SPLIT_SETTINGS, make_splits, split_description, split_digest
from .device import ensure_threads, resolve_device
from .runs import RUN_FILES, changed_settings, read_last_checkpoint, repair_history, run_folder

SCHEDULES = ("cosine", "warmup-cosine", "constant")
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


PAPER_LR = 1e-3  # Adam's learning rate in the paper (and GG-CNN's)
FINE_TUNE_LR = 3e-4  # the default with --init (why, over five seeds: the model card's "On real images")


@dataclass
class TrainConfig:
    """Everything that defines a training run; stored in every checkpoint."""

    data: str
    model: str = "agn"
    input: str = "rgb"
    epochs: int = 30
    batches_per_epoch: int = 50
    batch_size: int = 8
    lr: float | None = None  # Adam's learning rate; None: PAPER_LR from scratch, FINE_TUNE_LR with ``init``
    seed: int = 0  # initialisation, augmentation and batch order
    split_seed: int = 0  # which images are test / validation: the same for every ``seed``
    split: str | None = None  # "image" or "object"; None: "object" with folds (hold objects out), else "image"
    test_fraction: float = 0.1
    val_fraction: float = 0.1
    folds: int = 0  # k > 0: k-fold cross-validation, the test split is fold number ``fold`` (replaces test_fraction)
    fold: int = 0
    output_size: int = 224
    crop: str = "gt_centre"
    max_shift: float = Augmentation.max_shift  # augmentation: how far (px) each crop centre moves at random
    background: float = Augmentation.background  # share of training crops centred anywhere (data.Augmentation)
    positive_weight: float = 10.0  # see loss.grasp_loss; 1 = plain MSE
    schedule: str = "cosine"  # cosine decay of the learning rate to 0 over the run, "warmup-cosine" or "constant"
    warmup: float = 0.05  # warmup-cosine: the share of the steps over which the learning rate rises from 0
    select: str = "validation"  # best.pt: the best validation accuracy, or "last" (the last epoch)
    attention_loss: float = 0.0  # the kit's extension: weight of loss.attention_loss (0 = the paper's AGN)
    init: str | None = None  # start from this checkpoint's weights (fine-tuning), not from random ones
    max_images: int | None = None  # use only the first N samples (quick runs)

    def __post_init__(self):
        # Cross-validation estimates what a user gets on new objects only when each fold holds its objects out
        # (Cornell photographs each object several times under consecutive ids): object-wise is its default.
        if self.split is None:
            self.split = "object" if self.folds else "image"
        if self.lr is None:  # fine-tuning: see FINE_TUNE_LR
            self.lr = FINE_TUNE_LR if self.init else PAPER_LR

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
        checks.between(self.warmup, "--warmup", 0, 1)
        checks.between(self.max_shift, "--max-shift", 0, self.output_size, inclusive=True)
        checks.between(self.background, "--background", 0, 1, inclusive=True)
        if self.folds:
            checks.count(self.folds, "--folds", minimum=2)
            checks.count(self.fold, "fold", minimum=0, maximum=self.folds - 1)
        if self.max_images is not None:
            checks.count(self.max_images, "max_images", minimum=3)
        return self

    def splits(self):
        """``(train, val, test)`` sample lists of this run (:func:`agn_lite.splits.make_splits`)."""
        return make_splits(self.data, **{name: getattr(self, name) for name in SPLIT_SETTINGS})


def check_stored_config(config: dict, path) -> None:
    """Refuse the config stored in checkpoint ``path`` if ``train`` would refuse one of its settings.

    Called where a stored config is used beyond its model and input (``evaluate``, the
    test split, ``--resume``): a hand-edited config (``output_size: "224"``, ``fold`` 7 of
    5, ``data: ""``) would otherwise give a traceback, or score other images. Settings a
    checkpoint does not store take their defaults (older kits stored fewer); ``init`` is
    not checked (the file it started from need not exist here).
    """
    data = config.get("data")  # None: a checkpoint that does not record its data
    if data is not None and (not isinstance(data, str) or not data.strip()):
        raise InputError(f"'{path}': its config's data is {data!r}: expected the path of the folder it was trained on")
    fields = {f.name for f in dataclasses.fields(TrainConfig)} - {"data", "init"}
    try:
        TrainConfig(data="", **{k: v for k, v in config.items() if k in fields}).validate()
    except InputError as e:
        raise InputError(f"'{path}': its config holds a setting train refuses ({e}): edited by hand?") from None


def _flag(name: str) -> str:
    """The command-line flag of setting ``name``: ``batch_size`` -> ``--batch-size`` (output_size has none)."""
    return name if name == "output_size" else "--" + name.replace("_", "-")


def held_out_samples(config: dict, data, checkpoint=None) -> list:
    """The test split of the run a checkpoint's ``config`` describes, rebuilt on ``data``.

    Used by ``evaluate --subset test`` and the notebooks: only the split settings matter.
    Checkpoints from before ``split_seed`` existed split with their ``seed``. The run's
    own data folder is :func:`run_data`. With ``checkpoint`` (its path), ``data`` is the
    run's own folder and must give back the run's splits (:func:`check_same_splits`).
    """
    check_stored_config(config, checkpoint or "the checkpoint")
    settings = {k: config[k] for k in SPLIT_SETTINGS if k in config}  # the rest: TrainConfig's defaults
    settings["split_seed"] = config.get("split_seed", config.get("seed", 0))
    splits = TrainConfig(data=str(data), **settings).splits()
    if checkpoint is not None:
        check_same_splits(config, splits, checkpoint, data)
    return splits[2]


def check_same_splits(config: dict, splits, checkpoint, data) -> None:
    """Refuse ``data`` if its ``(train, val, test)`` splits are not the ones the run of ``config`` stored.

    Checkpoints from before the digest was stored (the shipped weights among them) are not checked.
    """
    stored = config.get("split_digest")
    if stored is not None and split_digest(*splits) != stored:
        raise InputError(
            f"'{checkpoint}': the samples in '{data}' changed since its run trained on them (added, removed or "
            f"renamed), so its test split would hold other images, some seen in training: train again, or "
            f"evaluate on a fixed folder with --data DIR --subset all"
        )


def run_data(config: dict, checkpoint) -> Path:
    """The data folder a checkpoint's run was trained on, wherever the command runs.

    The embedded synthetic set is generated if missing (it is the same set again); any
    other folder that is gone is an :class:`~agn_lite.errors.InputError`, never a silent
    switch to another set.
    """
    from ..synthetic import ensure_dataset  # (the generator is only needed here)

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


def _weights_digest(model: torch.nn.Module) -> str:
    digest = hashlib.sha256()
    for value in model.state_dict().values():
        digest.update(value.detach().cpu().numpy().tobytes())
    return digest.hexdigest()[:16]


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
    held for the run (:func:`agn_lite.training.runs.run_folder`): a folder in use by another run,
    or holding a finished one, is refused unless ``resume`` continues it or
    ``overwrite`` replaces it. ``on_epoch(record)``, when given, is called after each
    epoch with its history record (``reproduce`` counts epochs with it). Returns the
    history dict (also written to ``history.json``). Introduced in notebook 03.
    """
    config.validate()
    ensure_threads()  # the kit's CPU thread policy (device.py), in notebooks too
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
    """The training run itself, in the :class:`~agn_lite.training.runs.RunFolder` that :func:`train` holds."""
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
        augment=Augmentation(max_shift=config.max_shift, background=config.background),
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
        "split_digest": split_digest(train_samples, val_samples, test_samples),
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


def _better(a: dict, b: dict) -> bool:
    """Validation accuracy first; the lower validation loss breaks ties (small splits tie often)."""
    return (a["val_accuracy"], -a["val_loss"]) > (b["val_accuracy"], -b["val_loss"])


# What a resumed run must share with its last.pt: every setting but the length (see _resume).
RESUME_KEYS = tuple(f.name for f in dataclasses.fields(TrainConfig) if f.name != "epochs")


def as_trained(config: dict) -> dict:
    """A stored run's ``config`` with each setting added since it was written, at the value that run used."""
    # Before select existed runs chose on validation; before warmup, no schedule warmed up (its value is unused);
    # before max_shift and background, crops moved up to 20 px around their centre and none was placed elsewhere.
    earlier = {"select": "validation", "warmup": TrainConfig.warmup, "max_shift": 20.0, "background": 0.0}
    return earlier | config


def _resume(path: Path, config: dict, model, optimiser, device):
    if not path.is_file():
        raise InputError(f"--resume: no '{path}' to resume from (start without --resume)")
    payload = read_last_checkpoint(path, map_location=device)
    check_stored_config(payload["config"], path)
    old = as_trained(payload["config"])
    # A constant learning rate lets a finished run be extended; a cosine schedule depends on the total.
    keys = RESUME_KEYS + (("epochs",) if config.get("schedule") != "constant" else ())
    changed = changed_settings(old, config, keys)
    if changed:
        raise InputError(f"--resume: '{path}' was trained with different settings (" + ", ".join(changed) + ")")
    if old.get("split_digest", config["split_digest"]) != config["split_digest"]:  # (older runs did not store it)
        raise InputError(
            f"--resume: the samples in '{config['data']}' changed since '{path}' started (added, removed or "
            f"renamed), so the run would continue on other splits: restore them, or start anew with --overwrite"
        )
    load_weights(model, payload, path)
    optimiser.load_state_dict(payload["optimizer"])
    history = json.loads(payload["history"])
    history["config"]["epochs"] = config["epochs"]  # resuming may extend a run
    return payload["epoch"], history
