"""Checks of user input, made before any work starts.

Each check raises :class:`~agn_lite.errors.InputError` with one line that names the
flag (or file) and says what was expected, so a typo costs a second, not an epoch.
The command line calls them on its arguments; the library calls them where it is
handed a value (``TrainConfig.validate``, ``detect_grasps``, the file readers).
"""

from __future__ import annotations

import math
import numbers
import os
import tempfile
from pathlib import Path

from .errors import InputError


def count(value, name: str, minimum: int = 1, maximum: int | None = None) -> int:
    """``value`` as an int, if it is a whole number from ``minimum`` to ``maximum`` (inclusive)."""
    expected = f"a whole number >= {minimum}" if maximum is None else f"a whole number from {minimum} to {maximum}"
    # bool is an int in Python, but epochs=True is a mistake
    if not isinstance(value, numbers.Integral) or isinstance(value, bool):
        raise InputError(f"{name}: expected {expected}, got {value!r}")
    if value < minimum or (maximum is not None and value > maximum):
        raise InputError(f"{name}: expected {expected}, got {value}")
    return int(value)


def _real(value, name: str, expected: str) -> float:
    if not isinstance(value, numbers.Real) or isinstance(value, bool) or not math.isfinite(value):
        raise InputError(f"{name}: expected {expected}, got {value!r}")
    return float(value)


def finite(value, name: str) -> float:
    """``value`` as a float, if it is a finite number (not NaN, not infinite)."""
    return _real(value, name, "a finite number")


def point(value, name: str) -> tuple[float, float]:
    """``value`` as ``(x, y)`` floats, if it is a pair of finite numbers (a NaN centre crashes OpenCV)."""
    try:
        x, y = value
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected an (x, y) pair of numbers, got {value!r}"[:200]) from None
    return finite(x, f"{name} x"), finite(y, f"{name} y")


def positive(value, name: str) -> float:
    """``value`` as a float, if it is a finite number above 0."""
    expected = "a number above 0"
    if _real(value, name, expected) <= 0:
        raise InputError(f"{name}: expected {expected}, got {value!r}")
    return float(value)


def between(value, name: str, low: float, high: float, inclusive: bool = False) -> float:
    """``value`` as a float, if it lies strictly between ``low`` and ``high`` (or on them, if ``inclusive``)."""
    expected = f"a number from {low:g} to {high:g}" if inclusive else f"a number strictly between {low:g} and {high:g}"
    value = _real(value, name, expected)
    inside = low <= value <= high if inclusive else low < value < high
    if not inside:
        raise InputError(f"{name}: expected {expected}, got {value:g}")
    return value


def _as_path(path, name: str) -> Path:
    """``path`` as a Path; an empty string is a mistake (``Path("")`` would be the current folder)."""
    if isinstance(path, str) and not path.strip():
        raise InputError(f"{name}: expected a path, got an empty string")
    return Path(path)


def input_file(path, what: str) -> Path:
    """``path`` as a Path, if it is an existing file; ``what`` names it in the error ("image", ...)."""
    path = _as_path(path, what)
    if path.is_dir():
        raise InputError(f"{what} '{path}' is a folder, not a file")
    if path.exists() and not path.is_file():  # reading a named pipe would wait for a writer forever
        raise InputError(f"{what} '{path}' is not a regular file (a pipe, socket or device): expected a file")
    if not path.is_file():
        raise InputError(f"{what} not found: '{path}'")
    return path


def output_dir(path, name: str) -> Path:
    """Check that folder ``path`` exists or can be made, and that files can be written in it.

    Creates nothing: the nearest existing folder on the way is probed with a nameless
    temporary file. Returns ``path`` as a Path.
    """
    path = _as_path(path, name)
    _writable(path, name, path)
    return path


def _writable(folder: Path, name: str, given: Path) -> None:
    """Raise an InputError about ``given`` unless ``folder`` exists or can be made, and can be written in."""
    existing = next(p for p in (folder, *folder.parents) if p.exists())
    if not existing.is_dir():
        where = "is a file, not a folder" if existing == given else f"cannot be made: '{existing}' is a file"
        raise InputError(f"{name} '{given}' {where}")
    try:
        with tempfile.TemporaryFile(dir=existing):
            pass
    except OSError as e:
        raise InputError(f"{name} '{given}': cannot write in '{existing}' ({e.strerror})") from None


def output_file(path, name: str, inputs=(), overwrite: bool = False, suffixes=None) -> Path:
    """Check that file ``path`` can be written: not one of ``inputs``, not existing unless ``overwrite``,
    ending in one of ``suffixes`` (when given), in a folder that exists or can be made. Returns a Path."""
    path = _as_path(path, name)
    if path.is_dir():
        raise InputError(f"{name} '{path}' is a folder: expected a file name")
    if suffixes is not None and path.suffix.lower() not in suffixes:
        raise InputError(f"{name} '{path}': expected a file name ending in {', '.join(suffixes)}")
    if path.exists():
        if any(source is not None and Path(source).exists() and os.path.samefile(path, source) for source in inputs):
            raise InputError(f"{name} '{path}' is an input of this command: choose another file name")
        if not overwrite:
            raise InputError(f"{name} '{path}' already exists: choose another name, or pass --overwrite to replace it")
    _writable(path.parent, name, path)
    return path


# --- the lessons' helper functions: a wrong-type argument is one line, not an error 11 frames deep ---


def image(value, name: str = "image"):
    """``value`` if it is an image array (H x W or H x W x 3/4, at least 1 x 1); a path or None is a mistake."""
    import numpy as np  # here: checks is imported by the command line before numpy is needed

    if isinstance(value, (str, os.PathLike)):
        raise InputError(f"{name}: expected an image array, got the path {str(value)!r} (read it with agn.load_rgb)")
    if not isinstance(value, np.ndarray) or value.ndim not in (2, 3) or 0 in value.shape[:2]:
        got = f"an array of shape {value.shape}" if isinstance(value, np.ndarray) else repr(value)[:60]
        raise InputError(f"{name}: expected an image array (H x W x 3), got {got}")
    if value.ndim == 3 and value.shape[2] not in (1, 3, 4):
        raise InputError(f"{name}: expected an image array (H x W x 3), got shape {value.shape}")
    return value


def not_empty(value, name: str, what: str):
    """``value`` as a list, if it is a non-empty collection of ``what`` (e.g. "grasp rectangles")."""
    if value is None or isinstance(value, (str, bytes)) or not hasattr(value, "__iter__"):
        raise InputError(f"{name}: expected a list of {what}, got {value!r}"[:200])
    items = list(value.values()) if isinstance(value, dict) else list(value)
    if not items:
        raise InputError(f"{name}: expected at least one of {what}, got an empty {type(value).__name__}")
    return value


def gated(model, name: str = "model"):
    """``model`` if it is an AGN (it has attention gates); an FCN or GG-CNN has no α to show."""
    if getattr(model, "gate1", None) is None or getattr(model, "gate2", None) is None:  # FCN: an AGN without
        raise InputError(
            f"{name}: expected an AGN (a model with attention gates), got {type(model).__name__} "
            "(FCN and GG-CNN have no gates)"
        )
    return model
