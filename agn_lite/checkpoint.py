"""Checkpoints: a ``state_dict`` plus the config that rebuilds the model (notebook 03).

Never a pickled whole model (it breaks as soon as the code moves). A checkpoint is a
plain dict ``{"format", "config", "state_dict", ...}`` that loads with
``torch.load(path, weights_only=True, map_location=...)`` on any machine, CPU or GPU.
Files are written atomically (a temporary file, then a rename), so an interrupted
run never leaves a half-written checkpoint behind.
"""

from __future__ import annotations

import json
import math
import os
import pickle
import tempfile
import warnings
import zipfile
from pathlib import Path

import torch

from .checks import input_file
from .data import INPUT_CHANNELS
from .errors import InputError
from .models import MODEL_NAMES, build_model

FORMAT = "agn-lite/1"
WEIGHTS_DIR = Path(__file__).parent / "weights"


def atomic_write(path, write) -> None:
    """Call ``write(file_object)`` on a temporary file beside ``path``, then rename it into place.

    A file system error (disk full, no permission) is an :class:`InputError` naming ``path``.
    """
    atomic_write_all({path: write})


def atomic_write_all(files: dict) -> None:
    """Write several files ``{path: write}`` atomically and together: all of them, or (on an error) none.

    Every file is first written to a temporary file beside it; only when all are
    written are they renamed into place, in the order given. A full disk thus leaves
    the old files as they were, never some new and some old (``train`` relies on it:
    ``best.pt`` and ``history.json`` always agree on the best epoch). Renames need no
    space; only a kill between two of them can split the set. A file system error is
    an :class:`InputError` naming the file.
    """
    temps = []
    try:
        for path, write in files.items():
            temps.append((_write_temporary(Path(path), write), Path(path)))
        for tmp, path in temps:
            os.replace(tmp, path)
    except BaseException as e:
        for tmp, _ in temps:
            Path(tmp).unlink(missing_ok=True)
        if isinstance(e, OSError):
            raise InputError(f"cannot write '{path}' ({e.strerror or e})") from None
        raise


def _write_temporary(path: Path, write) -> str:
    """``write(file_object)`` into a new temporary file beside ``path``; return its name."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes files private (0600); give them the usual mode
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return tmp


def _finite_or_null(value):
    """``value`` with every NaN or infinite float replaced by None (JSON has no NaN)."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _finite_or_null(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite_or_null(v) for v in value]
    return value


def write_json(path, data) -> None:
    """Write JSON atomically (used for ``history.json`` and reports).

    The file is always valid JSON: a diverged run's NaN losses are written as ``null``.
    """
    atomic_write(path, json_writer(data))


def json_writer(data):
    """The ``write(file_object)`` of :func:`write_json`, for :func:`atomic_write_all`."""
    text = json.dumps(_finite_or_null(data), indent=2, allow_nan=False)
    return lambda f: f.write(text.encode())


def save_checkpoint(path, model: torch.nn.Module, config: dict, **extra) -> None:
    """Save ``model``'s weights and ``config`` (at least ``model`` and ``input``) atomically."""
    atomic_write(path, checkpoint_writer(model, config, **extra))


def checkpoint_writer(model: torch.nn.Module, config: dict, **extra):
    """The ``write(file_object)`` of :func:`save_checkpoint`, for :func:`atomic_write_all`."""
    state = {k: v.detach().cpu().contiguous() for k, v in model.state_dict().items()}  # plain layout on disk
    payload = {"format": FORMAT, "config": dict(config), "state_dict": state, **extra}
    return lambda f: torch.save(payload, f)


def _why_unreadable(path: Path, error: Exception) -> str:
    """Why ``torch.load`` failed on ``path``, in words (torch's own messages are long and technical)."""
    if isinstance(error, PermissionError):
        return "it cannot be read (permission denied)"
    if path.stat().st_size == 0:
        return "the file is empty"
    if not zipfile.is_zipfile(path):
        return "it is not a file written by torch.save (truncated, or another format)"
    if isinstance(error, pickle.UnpicklingError):
        return "it holds Python objects, not just tensors and numbers (never loaded: they could run code)"
    return f"torch cannot read it ({type(error).__name__})"


def _problem(payload) -> str | None:
    """What is missing from a loaded checkpoint dict, or None when it is complete."""
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        return f"expected a dict with format {FORMAT!r}, as written by 'python -m agn_lite train'"
    config, state = payload.get("config"), payload.get("state_dict")
    if not isinstance(config, dict):
        return "it has no config (a dict with at least model and input)"
    if config.get("model") not in MODEL_NAMES:
        return f"its config names model {config.get('model')!r}; expected one of {', '.join(MODEL_NAMES)}"
    if config.get("input") not in INPUT_CHANNELS:
        return f"its config names input {config.get('input')!r}; expected one of {', '.join(INPUT_CHANNELS)}"
    if not isinstance(state, dict) or not all(isinstance(v, torch.Tensor) for v in state.values()):
        return "it has no state_dict (a dict of weight tensors)"
    return None


def read_checkpoint(path, map_location="cpu") -> dict:
    """Load a checkpoint dict safely (``weights_only=True``), with clear errors for wrong files.

    Raises :class:`InputError` for a missing or unreadable file, a file of another
    kind, a dict without a usable ``config`` or ``state_dict``, and weights that are
    not finite (a diverged training run).
    """
    path = input_file(path, "checkpoint")
    try:
        with warnings.catch_warnings():  # torch warns about pickle protocols before refusing a file
            warnings.simplefilter("ignore")
            payload = torch.load(path, map_location=map_location, weights_only=True)
    except Exception as e:  # torch raises many types for a file that is not a checkpoint
        raise InputError(f"'{path}' is not a checkpoint of this kit: {_why_unreadable(path, e)}") from None
    problem = _problem(payload)
    if problem:
        raise InputError(f"'{path}' is not a checkpoint of this kit: {problem}")
    if not all(torch.isfinite(v).all() for v in payload["state_dict"].values() if v.is_floating_point()):
        raise InputError(
            f"'{path}' holds non-finite weights (NaN or inf): its training diverged; "
            f"use an earlier checkpoint, or train again with a lower --lr"
        )
    return payload


def load_model(path, model: str | None = None, input: str | None = None, map_location="cpu"):
    """Rebuild the model stored in checkpoint ``path``; return ``(model, config)`` in eval mode.

    ``model`` / ``input``, when given, are what the caller expects: a checkpoint of
    another architecture or input mode raises an error naming both.
    """
    payload = read_checkpoint(path, map_location)
    config = payload["config"]
    for key, expected in (("model", model), ("input", input)):
        if expected is not None and config.get(key) != expected:
            raise InputError(
                f"'{path}' holds a {config.get('model')} model for {config.get('input')} input, "
                f"but {key} {expected!r} was expected"
            )
    net = build_model(config["model"], config["input"])
    load_weights(net, payload, path)
    return net.to(map_location).eval(), config


def load_weights(net: torch.nn.Module, payload: dict, path) -> None:
    """Copy a checkpoint's ``state_dict`` into ``net``; an :class:`InputError` names the tensors that do not fit."""
    expected, found = net.state_dict(), payload["state_dict"]
    differences = {
        "missing": [k for k in expected if k not in found],
        "unexpected": [k for k in found if k not in expected],
        "of another shape": [k for k in expected if k in found and found[k].shape != expected[k].shape],
    }
    summary = "; ".join(f"{len(keys)} {label}, e.g. {keys[0]}" for label, keys in differences.items() if keys)
    if summary:
        config = payload["config"]
        raise InputError(
            f"'{path}': its weights do not fit a {config['model']} model for {config['input']} input ({summary})"
        )
    net.load_state_dict(found)


def pretrained_path(model: str = "agn", input: str = "rgb") -> Path:
    """Path of a checkpoint shipped with the kit (``agn_lite/weights/``), e.g. for notebooks 03-05.

    ``model`` is ``"agn"``, ``"fcn"``, ``"ggcnn"`` or ``"agn_att"`` (the AGN trained with the kit's
    attention loss, ``train --attention-loss 0.5``; see ``weights/MODEL_CARD.md``).
    """
    path = WEIGHTS_DIR / f"{model}_{input}.pt"
    if not path.is_file():
        shipped = ", ".join(sorted(p.stem for p in WEIGHTS_DIR.glob("*.pt"))) or "none"
        raise InputError(
            f"no shipped checkpoint for model={model!r}, input={input!r} "
            f"(shipped: {shipped}); train one with 'python -m agn_lite train'"
        )
    return path


def shipped_results() -> dict:
    """The ``results.json`` of the ``reproduce`` run behind the shipped weights (notebook 03).

    ``weights/reproduce_results.json``: per run (``runs["agn_seed1"]`` ...) its model,
    seed and accuracy per crop and Jaccard threshold; ``summary[model][crop][J]`` the
    spread over seeds (:func:`agn_lite.analysis.over_seeds.spread`); ``agn_vs_fcn`` the verdicts of
    :func:`agn_lite.analysis.over_seeds.compare_runs`. Its runs train ``reproduce``'s recipe
    (``commands.reproduce.RECIPE``); the shipped synthetic checkpoints trained longer (see :func:`budget_study`).
    """
    return json.loads((WEIGHTS_DIR / "reproduce_results.json").read_text())


def budget_study() -> dict:
    """What more training buys (notebook 03, the model card): ``weights/budget_study.json``.

    ``runs``: one row per training run on the synthetic set -- model, seed, steps (batches of 8),
    test accuracy at J > 0.25 (gt_centre, %) and wall time (s) -- plus how it was measured.
    """
    return json.loads((WEIGHTS_DIR / "budget_study.json").read_text())


def load_history(checkpoint) -> dict:
    """The training history recorded beside a checkpoint (notebook 03).

    A shipped ``weights/agn_rgb.pt`` has ``weights/agn_rgb_history.json``; a run folder's
    ``best.pt`` has ``history.json`` (what :func:`agn_lite.training.train.train` writes).
    """
    checkpoint = Path(checkpoint)
    for path in (checkpoint.with_name(f"{checkpoint.stem}_history.json"), checkpoint.with_name("history.json")):
        if path.is_file():
            return json.loads(path.read_text())
    raise InputError(
        f"no training history beside '{checkpoint}' (expected {checkpoint.stem}_history.json "
        f"or history.json in the same folder)"
    )
