"""Checkpoints: a ``state_dict`` plus the config that rebuilds the model (notebook 03).

Never a pickled whole model (it breaks as soon as the code moves). A checkpoint is a
plain dict ``{"format", "config", "state_dict", ...}`` that loads with
``torch.load(path, weights_only=True, map_location=...)`` on any machine, CPU or GPU.
Files are written atomically (a temporary file, then a rename), so an interrupted
run never leaves a half-written checkpoint behind.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import torch

from .errors import InputError
from .models import build_model

FORMAT = "agn-lite/1"
WEIGHTS_DIR = Path(__file__).parent / "weights"


def atomic_write(path, write) -> None:
    """Call ``write(file_object)`` on a temporary file beside ``path``, then rename it into place."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes files private (0600); give them the usual mode
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_json(path, data) -> None:
    """Write JSON atomically (used for ``history.json`` and reports)."""
    atomic_write(path, lambda f: f.write(json.dumps(data, indent=2).encode()))


def save_checkpoint(path, model: torch.nn.Module, config: dict, **extra) -> None:
    """Save ``model``'s weights and ``config`` (at least ``model`` and ``input``) atomically."""
    state = {k: v.detach().cpu() for k, v in model.state_dict().items()}
    payload = {"format": FORMAT, "config": dict(config), "state_dict": state, **extra}
    atomic_write(path, lambda f: torch.save(payload, f))


def read_checkpoint(path, map_location="cpu") -> dict:
    """Load a checkpoint dict safely (``weights_only=True``), with clear errors for wrong files."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"checkpoint not found: '{path}'")
    try:
        payload = torch.load(path, map_location=map_location, weights_only=True)
    except Exception as e:  # torch raises many types for a file that is not a checkpoint
        raise InputError(f"'{path}' is not a readable AGN-lite checkpoint ({type(e).__name__}: "
                         f"{str(e).splitlines()[0][:120]})") from None
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise InputError(f"'{path}' is not an AGN-lite checkpoint: expected a dict with format {FORMAT!r} "
                         f"(a state_dict and its config), as written by 'python -m agn_lite train'")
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
            raise InputError(f"'{path}' holds a {config.get('model')} model for {config.get('input')} input, "
                             f"but {key} {expected!r} was expected")
    net = build_model(config["model"], config["input"])
    try:
        net.load_state_dict(payload["state_dict"])
    except RuntimeError as e:
        raise InputError(f"'{path}': its weights do not fit a {config['model']} model for {config['input']} "
                         f"input ({str(e).splitlines()[0][:160]})") from None
    return net.to(map_location).eval(), config


def pretrained_path(model: str = "agn", input: str = "rgb") -> Path:
    """Path of a checkpoint shipped with the kit (``agn_lite/weights/``), e.g. for notebooks 03-05."""
    path = WEIGHTS_DIR / f"{model}_{input}.pt"
    if not path.is_file():
        shipped = ", ".join(sorted(p.stem for p in WEIGHTS_DIR.glob("*.pt"))) or "none"
        raise InputError(f"no shipped checkpoint for model={model!r}, input={input!r} "
                         f"(shipped: {shipped}); train one with 'python -m agn_lite train'")
    return path
