"""Issue 18, part A: nothing lost, nothing half-finished used, runs that mean the same from any folder.

Each test says which defect it covers. Kills are real (``SIGKILL`` by pid) where a
subprocess starts fast enough; training runs are interrupted in-process instead
(importing torch alone takes longer than a test may).
"""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import agn_lite.environment as environment_module
import agn_lite.fit as fit_module
import agn_lite.training.train as train_module
from agn_lite.checkpoint import read_checkpoint, save_checkpoint
from agn_lite.commands.cli import main
from agn_lite.errors import InputError
from agn_lite.models import build_model
from agn_lite.synthetic import dataset as synthetic_dataset
from agn_lite.synthetic import generate_dataset, read_marker
from agn_lite.training.train import TrainConfig, train

from .test_bad_inputs import API_TINY, TINY, _samples, snapshot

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
    (tmp_path / ".set-partial-999999999-x").mkdir()  # a killed generation's, beside a complete set
    synthetic_dataset.ensure_dataset(out, n=2, progress=False)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["set"]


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
    import hashlib

    monkeypatch.chdir(tmp_path)
    make(tmp_path / "half")
    if make is _legacy:  # this generator's first image stands in for version 2's (which it no longer draws)
        first = hashlib.sha256((tmp_path / "half" / "pcd0100r.png").read_bytes()).hexdigest()
        monkeypatch.setattr(synthetic_dataset, "_LEGACY_FIRST_IMAGE", first)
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


# --- 1. --overwrite checks everything first and loses nothing -----------------------------


@pytest.fixture(scope="module")
def bench(tmp_path_factory):
    """A finished run in ``run`` beside its data, checkpoints of other kinds, a fold's best.pt; cwd-relative."""
    w = tmp_path_factory.mktemp("overwrite")
    data = _samples(w / "data", 12)
    train(TrainConfig(data=str(data), **API_TINY), w / "run", progress=False)
    save_checkpoint(w / "rgbd.pt", build_model("fcn", "rgbd"), {"model": "fcn", "input": "rgbd"})
    save_checkpoint(w / "agn.pt", build_model("agn"), {"model": "agn", "input": "rgb"})
    (w / "cv" / "fold2").mkdir(parents=True)
    shutil.copy(w / "run" / "best.pt", w / "cv" / "fold2" / "best.pt")
    return w


OVERWRITE = ["train", "--data", "data", *TINY, "--out", "run", "--overwrite"]
OVERWRITE_MISTAKES = [  # (case, extra argv, what the one line says): each after the old run would have gone
    ("data-typo", ["--data", "dta"], ["data folder not found", "dta"]),
    ("init-own-last-pt", ["--init", "run/last.pt"], ["--init", "run/last.pt", "this command writes"]),
    ("init-own-best-pt", ["--init", "./run/best.pt"], ["--init", "best.pt", "this command writes"]),
    ("init-other-input", ["--init", "rgbd.pt"], ["rgbd.pt", "rgbd input", "'rgb' was expected"]),
    ("init-other-model", ["--init", "agn.pt"], ["agn.pt", "agn model", "'fcn' was expected"]),
    ("init-missing", ["--init", "nowhere.pt"], ["--init not found", "nowhere.pt"]),
    ("test-fraction-folds", ["--folds", "3"], ["--test-fraction", "--folds"]),
    ("data-without-samples", ["--data", "run"], ["no Cornell-format samples", "run"]),
]


@pytest.mark.parametrize("extra,needles", [c[1:] for c in OVERWRITE_MISTAKES], ids=[c[0] for c in OVERWRITE_MISTAKES])
def test_overwrite_checks_everything_before_the_old_run_is_touched(bench, monkeypatch, capsys, extra, needles):
    monkeypatch.chdir(bench)
    before = snapshot(bench)
    one_error_line(*cli(capsys, *OVERWRITE, *extra)[::2], *needles)
    assert snapshot(bench) == before  # the old run is there, byte for byte


def test_overwrite_refuses_another_folds_best_pt_as_init(bench, monkeypatch, capsys):
    monkeypatch.chdir(bench)
    before = snapshot(bench)
    argv = ["train", "--data", "data", *TINY[:-4], "--folds", "3", "--out", "cv", "--overwrite"]
    one_error_line(*cli(capsys, *argv, "--init", "cv/fold2/best.pt")[::2], "--init", "fold2", "this command writes")
    assert snapshot(bench) == before


def test_a_replacement_that_fails_before_its_first_checkpoint_gives_the_old_run_back(bench, tmp_path, monkeypatch):
    shutil.copytree(bench / "run", tmp_path / "run")
    before = snapshot(tmp_path)

    def interrupted(*args):
        assert not (tmp_path / "run" / "last.pt").exists()  # moved aside only now, every check passed
        raise KeyboardInterrupt

    monkeypatch.setattr(fit_module, "training_step", interrupted)
    config = TrainConfig(data=str(bench / "data"), **API_TINY | {"seed": 1})
    with pytest.raises(KeyboardInterrupt):
        train(config, tmp_path / "run", overwrite=True, progress=False)
    assert snapshot(tmp_path) == before
    monkeypatch.undo()
    train(config, tmp_path / "run", overwrite=True, progress=False)  # and a replacement that succeeds
    assert sorted(p.name for p in (tmp_path / "run").iterdir()) == ["best.pt", "history.json", "last.pt"]
    assert read_checkpoint(tmp_path / "run" / "last.pt")["config"]["seed"] == 1


def test_a_replacement_killed_before_its_first_checkpoint_is_undone_by_the_next_run(bench, tmp_path, capsys):
    run = tmp_path / "run"
    shutil.copytree(bench / "run", run)
    before = snapshot(tmp_path)
    (run / ".replaced-run").mkdir()  # what kill -9 during the first epoch of an --overwrite leaves
    for name in ("best.pt", "last.pt", "history.json"):
        os.replace(run / name, run / ".replaced-run" / name)
    one_error_line(*cli(capsys, "train", "--data", bench / "data", *TINY, "--out", run)[::2], "already holds")
    assert snapshot(tmp_path) == before


# --- 3. runs mean the same from any working folder -------------------------------------------


def test_a_run_is_evaluated_on_its_own_data_from_any_folder(tiny_dataset_copy, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert cli(capsys, "train", "--data", "tiny", *TINY, "--out", "run")[0] == 0  # --data relative
    assert read_checkpoint(tmp_path / "run" / "best.pt")["config"]["data"] == str(tiny_dataset_copy)  # stored absolute
    (tmp_path / "notebooks").mkdir()
    monkeypatch.chdir(tmp_path / "notebooks")
    code, out, _ = cli(capsys, "evaluate", "--checkpoint", "../run/best.pt", "--json")
    result = json.loads(out)
    assert code == 0 and result["subset"] == "test" and result["n_images"] == 2  # its 2 test images, not all 12
    assert "test split of the checkpoint's run" in result["split"]
    os.rename(tiny_dataset_copy, tmp_path / "moved")
    before = snapshot(tmp_path)
    one_error_line(*cli(capsys, "evaluate", "--checkpoint", "../run/best.pt")[::2], "tiny", "not found", "--data")
    assert snapshot(tmp_path) == before


def test_stored_data_paths(tmp_path, monkeypatch):
    monkeypatch.setenv("AGN_LITE_DATA", str(tmp_path))  # the user's own data does not change what runs mean
    monkeypatch.chdir(tmp_path)
    embedded = environment_module.synthetic_data_dir()
    assert environment_module.stored_data_path(embedded) == "data/synthetic"  # what the shipped weights store
    assert environment_module.stored_data_dir("data/synthetic") == embedded
    assert environment_module.stored_data_path("x") == str(tmp_path / "x")
    assert environment_module.stored_data_dir("runs/old") == environment_module.KIT_ROOT / "runs/old"  # older kits
    synthetic = [p for p in (REPO / "agn_lite" / "weights").glob("*.pt") if p.stem != "agn_real_rgb"]
    assert {read_checkpoint(p)["config"]["data"] for p in synthetic} == {"data/synthetic"}
    real = read_checkpoint(REPO / "agn_lite" / "weights" / "agn_real_rgb.pt")["config"]["data"]
    assert real == "../shared/data/cornell-sample"  # beside the kit, as laid out for the course (not shipped)


def test_the_shipped_weights_score_their_50_test_images_from_any_folder(tmp_path, monkeypatch, capsys):
    if read_marker(environment_module.synthetic_data_dir()) != synthetic_dataset._marker(500, 0):
        pytest.skip("the default synthetic set is not generated (python -m agn_lite synth --out data/synthetic)")
    monkeypatch.chdir(tmp_path)
    code, out, _ = cli(capsys, "evaluate", "--checkpoint", REPO / "agn_lite/weights/fcn_rgb.pt", "--json")
    assert code == 0 and json.loads(out)["n_images"] == 50


def test_an_old_relative_data_path_that_is_gone_is_refused(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    save_checkpoint(tmp_path / "old.pt", build_model("fcn"), {"model": "fcn", "input": "rgb", "data": "gone/set"})
    one_error_line(*cli(capsys, "evaluate", "--checkpoint", "old.pt")[::2], "old.pt", "gone/set", "not found")


# --- 4. --resume continues every unfinished fold --------------------------------------------


def test_resume_finishes_a_cross_validation_killed_mid_fold(tiny_dataset, tmp_path, monkeypatch, capsys):
    argv = ["train", "--data", tiny_dataset, "--model", "fcn", "--batches-per-epoch", "1", "--batch-size", "2"]
    argv += ["--epochs", "2", "--val-fraction", "0.2", "--folds", "3", "--out", tmp_path / "cv"]
    steps = []
    real_step = fit_module.training_step

    def killed_in_fold2(*args):
        steps.append(1)
        if len(steps) == 4:  # fold 1 done, fold 2 has epoch 1
            raise KeyboardInterrupt
        return real_step(*args)

    monkeypatch.setattr(fit_module, "training_step", killed_in_fold2)
    assert cli(capsys, *argv)[0] == 130
    monkeypatch.undo()
    before = snapshot(tmp_path)
    one_error_line(*cli(capsys, *argv)[::2], "2 of the 3 folds", "fold1, fold2", "--resume")
    assert snapshot(tmp_path) == before
    code, out, _ = cli(capsys, *argv, "--resume")
    assert code == 0 and "fold 2 of 3" in out and "fold 3 of 3" in out, out
    for k in (1, 2, 3):
        assert read_checkpoint(tmp_path / "cv" / f"fold{k}" / "last.pt")["epoch"] == 2


# --- 5. minor ---------------------------------------------------------------------------------


def test_an_init_of_the_wrong_kind_is_found_before_any_image_is_read(bench, tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(train_module, "make_splits", lambda *a, **k: pytest.fail("the data was read first"))
    config = TrainConfig(data=str(bench / "data"), init=str(bench / "rgbd.pt"), **API_TINY)
    with pytest.raises(InputError, match="rgbd input"):
        train(config, tmp_path / "run", progress=False)
    one_error_line(*cli(capsys, *OVERWRITE[:-3], "--out", tmp_path / "r", "--init", bench / "agn.pt")[::2], "agn.pt")


def test_too_many_folds_are_refused_before_fold_1_starts(tiny_dataset, tmp_path, capsys):
    argv = [
        "train",
        "--data",
        tiny_dataset,
        "--model",
        "fcn",
        "--epochs",
        "1",
        "--folds",
        "13",
        "--out",
        tmp_path / "cv",
    ]
    code, out, err = cli(capsys, *argv)
    one_error_line(code, err, "--folds 13", "12 samples", "at most --folds 12")
    assert "fold 1" not in out and list(tmp_path.iterdir()) == []  # nothing written


def test_resume_accepts_the_same_init_as_an_absolute_path(bench, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    shutil.copy(bench / "run" / "best.pt", tmp_path / "init.pt")
    argv = ["train", "--data", bench / "data", *TINY, "--schedule", "constant", "--out", "run"]
    assert cli(capsys, *argv, "--init", "init.pt")[0] == 0
    code, _, err = cli(capsys, *argv, "--init", tmp_path / "init.pt", "--epochs", "2", "--resume")
    assert code == 0, err
    assert read_checkpoint(tmp_path / "run" / "last.pt")["epoch"] == 2


def test_a_full_disk_never_splits_best_pt_from_history_json(bench, tmp_path, monkeypatch):
    real_writer = train_module.json_writer

    def disk_full_at_epoch_2(history):
        if len(history["epochs"]) == 2:

            def write(f):
                raise OSError(28, "No space left on device")

            return write
        return real_writer(history)

    monkeypatch.setattr(train_module, "json_writer", disk_full_at_epoch_2)
    monkeypatch.setattr(train_module, "_better", lambda a, b: True)  # epoch 2 is a new best.pt
    with pytest.raises(InputError, match="No space left"):
        config = TrainConfig(data=str(bench / "data"), **API_TINY | {"epochs": 3, "select": "validation"})
        train(config, tmp_path / "run", progress=False)
    run = tmp_path / "run"
    history = json.loads((run / "history.json").read_text())
    assert history["best_epoch"] == read_checkpoint(run / "best.pt")["epoch"] == 1
    assert read_checkpoint(run / "last.pt")["epoch"] == 1
    assert sorted(p.name for p in run.iterdir()) == ["best.pt", "history.json", "last.pt"]  # no temporary file
