"""Issue 18, part A: nothing lost, nothing half-finished used, runs that mean the same from any folder.

Each test says which defect it covers. Kills are real (``SIGKILL`` by pid) where a
subprocess starts fast enough; training runs are interrupted in-process instead
(importing torch alone takes longer than a test may).
"""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from agn_lite.cli import main
from agn_lite.synthetic import dataset as synthetic_dataset
from agn_lite.synthetic import generate_dataset, read_marker

from .test_bad_inputs import TINY, snapshot

REPO = Path(__file__).resolve().parents[1]


def cli(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def one_error_line(code, err, *needles):
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and lines[0].startswith("error: "), err
    assert all(needle in lines[0] for needle in needles), lines[0]


# --- 2. a generation killed midway is never used as complete --------------------------------

KILLED_GENERATIONS = {  # what the command line's `synth` and the first-use generation call, started by pid
    "synth": "from agn_lite.synthetic import generate_dataset; generate_dataset({out!r}, n=60, progress=False)",
    "first-use": "from agn_lite.synthetic import ensure_dataset; ensure_dataset({out!r}, n=60, progress=False)",
}


@pytest.mark.parametrize("how", list(KILLED_GENERATIONS))
def test_a_killed_generation_leaves_no_half_set_and_is_cleaned(how, tmp_path, capsys):
    out = tmp_path / "set"
    env = os.environ | {"OMP_NUM_THREADS": "1"}
    code = KILLED_GENERATIONS[how].format(out=str(out))
    child = subprocess.Popen([sys.executable, "-c", code], cwd=REPO, env=env)
    try:
        deadline = time.monotonic() + 20
        while not list(tmp_path.glob(".set-partial-*/pcd0101r.png")):  # two images written: midway
            assert child.poll() is None and time.monotonic() < deadline, "the generation did not start"
            time.sleep(0.05)
    finally:
        os.kill(child.pid, signal.SIGKILL)
        child.wait()
    assert not out.exists()  # nothing that looks like a data folder
    assert len(list(tmp_path.glob(".set-partial-*"))) == 1  # only the hidden temporary folder
    assert cli(capsys, "synth", "--out", out, "--n", "2")[0] == 0  # no "files the generator did not write"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["set"]  # the leftover is gone
    assert read_marker(out)["n"] == 2 and len(list(out.glob("pcd*r.png"))) == 2


def _in_progress(folder: Path) -> None:
    """What a kill while a set is moved into an existing folder leaves: the "not complete" marker."""
    generate_dataset(folder, n=2, progress=False)
    (folder / "synthetic.json").write_text(json.dumps({"generator": "agn_lite.synthetic", "complete": False}))


def _legacy(folder: Path) -> None:
    """What a generation killed before this fix left: seed 0's first images, no objects.csv, no marker."""
    generate_dataset(folder, n=2, progress=False)
    (folder / "synthetic.json").unlink()
    (folder / "objects.csv").unlink()


@pytest.mark.parametrize("make", [_in_progress, _legacy], ids=["in-progress-marker", "older-kit"])
def test_a_half_generated_folder_is_refused_as_data_and_replaced_by_synth(make, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    make(tmp_path / "half")
    before = snapshot(tmp_path)
    for argv in (
        ["train", "--data", "half", *TINY, "--out", "run"],
        ["evaluate", "--checkpoint", REPO / "agn_lite/weights/fcn_rgb.pt", "--data", "half", "--subset", "all"],
        ["evaluate", "--checkpoint", REPO / "agn_lite/weights/fcn_rgb.pt", "--data", "half", "--subset", "test"],
    ):
        one_error_line(*cli(capsys, *argv)[::2], "--data", "half", "did not finish", "synth --out")
        assert snapshot(tmp_path) == before
    assert synthetic_dataset.ensure_dataset(tmp_path / "half", n=1, progress=False) == tmp_path / "half"
    assert read_marker(tmp_path / "half") == synthetic_dataset._marker(1, 0)  # regenerated, not used as is
    make(tmp_path / "again")
    assert cli(capsys, "synth", "--out", "again", "--n", "1")[0] == 0
    assert sorted(p.name for p in (tmp_path / "again").glob("pcd*r.png")) == ["pcd0100r.png"]


def test_the_older_kits_first_image_is_still_the_generators():
    # the fingerprint that recognises an older kit's half set: seed 0's pcd0100r.png of generator version 2
    import hashlib

    import cv2

    scene = synthetic_dataset.render_scene(0, 0)
    png = synthetic_dataset._encode(".png", cv2.cvtColor(scene.rgb, cv2.COLOR_RGB2BGR), synthetic_dataset._PNG_PARAMS)
    assert hashlib.sha256(png).hexdigest() == synthetic_dataset._LEGACY_FIRST_IMAGE


def test_synth_into_an_existing_folder_keeps_its_other_files(tmp_path, capsys):
    out = tmp_path / "set"
    out.mkdir()
    (out / "notes.txt").write_text("mine\n")
    assert cli(capsys, "synth", "--out", out, "--n", "2")[0] == 0
    assert cli(capsys, "synth", "--out", out, "--n", "1", "--seed", "3")[0] == 0  # an older set replaced
    assert sorted(p.name for p in out.iterdir()) == [
        "notes.txt",
        "objects.csv",
        "pcd0100cneg.txt",
        "pcd0100cpos.txt",
        "pcd0100d.tiff",
        "pcd0100r.png",
        "synthetic.json",
    ]
    assert read_marker(out)["seed"] == 3 and (out / "notes.txt").read_text() == "mine\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["set"]
