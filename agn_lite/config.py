"""Kit-wide settings read from the environment (notebooks 01-05).

* ``AGN_LITE_QUICK=1`` -- quick mode: fewer epochs and images, so every notebook runs in
  under a minute (CI uses it). Lesson values stay as written; only loop sizes shrink.
* ``AGN_LITE_DATA=/path/to/cornell`` -- use a real Cornell download (or any
  Cornell-format folder) instead of the embedded synthetic set.
"""

from __future__ import annotations

import os


def quick_mode() -> bool:
    """True when the environment variable ``AGN_LITE_QUICK`` is set to 1/true/yes."""
    return os.environ.get("AGN_LITE_QUICK", "").strip().lower() in ("1", "true", "yes")


def quick(normal, quick_value):
    """``quick_value`` in quick mode, else ``normal``: e.g. ``epochs = quick(30, 2)``."""
    return quick_value if quick_mode() else normal
