"""The harness's own test: its error check must catch what only a browser shows.

An exception raised in a widget callback appears in no cell: JupyterLab shows it only
in its Log Console. If ``assert_no_error_outputs`` missed it, the lesson tests would
pass with broken sliders. So this test runs a tiny notebook whose slider callback
raises, moves the slider, and expects the check to fail.
"""

import sys

import pytest
from jupyter_harness import (
    REPO_ROOT,
    assert_no_error_outputs,
    cell_outputs,
    find_cell,
    find_slider,
    move_slider,
    open_and_run,
)
from playwright.sync_api import expect

pytestmark = [pytest.mark.e2e, pytest.mark.slow]  # browser tests: the slow stage

BROKEN_SLIDER = """\
import os, sys
import ipywidgets as widgets

print("kernel:", sys.executable, "| quick:", os.environ.get("AGN_LITE_QUICK"))

def update(change):
    raise RuntimeError("deliberately broken callback")

slider = widgets.IntSlider(value=1, min=0, max=5, description="broken")
slider.observe(update, names="value")
slider
"""


def test_error_in_a_widget_callback_is_reported(page, jupyter_lab):
    import nbformat  # here, not at the top: the fast stage collects this file too (see test_notebooks.read)

    notebook = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell(BROKEN_SLIDER)])
    notebook.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    nbformat.write(notebook, jupyter_lab.root_dir / "broken_slider.ipynb")
    # JupyterLab serves a temporary folder, not the checkout
    assert REPO_ROOT not in jupyter_lab.root_dir.parents

    open_and_run(page, jupyter_lab, "broken_slider.ipynb")  # fine so far: the callback has not run
    # the kernel is the tests' own Python, in the lessons' quick mode
    expect(cell_outputs(find_cell(page, "import ipywidgets")).first).to_contain_text(
        f"kernel: {sys.executable} | quick: 1"
    )

    assert move_slider(page, find_slider(page, "broken"), +1) == "2"
    with pytest.raises(AssertionError, match=r"outside any cell(?s:.*)deliberately broken callback"):
        assert_no_error_outputs(page)
