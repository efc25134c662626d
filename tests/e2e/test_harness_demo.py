"""Proves the e2e harness on a tiny notebook the test writes itself.

A FloatSlider "Jaccard threshold" (continuous_update=False) drives an HTML
label "accuracy: ..."; a second cell draws a figure with plt.imshow. The
test runs the notebook in a real JupyterLab in headless Chromium, moves the
slider, and checks that the label follows and that the figure is an <img>.

The negative tests make sure the checks bite: a callback that raises, and a
kernel that cannot import a module, must both make the same checks fail.
"""

from __future__ import annotations

import sys

import nbformat
import pytest
from jupyter_harness import (
    REPO_ROOT,
    assert_no_error_outputs,
    cell_outputs,
    copy_notebooks,
    find_cell,
    find_slider,
    move_slider,
    open_and_run,
    open_notebook,
    screenshot,
    set_slider_readout,
    slider_readout,
    widget_with_text,
)
from playwright.sync_api import expect

pytestmark = pytest.mark.e2e

WIDGET_CELL = '''\
import os, sys
import ipywidgets as widgets
from IPython.display import display
import agn_lite

print("kernel:", sys.executable, "| quick:", os.environ.get("AGN_LITE_QUICK"))

def accuracy_at(threshold):
    return 1.0 - 0.8 * threshold

slider = widgets.FloatSlider(value=0.25, min=0.0, max=1.0, step=0.05,
                             description="Jaccard threshold", continuous_update=False)
label = widgets.HTML()

def update(change=None):
    {broken}label.value = f"<b>accuracy: {{accuracy_at(slider.value):.2f}}</b>"

slider.observe(update, names="value")
update()
display(widgets.VBox([slider, label]))
'''

BROKEN = 'if change is not None:\n        raise RuntimeError("deliberately broken callback")\n    '

FIGURE_CELL = """\
import numpy as np
import matplotlib.pyplot as plt
heat = np.outer(np.hanning(48), np.hanning(48))
plt.figure(figsize=(3, 3))
plt.imshow(heat, cmap="viridis")
plt.title("attention map")
plt.show()
"""


def make_notebook(variant: str = "ok") -> nbformat.NotebookNode:
    widget_src = WIDGET_CELL.format(broken=BROKEN if variant == "broken_callback" else "")
    if variant == "import_error":
        widget_src = widget_src.replace("import agn_lite", "import agn_lite_does_not_exist")
    nb = nbformat.v4.new_notebook()
    nb.cells = [
        nbformat.v4.new_markdown_cell("# Harness demo\nA slider, a label and a figure."),
        nbformat.v4.new_code_cell(widget_src),
        nbformat.v4.new_code_cell(FIGURE_CELL),
    ]
    return nb


def exercise(page, lab, name: str, artifacts) -> None:
    """Everything test_lessons.py will do, on the demo notebook."""
    log_start = lab.log_offset()
    open_and_run(page, lab, name)  # open, Run All Cells, no error output

    # the kernel is the test's own Python, with AGN_LITE_QUICK=1
    out = cell_outputs(find_cell(page, "import ipywidgets")).first
    expect(out).to_contain_text(f"kernel: {sys.executable} | quick: 1")

    slider = find_slider(page, "Jaccard threshold")
    assert slider_readout(slider) == "0.25"
    expect(widget_with_text(page, "accuracy:")).to_have_text("accuracy: 0.80")

    assert move_slider(page, slider, +3) == "0.40"
    # a callback that raised shows up here (its traceback goes to no cell)
    assert_no_error_outputs(page)
    # the label must follow the slider (a broken observer leaves it at 0.80)
    expect(widget_with_text(page, "accuracy:")).to_have_text("accuracy: 0.68", timeout=10_000)
    assert move_slider(page, slider, -1) == "0.35"
    expect(widget_with_text(page, "accuracy:")).to_have_text("accuracy: 0.72", timeout=10_000)
    assert set_slider_readout(page, slider, 0.5) == "0.50"
    expect(widget_with_text(page, "accuracy:")).to_have_text("accuracy: 0.60", timeout=10_000)

    fig = cell_outputs(find_cell(page, "plt.imshow"))
    img = fig.locator("img").first
    expect(img).to_be_visible()
    assert img.evaluate("el => el.naturalWidth") > 50, "figure <img> did not load"

    assert_no_error_outputs(page)
    lab.assert_no_kernel_errors(since=log_start)
    screenshot(page, artifacts / "demo.png")


def test_demo_notebook_in_jupyterlab(page, jupyter_lab, e2e_artifacts):
    jupyter_lab.write_notebook("demo.ipynb", make_notebook("ok"))
    exercise(page, jupyter_lab, "demo.ipynb", e2e_artifacts)
    # JupyterLab served a temporary folder, not the checkout
    assert REPO_ROOT not in jupyter_lab.root_dir.parents


def test_copy_notebooks_leaves_the_originals_alone(tmp_path):
    """No browser needed: copies get kernelspec python3, the source is untouched."""
    src = tmp_path / "notebooks"
    (src / "solutions").mkdir(parents=True)
    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell("1 + 1")])
    nb.metadata["kernelspec"] = {"name": "some-other-kernel", "display_name": "X", "language": "python"}
    for path in (src / "a.ipynb", src / "solutions" / "b.ipynb"):
        nbformat.write(nb, str(path))
    before = {p: p.read_bytes() for p in src.rglob("*.ipynb")}
    dst = copy_notebooks(src, tmp_path / "copy" / "notebooks")
    assert {p: p.read_bytes() for p in src.rglob("*.ipynb")} == before
    for name in ("a.ipynb", "solutions/b.ipynb"):
        assert nbformat.read(str(dst / name), as_version=4).metadata.kernelspec.name == "python3"


@pytest.mark.parametrize("variant", ["broken_callback", "import_error"])
def test_demo_checks_catch_breakage(page, jupyter_lab, e2e_artifacts, variant):
    name = f"demo_{variant}.ipynb"
    jupyter_lab.write_notebook(name, make_notebook(variant))
    with pytest.raises(AssertionError) as info:
        exercise(page, jupyter_lab, name, e2e_artifacts)
    msg = str(info.value)
    if variant == "broken_callback":
        # the traceback that only the Log Console shows is reported ...
        assert "deliberately broken callback" in msg and "outside any cell" in msg, msg
        # ... and the label check alone would have failed too
        expect(widget_with_text(page, "accuracy:")).to_have_text("accuracy: 0.80")
    else:
        assert "stopped on an error" in msg and "ModuleNotFoundError" in msg, msg
    screenshot(page, e2e_artifacts / f"{variant}.png")


def test_unrendered_widget_is_an_error(page, jupyter_lab):
    """A widget output the widget manager cannot render must be reported.

    Stored widget outputs of a notebook opened without running it (untrusted:
    shown as their text/plain repr; trusted: "Error displaying widget: model
    not found") must not look like a success.
    """
    nb = nbformat.v4.new_notebook()
    cell = nbformat.v4.new_code_cell("slider")
    cell.outputs = [
        nbformat.v4.new_output(
            "display_data",
            data={
                "application/vnd.jupyter.widget-view+json": {
                    "model_id": "0123456789abcdef0123456789abcdef",
                    "version_major": 2,
                    "version_minor": 0,
                },
                "text/plain": "FloatSlider(value=0.25, description='Jaccard threshold')",
            },
        )
    ]
    nb.cells = [cell]
    jupyter_lab.write_notebook("stale.ipynb", nb)
    open_notebook(page, jupyter_lab.base_url, jupyter_lab.token, "stale.ipynb")
    expect(cell_outputs(find_cell(page, "slider")).first).to_contain_text("FloatSlider")
    with pytest.raises(AssertionError, match="widget shown as plain text|Error displaying widget|model not found"):
        assert_no_error_outputs(page)
