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
    """Where the kit's data lives: ``$AGN_LITE_DATA``, else ``<repo>/data/synthetic`` for an
    editable install inside the repository, else ``~/.cache/agn_lite/synthetic``."""
    env = os.environ.get(DATA_ENV_VAR)
    if env:
        return Path(env).expanduser()
    repo = Path(__file__).resolve().parents[1]
    data = repo / "data"
    if data.is_dir() and (repo / "pyproject.toml").is_file() and os.access(data, os.W_OK):
        return data / "synthetic"
    cache = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(cache) / "agn_lite" / "synthetic"
