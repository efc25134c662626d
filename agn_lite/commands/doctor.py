"""``agn_lite.doctor()`` / ``python -m agn_lite doctor``: why don't my sliders show, what is missing?

Standard library only at import time: it is the command for broken environments, so it
must run where numpy, OpenCV or torch cannot be imported, and say which.

Widgets fail when the kernel's ``ipywidgets`` and the front end's
``jupyterlab_widgets`` do not match, when the notebook runs in a kernel from another
environment, or in editors that render widgets their own way (VS Code).
"""

from __future__ import annotations

import importlib.metadata
import sys

PACKAGES = (
    "agn-lite",
    "ipywidgets",
    "jupyterlab_widgets",
    "widgetsnbextension",
    "jupyterlab",
    "ipykernel",
    "torch",
    "numpy",
    "opencv-python-headless",
    "matplotlib",
    "shapely",
)

ADVICE = """\
If sliders do not appear ("Error displaying widget: model not found", or nothing at all):
  1. Open the notebooks with this environment's JupyterLab:  python -m jupyter lab notebooks/
     and pick the kernel of this environment (its Python is shown above).
  2. ipywidgets 8 needs jupyterlab_widgets 3 in the SAME environment as JupyterLab:
       python -m pip install -r environment.txt
     then restart JupyterLab and reload the browser tab.
  3. VS Code: install the "Jupyter" extension, select this environment's Python as the
     kernel, and reload the window. If widgets still fail, use JupyterLab.
  Without widgets each explorer shows its one figure as a plain image instead (as last
  drawn): the lesson still reads, but nothing moves."""


#: The modules the kit imports, with the package that provides each: doctor tries to import them,
#: since a package can be listed as installed and still fail to import (a broken or half-removed install).
MODULES = {
    "numpy": "numpy",
    "cv2": "opencv-python-headless",
    "torch": "torch",
    "matplotlib": "matplotlib",
    "shapely": "shapely",
    "ipywidgets": "ipywidgets",
}


def versions() -> dict[str, str]:
    """Installed version of each package that matters for the lessons ('missing' if absent)."""
    found = {}
    for name in PACKAGES:
        try:
            found[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            found[name] = "missing"
    return found


def problems(found: dict[str, str]) -> list[str]:
    """Known-bad combinations in ``found`` (as returned by :func:`versions`)."""
    issues = [
        f"{name} is not installed"
        for name in ("ipywidgets", "jupyterlab_widgets", "torch")
        if found.get(name) == "missing"
    ]
    widgets, lab_widgets = found.get("ipywidgets", "missing"), found.get("jupyterlab_widgets", "missing")
    if "missing" not in (widgets, lab_widgets) and widgets.split(".")[0] == "8" and lab_widgets.split(".")[0] != "3":
        issues.append(f"ipywidgets {widgets} needs jupyterlab_widgets 3.x, found {lab_widgets}")
    return issues


def import_problems() -> list[str]:
    """One line per module of :data:`MODULES` that cannot be imported, with what to install."""
    issues = []
    for module, package in MODULES.items():
        try:
            importlib.import_module(module)
        except Exception as e:  # ImportError, or whatever a broken package raises while loading
            issues.append(f"cannot import {module} ({type(e).__name__}: {e}): python -m pip install {package}")
    return issues


def doctor() -> bool:
    """Print versions, the Python in use and advice; return True when nothing looks wrong. Notebook 01."""
    found = versions()
    print(f"python      {sys.version.split()[0]}  ({sys.executable})")
    for name, version in found.items():
        print(f"{name:22s} {version}")
    try:
        import torch

        print(
            f"torch device: {'cuda (' + torch.cuda.get_device_name() + ')' if torch.cuda.is_available() else 'cpu'}"
            f", {torch.get_num_threads()} threads"
        )
    except Exception:  # reported below with the other modules that cannot be imported
        pass
    issues = import_problems() + problems(found)
    for issue in issues:
        print(f"PROBLEM: {issue}")
    print("\n" + ADVICE)
    return not issues
