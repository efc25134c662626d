"""AGN-lite: a teaching kit for the Attention Grasping Network.

Import it as ``import agn_lite as agn``. Geometry, file formats, maps and the metric
are pure numpy (``grasp``, ``cornell``, ``maps``, ``metrics``); torch is imported only by
the modules that need it (``data``, ``models``, ``training`` ...), so the geometry lessons
start instantly.
"""

__version__ = "0.1.0"

from .commands.doctor import doctor  # noqa: F401  (stdlib only: `agn_lite.doctor()` when sliders do not show)
