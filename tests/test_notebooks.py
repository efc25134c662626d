"""The lessons: committed clean, shaped like lessons, and running top to bottom in quick mode.

The execution test runs each notebook headless with nbclient, as CI does: a fresh kernel,
``AGN_LITE_QUICK=1``, a temporary copy (so the committed notebooks stay stripped and
``runs/`` folders land in the temporary folder), a timeout per cell. It fails on any
error output and checks that each notebook drew figures (image/png outputs). Lessons 04
and 05 are left to the browser test when it runs in the same session (it runs them top
to bottom in JupyterLab: see ``tests/e2e/conftest.py``), so no lesson runs twice.
"""

from __future__ import annotations

import json
import os
import shutil
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
NOTEBOOK_DIR = REPO / "notebooks"
NOTEBOOKS = sorted(NOTEBOOK_DIR.glob("[0-9][0-9]_*.ipynb"))
EXPECTED = ["01_grasp_representation", "02_grasp_maps", "03_fcn_vs_attention", "04_attention_maps", "05_evaluation"]
CELL_TIMEOUT = 300  # seconds per cell; quick mode needs a few
QUICK_BUDGET = 120  # seconds per notebook in quick mode (the target is 60 s on 2 cores)


def ids(paths):
    return [p.stem for p in paths]


def read(path: Path) -> dict:
    """A notebook as plain JSON, each cell's source one string.

    The fast tests read notebooks this way: nbformat imports jsonschema, whose URI grammar
    takes about 3 s to build, in every test process that imports it.
    """
    nb = json.loads(path.read_text(encoding="utf-8"))
    for cell in nb["cells"]:
        cell["source"] = "".join(cell["source"])  # a list of lines, or one string: joined either way
    return nb


def test_the_five_lessons_are_there():
    assert [p.stem for p in NOTEBOOKS] == EXPECTED
    for name in EXPECTED:
        assert (NOTEBOOK_DIR / "solutions" / f"{name}.py").is_file(), f"no solutions for {name}"


@pytest.mark.slow  # in the stage that imports nbformat anyway, to run the lessons
def test_the_lessons_are_valid_notebooks():
    import nbformat  # here, not at the top (see read)

    for path in NOTEBOOKS:
        nbformat.validate(nbformat.read(path, as_version=4))


@pytest.mark.parametrize("path", NOTEBOOKS, ids=ids(NOTEBOOKS))
def test_committed_without_outputs(path):
    nb = read(path)
    for i, cell in enumerate(nb["cells"]):
        if cell["cell_type"] == "code":
            assert cell["outputs"] == [], f"{path.name} cell {i} has outputs: strip them before committing"
            assert cell["execution_count"] is None, f"{path.name} cell {i} has an execution count"
    assert "widgets" not in nb["metadata"], f"{path.name} stores widget state in its metadata"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=ids(NOTEBOOKS))
def test_shaped_like_a_lesson(path):
    cells = read(path)["cells"]
    code = [c["source"] for c in cells if c["cell_type"] == "code"]
    assert 10 <= len(code) <= 25, f"{path.name} has {len(code)} code cells (10-25 expected)"
    first = cells[0]
    assert first["cell_type"] == "markdown"
    text = first["source"]
    body = text.split("\n", 1)[1].lstrip() if text.startswith("#") else text
    assert body.startswith("**Learning objectives"), f"{path.name} must start with its learning objectives"
    assert "Estimated time" in text and "AGN_LITE_DATA" in text
    markdown = "\n".join(c["source"] for c in cells if c["cell_type"] == "markdown")
    assert "## Summary" in markdown and "## Exercises" in markdown
    assert "exercises.check_" in "\n".join(code), "at least one self-checked exercise"
    for source in code:  # notebooks call the package; they define no helpers except the exercises' stubs
        for line in source.splitlines():
            if line.startswith("def "):
                assert "raise NotImplementedError" in source, f"{path.name}: helper code belongs in agn_lite"


def test_doctor_is_mentioned_in_the_first_lesson():
    cells = read(NOTEBOOK_DIR / "01_grasp_representation.ipynb")["cells"]
    assert "doctor()" in cells[0]["source"] and "doctor" in cells[1]["source"]


def execute(path: Path, workdir: Path, monkeypatch, replace: tuple[str, str] | None = None):
    """Run a copy of ``path`` in ``workdir`` on a fresh kernel of *this* Python, in quick mode.

    ``replace=(old, new)`` edits the copy's code first (e.g. to take a lesson's other path).
    """
    import nbformat  # here, not at the top (see read)
    from nbclient import NotebookClient

    # A private kernelspec "python3" pointing at this interpreter: a system-wide python3
    # kernel from another environment must not be picked up. JUPYTER_PATH is searched first.
    spec = workdir / "jupyter" / "kernels" / "python3"
    spec.mkdir(parents=True)
    (spec / "kernel.json").write_text(
        json.dumps(
            {
                "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
                "display_name": "Python 3 (ipykernel)",
                "language": "python",
            }
        )
    )
    monkeypatch.setenv("JUPYTER_PATH", str(workdir / "jupyter"))
    monkeypatch.setenv("AGN_LITE_QUICK", "1")  # the kernel inherits this process's environment
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(filter(None, [os.environ.get("PYTHONPATH"), str(REPO)])))
    shutil.copy(path, workdir / path.name)
    nb = nbformat.read(workdir / path.name, as_version=4)
    if replace:
        edited = [c for c in nb.cells if c.cell_type == "code" and replace[0] in c.source]
        assert edited, f"{path.name}: no code cell contains {replace[0]!r}"
        for cell in edited:
            cell.source = cell.source.replace(*replace)
    client = NotebookClient(
        nb, timeout=CELL_TIMEOUT, kernel_name="python3", resources={"metadata": {"path": str(workdir)}}
    )
    start = time.perf_counter()
    client.execute()
    return nb, time.perf_counter() - start


@pytest.mark.slow
@pytest.mark.parametrize(
    "path, replace",
    [(path, None) for path in NOTEBOOKS]
    + [(NOTEBOOK_DIR / "03_fcn_vs_attention.ipynb", ("TRAIN = False", "TRAIN = True"))],
    ids=ids(NOTEBOOKS) + ["03-training-path"],
)
def test_runs_top_to_bottom_in_quick_mode(path, replace, tmp_path, monkeypatch, synthetic_data):
    nb, seconds = execute(path, tmp_path, monkeypatch, replace)
    images, errors, warnings = 0, [], []
    for i, cell in enumerate(nb.cells):
        for output in cell.get("outputs", []):
            if output.output_type == "error":
                errors.append(f"cell {i}: {output.ename}: {output.evalue}")
            if output.output_type == "stream" and output.name == "stderr" and "Warning" in output.text:
                warnings.append(f"cell {i}: {output.text.strip()[:300]}")
            images += "image/png" in output.get("data", {})
    assert not errors, "\n".join(errors)
    assert not warnings, "warnings in the outputs:\n" + "\n".join(warnings)
    assert images >= 2, f"{path.name} drew {images} figure(s)"
    assert seconds < QUICK_BUDGET, f"{path.name} took {seconds:.0f} s in quick mode"
