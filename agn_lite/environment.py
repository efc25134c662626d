"""Kit-wide settings read from the environment (notebooks 01-05).

* ``AGN_LITE_QUICK=1`` -- quick mode: fewer epochs and images, so every notebook runs in
  under a minute (CI uses it). Lesson values stay as written; only loop sizes shrink.
* ``AGN_LITE_DATA=/path/to/cornell`` -- use a real Cornell download (or any
  Cornell-format folder) instead of the embedded synthetic set (see :func:`default_data_dir`).
"""

from __future__ import annotations

import os
from pathlib import Path

#: The environment variable naming the user's own data folder.
DATA_ENV_VAR = "AGN_LITE_DATA"


def quick_mode() -> bool:
    """True when the environment variable ``AGN_LITE_QUICK`` is set to 1/true/yes."""
    return os.environ.get("AGN_LITE_QUICK", "").strip().lower() in ("1", "true", "yes")


def quick(normal, quick_value):
    """``quick_value`` in quick mode, else ``normal``: e.g. ``epochs = quick(30, 2)``."""
    return quick_value if quick_mode() else normal


def default_data_dir() -> Path:
    """Where the kit's data lives: ``$AGN_LITE_DATA``, else the embedded synthetic set's
    folder (:func:`synthetic_data_dir`)."""
    env = os.environ.get(DATA_ENV_VAR)
    if env:
        return Path(env).expanduser()
    return synthetic_data_dir()


#: The folder that holds the ``agn_lite`` package: the repository, for an editable install.
KIT_ROOT = Path(__file__).resolve().parents[1]
#: How runs store the embedded synthetic set as their data (what the shipped weights store).
EMBEDDED_DATA = "data/synthetic"


def synthetic_data_dir() -> Path:
    """The embedded synthetic set's folder: ``<repo>/data/synthetic`` for an editable install
    inside the repository, else ``~/.cache/agn_lite/synthetic`` (``$AGN_LITE_DATA`` aside)."""
    data = KIT_ROOT / "data"
    if data.is_dir() and (KIT_ROOT / "pyproject.toml").is_file() and os.access(data, os.W_OK):
        return data / "synthetic"
    cache = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(cache) / "agn_lite" / "synthetic"


def stored_data_path(data) -> str:
    """How a run stores its data folder so that it means the same from any working folder.

    The embedded synthetic set is stored as :data:`EMBEDDED_DATA` (wherever the kit is
    installed), any other folder as its absolute path.
    """
    path = Path(os.path.abspath(Path(data).expanduser()))
    return EMBEDDED_DATA if path.resolve() == synthetic_data_dir().resolve() else str(path)


def stored_data_dir(stored) -> Path:
    """The folder a run's stored data path names (:func:`stored_data_path`), from any working folder.

    Relative paths other than :data:`EMBEDDED_DATA` come from runs of older kits, which
    stored ``--data`` as given; they are read relative to the kit, where the kit's
    commands are meant to be run.
    """
    if stored == EMBEDDED_DATA:
        return synthetic_data_dir()
    path = Path(stored).expanduser()
    return path if path.is_absolute() else KIT_ROOT / path
