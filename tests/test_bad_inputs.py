"""Bad inputs and faults: one clear line, exit status 2, no traceback, nothing changed, nothing lost.

The table runs every command on a shared, module-wide folder of good and broken
files and checks, for each case, that exactly one stderr line names the flag or file
and says what was expected, and that no file in the folder was created, changed or
removed. The fault tests after it cover the data-loss cases of issue 10.
"""

import hashlib
import json
import math
import os
import shutil
import socket
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

import agn_lite.checkpoint as checkpoint_module
import agn_lite.checks as checks_module
import agn_lite.fit as fit_module
import agn_lite.training.train as train_module
from agn_lite.checkpoint import FORMAT, load_model, read_checkpoint, save_checkpoint, write_json
from agn_lite.commands.cli import main
from agn_lite.cornell import load_rgb
from agn_lite.data import preprocess
from agn_lite.errors import InputError
from agn_lite.evaluate import evaluate_model
from agn_lite.grasp import Grasp, GraspRectangle, load_cornell_rectangles, load_jacquard_grasps
from agn_lite.inference import GraspDetector
from agn_lite.maps import MIN_WIDTH, decode, detect_grasps
from agn_lite.metrics import iou, is_correct, point_correct
from agn_lite.models import build_model
from agn_lite.synthetic import generate_dataset
from agn_lite.training.runs import LOCK_NAME
from agn_lite.training.train import TrainConfig, train

from .samples import write_sample

SPLIT = ["--test-fraction", "0.2", "--val-fraction", "0.2"]
TINY = ["--model", "fcn", "--epochs", "1", "--batches-per-epoch", "1", "--batch-size", "2", *SPLIT]
TRAIN = ["train", "--data", "data", *TINY]  # + --out
API_TINY = dict(model="fcn", epochs=1, batches_per_epoch=1, batch_size=2, test_fraction=0.2, val_fraction=0.2)


class Unsafe:
    """Pickled into a checkpoint: a weights_only load must refuse it (it could be any code)."""


def _samples(folder: Path, n: int, depth: bool = False) -> Path:
    folder.mkdir()
    rng = np.random.default_rng(len(folder.name))
    for i in range(n):
        grasp = Grasp(rng.uniform(250, 390), rng.uniform(190, 290), rng.uniform(-1.5, 1.5), 50, 25)
        write_sample(folder, f"{100 + i:04d}", [grasp], depth=depth)
    return folder


def _checkpoint(path: Path, payload: dict) -> None:
    torch.save(payload, path)


@pytest.fixture(scope="module")
def world(tmp_path_factory) -> Path:
    """Good and broken inputs side by side; commands run inside it (relative paths)."""
    w = tmp_path_factory.mktemp("world")
    data = _samples(w / "data", 12)  # RGB only: small files, and a depth-less folder for --input depth
    _samples(w / "two", 2)
    (w / "empty").mkdir()
    _samples(w / "corrupt", 4)  # two broken, so one is in the training or validation split whatever the seed
    for name in ("pcd0101r.png", "pcd0102r.png"):
        (w / "corrupt" / name).write_bytes(b"")
    for label in _samples(w / "badlabel", 4).glob("*cpos.txt"):
        label.write_text("1 1\n5 1\n5 3\n1 3\n7 7\n")
    (_samples(w / "badobjects", 4) / "objects.csv").write_text("image,name\n0100,mug\n")
    (_samples(w / "oneobject", 4) / "objects.csv").write_text(
        "id,object\n" + "".join(f"{100 + i:04d},mug\n" for i in range(4))
    )
    train(TrainConfig(data=str(data), **API_TINY), w / "run", progress=False)
    (w / "bestonly").mkdir()
    shutil.copy(w / "run" / "best.pt", w / "bestonly" / "last.pt")

    image = np.full((48, 64, 3), 120, np.uint8)
    cv2.rectangle(image, (20, 15), (40, 30), (250, 250, 250), -1)
    cv2.imwrite(str(w / "img.png"), image)
    cv2.imwrite(str(w / "existing.png"), image)
    cv2.imwrite(str(w / "depth.tiff"), np.full((48, 64), 0.6, np.float32))
    cv2.imwrite(str(w / "depth_small.tiff"), np.full((40, 48), 0.6, np.float32))
    png = (w / "img.png").read_bytes()
    (w / "trunc.png").write_bytes(png[: len(png) // 2])
    (w / "empty.png").write_bytes(b"")
    (w / "garbage.png").write_bytes(b"\x89PNG not really")
    (w / "notes.txt").write_text("not a folder\n")
    (w / "jacquard_grasps.txt").write_text("100;50;30;0;20\n")

    fcn, config = build_model("fcn"), {"model": "fcn", "input": "rgb", "data": str(data)}
    save_checkpoint(w / "fcn.pt", fcn, config)
    save_checkpoint(w / "fcn_copy.pt", fcn, config | {"seed": 7})  # the same weights under another name
    save_checkpoint(w / "rgbd.pt", build_model("fcn", "rgbd"), {"model": "fcn", "input": "rgbd"})
    save_checkpoint(w / "misfit.pt", fcn, {"model": "agn", "input": "rgb"})
    nan = build_model("fcn")
    with torch.no_grad():
        next(nan.parameters()).fill_(float("nan"))
    save_checkpoint(w / "nan.pt", nan, config)
    state = fcn.state_dict()
    (w / "empty.pt").write_bytes(b"")
    (w / "garbage.pt").write_bytes(b"101\n")
    good = (w / "fcn.pt").read_bytes()
    (w / "trunc.pt").write_bytes(good[: len(good) // 2])
    _checkpoint(w / "pickled.pt", {"format": FORMAT, "config": config, "state_dict": state, "x": Unsafe()})
    _checkpoint(w / "bare.pt", state)
    _checkpoint(w / "noconfig.pt", {"format": FORMAT, "state_dict": state})
    _checkpoint(w / "configlist.pt", {"format": FORMAT, "config": ["fcn"], "state_dict": state})
    _checkpoint(w / "nostate.pt", {"format": FORMAT, "config": config})
    _checkpoint(
        w / "badmodel.pt", {"format": FORMAT, "config": {"model": "resnet", "input": "rgb"}, "state_dict": state}
    )
    _checkpoint(w / "noinput.pt", {"format": FORMAT, "config": {"model": "fcn"}, "state_dict": state})
    return w


def snapshot(folder: Path) -> dict:
    """Every file (by content hash) and folder under ``folder``: any change shows as a difference."""
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else "dir"
        for p in sorted(folder.rglob("*"))
    }


# (case id, argv, what the one error line must contain)
CLI_CASES = [
    ("synth-out-file", ["synth", "--out", "notes.txt", "--n", "1"], ["--out", "notes.txt", "is a file"]),
    ("synth-out-under-file", ["synth", "--out", "notes.txt/set"], ["--out", "cannot be made"]),
    ("synth-n-0", ["synth", "--out", "new", "--n", "0"], ["--n", "whole number >= 1"]),
    ("synth-n-negative", ["synth", "--out", "new", "--n", "-4"], ["--n", "got -4"]),
    ("synth-n-text", ["synth", "--out", "new", "--n", "two"], ["--n", "invalid int"]),
    ("synth-seed-negative", ["synth", "--out", "new", "--seed", "-1"], ["--seed", "from 0"]),
    ("synth-out-empty", ["synth", "--out", "", "--n", "1"], ["--out", "empty string"]),
    ("synth-foreign-folder", ["synth", "--out", "data", "--n", "1"], ["data", "did not write"]),
    ("train-epochs-0", [*TRAIN, "--out", "new", "--epochs", "0"], ["--epochs", "whole number >= 1"]),
    ("train-epochs-negative", [*TRAIN, "--out", "new", "--epochs", "-3"], ["--epochs", "got -3"]),
    ("train-batch-0", [*TRAIN, "--out", "new", "--batch-size", "0"], ["--batch-size", ">= 1"]),
    ("train-batch-negative", [*TRAIN, "--out", "new", "--batch-size", "-2"], ["--batch-size", ">= 1"]),
    ("train-batches-0", [*TRAIN, "--out", "new", "--batches-per-epoch", "0"], ["--batches-per-epoch", ">= 1"]),
    ("train-batches-negative", [*TRAIN, "--out", "new", "--batches-per-epoch", "-1"], ["--batches-per-epoch"]),
    ("train-lr-negative", [*TRAIN, "--out", "new", "--lr", "-0.1"], ["--lr", "above 0"]),
    ("train-lr-nan", [*TRAIN, "--out", "new", "--lr", "nan"], ["--lr", "above 0"]),
    ("train-lr-inf", [*TRAIN, "--out", "new", "--lr", "inf"], ["--lr", "above 0"]),
    ("train-positive-weight", [*TRAIN, "--out", "new", "--positive-weight", "-1"], ["--positive-weight"]),
    (
        "train-test-fraction-negative",
        [*TRAIN, "--out", "new", "--test-fraction", "-0.1"],
        ["--test-fraction", "between"],
    ),
    ("train-val-fraction-big", [*TRAIN, "--out", "new", "--val-fraction", "1.5"], ["--val-fraction", "between"]),
    ("train-test-fraction-all", [*TRAIN, "--out", "new", "--test-fraction", "0.95"], ["--test-fraction", "at least 2"]),
    ("train-seed-negative", [*TRAIN, "--out", "new", "--seed", "-1"], ["--seed", "from 0"]),
    ("train-model-unknown", [*TRAIN, "--out", "new", "--model", "resnet"], ["--model", "invalid choice"]),
    ("train-device-unknown", [*TRAIN, "--out", "new", "--device", "tpu"], ["--device", "tpu"]),
    ("train-no-out", TRAIN, ["--out", "required"]),
    ("train-out-empty", [*TRAIN, "--out", " "], ["--out", "empty string"]),
    ("train-out-file", [*TRAIN, "--out", "notes.txt"], ["--out", "notes.txt", "is a file"]),
    ("train-out-under-file", [*TRAIN, "--out", "notes.txt/run"], ["--out", "cannot be made"]),
    ("train-existing-run", [*TRAIN, "--out", "run"], ["--out", "already holds a training run", "--resume"]),
    ("train-resume-nothing", [*TRAIN, "--out", "new", "--resume"], ["--resume", "new/last.pt"]),
    ("train-resume-best-pt", [*TRAIN, "--out", "bestonly", "--resume"], ["--resume", "bestonly/last.pt", "best.pt"]),
    ("train-resume-changed", [*TRAIN, "--out", "run", "--resume", "--lr", "0.01"], ["--resume", "lr: 0.001 -> 0.01"]),
    ("train-resume-and-overwrite", [*TRAIN, "--out", "run", "--resume", "--overwrite"], ["--resume", "--overwrite"]),
    ("train-data-missing", ["train", "--data", "nowhere", *TINY, "--out", "new"], ["data folder not found", "nowhere"]),
    ("train-data-empty-string", ["train", "--data", "", *TINY, "--out", "new"], ["--data", "empty string"]),
    (
        "train-data-bad-objects-csv",
        ["train", "--data", "badobjects", *TINY, "--out", "new"],
        ["badobjects/objects.csv", "id,object"],
    ),
    (
        "train-one-object",
        [*TRAIN, "--out", "new", "--split", "object", "--data", "oneobject"],
        ["--split object", "two objects"],
    ),
    ("train-data-file", ["train", "--data", "notes.txt", *TINY, "--out", "new"], ["notes.txt", "is a file"]),
    ("train-data-empty", ["train", "--data", "empty", *TINY, "--out", "new"], ["no Cornell-format samples", "empty"]),
    ("train-data-two", ["train", "--data", "two", *TINY, "--out", "new"], ["two", "at least 3"]),
    (
        "train-data-corrupt-image",
        ["train", "--data", "corrupt", *TINY, "--out", "new"],
        ["corrupt/pcd010", "r.png", "empty"],
    ),
    (
        "train-data-bad-label",
        ["train", "--data", "badlabel", *TINY, "--out", "new"],
        ["badlabel/pcd01", "cpos.txt", "4 lines"],
    ),
    ("train-depth-missing", [*TRAIN, "--out", "new", "--input", "depth"], ["input='depth'", "d.tiff", "missing"]),
    ("eval-missing", ["evaluate", "--checkpoint", "missing.pt"], ["checkpoint not found", "missing.pt"]),
    ("eval-folder", ["evaluate", "--checkpoint", "data"], ["checkpoint", "data", "is a folder"]),
    ("eval-empty", ["evaluate", "--checkpoint", "empty.pt"], ["empty.pt", "not a checkpoint of this kit", "empty"]),
    ("eval-garbage", ["evaluate", "--checkpoint", "garbage.pt"], ["garbage.pt", "not a checkpoint of this kit"]),
    ("eval-truncated", ["evaluate", "--checkpoint", "trunc.pt"], ["trunc.pt", "not a file written by torch.save"]),
    ("eval-image", ["evaluate", "--checkpoint", "img.png"], ["img.png", "not a checkpoint of this kit"]),
    ("eval-pickled-code", ["evaluate", "--checkpoint", "pickled.pt"], ["pickled.pt", "Python objects"]),
    ("eval-bare-state-dict", ["evaluate", "--checkpoint", "bare.pt"], ["bare.pt", "format"]),
    ("eval-no-config", ["evaluate", "--checkpoint", "noconfig.pt"], ["noconfig.pt", "no config"]),
    ("eval-config-not-dict", ["evaluate", "--checkpoint", "configlist.pt"], ["configlist.pt", "no config"]),
    ("eval-no-state-dict", ["evaluate", "--checkpoint", "nostate.pt"], ["nostate.pt", "no state_dict"]),
    ("eval-unknown-model", ["evaluate", "--checkpoint", "badmodel.pt"], ["badmodel.pt", "model 'resnet'"]),
    ("eval-no-input", ["evaluate", "--checkpoint", "noinput.pt"], ["noinput.pt", "input None"]),
    ("eval-nan-weights", ["evaluate", "--checkpoint", "nan.pt"], ["nan.pt", "non-finite weights"]),
    ("eval-misfit-weights", ["evaluate", "--checkpoint", "misfit.pt"], ["misfit.pt", "do not fit"]),
    ("eval-jaccard-0", ["evaluate", "--checkpoint", "fcn.pt", "--jaccard", "0"], ["--jaccard", "between 0 and 1"]),
    ("eval-jaccard-1", ["evaluate", "--checkpoint", "fcn.pt", "--jaccard", "1"], ["--jaccard", "between 0 and 1"]),
    ("eval-jaccard-nan", ["evaluate", "--checkpoint", "fcn.pt", "--jaccard", "nan"], ["--jaccard", "got nan"]),
    ("eval-jaccard-second", ["evaluate", "--checkpoint", "fcn.pt", "--jaccard", "0.25", "-0.1"], ["--jaccard"]),
    (
        "eval-jaccard-twice",
        ["evaluate", "--checkpoint", "fcn.pt", "--jaccard", "0.25", "0.3", "0.250"],
        ["--jaccard", "0.25 is given twice"],
    ),
    ("eval-same-file", ["evaluate", "--checkpoint", "fcn.pt", "./fcn.pt"], ["'./fcn.pt' is the same file as 'fcn.pt'"]),
    (
        "eval-same-weights",
        ["evaluate", "--checkpoint", "fcn.pt", "fcn_copy.pt"],
        ["'fcn_copy.pt' holds the same weights as 'fcn.pt'", "zero spread"],
    ),
    ("eval-angle-negative", ["evaluate", "--checkpoint", "fcn.pt", "--angle", "-5"], ["--angle", "from 0 to 90"]),
    ("eval-angle-nan", ["evaluate", "--checkpoint", "fcn.pt", "--angle", "nan"], ["--angle", "from 0 to 90"]),
    (
        "eval-corrupt-image",
        ["evaluate", "--checkpoint", "fcn.pt", "--data", "corrupt", "--subset", "all"],
        ["corrupt/pcd0101r.png", "empty"],
    ),
    ("eval-too-few", ["evaluate", "--checkpoint", "fcn.pt", "--data", "two", "--subset", "test"], ["at least 3"]),
    ("predict-empty", ["predict", "empty.png", "--checkpoint", "fcn.pt"], ["empty.png", "empty"]),
    ("predict-truncated", ["predict", "trunc.png", "--checkpoint", "fcn.pt"], ["trunc.png", "not a valid image"]),
    ("predict-garbage", ["predict", "garbage.png", "--checkpoint", "fcn.pt"], ["garbage.png", "not a valid image"]),
    ("predict-empty-path", ["predict", "", "--checkpoint", "fcn.pt"], ["image", "empty string"]),
    ("predict-out-empty", ["predict", "img.png", "--checkpoint", "fcn.pt", "--out", ""], ["--out", "empty string"]),
    ("predict-missing", ["predict", "missing.png", "--checkpoint", "fcn.pt"], ["image not found", "missing.png"]),
    ("predict-folder", ["predict", "data", "--checkpoint", "fcn.pt"], ["image", "data", "is a folder"]),
    (
        "predict-out-is-input",
        ["predict", "img.png", "--checkpoint", "fcn.pt", "--out", "img.png"],
        ["--out", "img.png", "input"],
    ),
    (
        "predict-out-is-input-overwrite",
        ["predict", "img.png", "--checkpoint", "fcn.pt", "--out", "./img.png", "--overwrite"],
        ["--out", "input"],
    ),
    (
        "predict-out-exists",
        ["predict", "img.png", "--checkpoint", "fcn.pt", "--out", "existing.png"],
        ["--out", "existing.png", "already exists", "--overwrite"],
    ),
    (
        "predict-out-no-extension",
        ["predict", "img.png", "--checkpoint", "fcn.pt", "--out", "overlay"],
        ["--out", "overlay", ".png"],
    ),
    (
        "predict-out-unknown-extension",
        ["predict", "img.png", "--checkpoint", "fcn.pt", "--out", "overlay.xyz"],
        ["--out", "overlay.xyz", ".png"],
    ),
    (
        "predict-out-folder",
        ["predict", "img.png", "--checkpoint", "fcn.pt", "--out", "data"],
        ["--out", "data", "is a folder"],
    ),
    (
        "predict-out-under-file",
        ["predict", "img.png", "--checkpoint", "fcn.pt", "--out", "notes.txt/o.png"],
        ["--out", "cannot be made"],
    ),
    ("predict-n-0", ["predict", "img.png", "--checkpoint", "fcn.pt", "--n", "0"], ["--n", ">= 1"]),
    ("predict-n-negative", ["predict", "img.png", "--checkpoint", "fcn.pt", "--n", "-2"], ["--n", ">= 1"]),
    (
        "predict-rgbd-sizes",
        ["predict", "img.png", "--checkpoint", "rgbd.pt", "--depth", "depth_small.tiff"],
        ["depth_small.tiff", "img.png", "same size"],
    ),
    ("predict-rgbd-no-depth", ["predict", "img.png", "--checkpoint", "rgbd.pt"], ["rgbd.pt", "--depth"]),
    (
        "predict-depth-not-float",
        ["predict", "img.png", "--checkpoint", "rgbd.pt", "--depth", "img.png"],
        ["img.png", "single-channel float32"],
    ),
    (
        "predict-depth-as-image",
        ["predict", "depth.tiff", "--checkpoint", "fcn.pt"],
        ["depth.tiff", "not an 8-bit colour image", "float32"],
    ),
    (
        "predict-depth-for-rgb",
        ["predict", "img.png", "--checkpoint", "fcn.pt", "--depth", "depth.tiff"],
        ["fcn.pt", "rgb input only"],
    ),
    ("bench-runs-0", ["bench", "--runs", "0"], ["--runs", "from 1 to"]),
    ("bench-runs-negative", ["bench", "--runs", "-5"], ["--runs", "from 1 to"]),
    ("bench-device-unknown", ["bench", "--device", "tpu"], ["--device", "tpu"]),
    ("reproduce-out-file", ["reproduce", "--out", "notes.txt"], ["--out", "notes.txt", "is a file"]),
    ("reproduce-out-under-file", ["reproduce", "--out", "notes.txt/rep"], ["--out", "cannot be made"]),
    ("reproduce-device-unknown", ["reproduce", "--device", "tpu"], ["--device", "tpu"]),
    (
        "reproduce-data-missing",
        ["reproduce", "--data", "nowhere", "--quick", "--out", "rep"],
        ["data folder not found", "nowhere"],
    ),
    ("unknown-command", ["fly"], ["invalid choice", "fly"]),
]


@pytest.mark.parametrize("argv,needles", [c[1:] for c in CLI_CASES], ids=[c[0] for c in CLI_CASES])
def test_command_line_mistake(world, monkeypatch, capfd, argv, needles):
    monkeypatch.chdir(world)
    before = snapshot(world)
    code = main(argv)
    out, err = capfd.readouterr()  # file-descriptor level: libpng or OpenCV lines would show here
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and lines[0].startswith("error: "), err
    assert all(needle in lines[0] for needle in needles), lines[0]
    assert "Traceback" not in out + err
    assert snapshot(world) == before  # nothing created, changed or removed


def _jacquard_zero_width(w):
    return load_jacquard_grasps(w / "jacquard_grasps.txt")


API_CASES = [
    ("grasp-nan-width", lambda w: Grasp(10, 10, 0, float("nan"), 5), ["width", "finite"]),
    ("grasp-negative-width", lambda w: Grasp(10, 10, 0, -3, 5), ["width", "above 0"]),
    ("grasp-zero-length", lambda w: Grasp(10, 10, 0, 30, 0), ["length", "above 0"]),
    ("grasp-nan-centre", lambda w: Grasp(float("nan"), 10, 0, 30, 10), ["x", "finite"]),
    ("grasp-text-angle", lambda w: Grasp(10, 10, "up", 30, 10), ["angle", "number"]),
    ("rectangle-crossing", lambda w: GraspRectangle([[0, 0], [10, 10], [10, 0], [0, 10]]), ["out of order"]),
    ("rectangle-nan", lambda w: GraspRectangle([[0, 0], [10, 0], [10, float("nan")], [0, 5]]), ["non-finite"]),
    ("rectangle-huge", lambda w: GraspRectangle([[0, 0], [1e308, 0], [1e308, 5], [0, 5]]), ["beyond"]),
    ("rectangle-shape", lambda w: GraspRectangle(np.zeros((3, 2))), ["4 corners"]),
    ("detect-n-0", lambda w: detect_grasps(np.ones((9, 9)), np.zeros((9, 9)), np.ones((9, 9)), n=0), ["n", ">= 1"]),
    ("preprocess-float", lambda w: preprocess(np.full((8, 8, 3), 0.5)), ["float64", "uint8"]),
    ("preprocess-rgba", lambda w: preprocess(np.zeros((8, 8, 4), np.uint8)), ["H x W x 3"]),
    ("preprocess-sizes", lambda w: preprocess(np.zeros((8, 8, 3), np.uint8), np.zeros((4, 4)), "rgbd"), ["same size"]),
    ("preprocess-nan-depth", lambda w: preprocess(depth=np.full((8, 8), np.nan), input="depth"), ["NaN"]),
    ("detector-float-image", lambda w: GraspDetector.from_checkpoint(w / "fcn.pt")(np.ones((16, 16, 3))), ["uint8"]),
    ("config-epochs-float", lambda w: TrainConfig(data="data", epochs=2.5).validate(), ["--epochs", "whole"]),
    ("config-model", lambda w: TrainConfig(data="data", model="resnet").validate(), ["--model", "resnet"]),
    (
        "train-batches-0",
        lambda w: train(
            TrainConfig(data=str(w / "data"), **API_TINY | {"batches_per_epoch": 0}), w / "new", progress=False
        ),
        ["--batches-per-epoch"],
    ),
    (
        "train-existing-run",
        lambda w: train(TrainConfig(data=str(w / "data"), **API_TINY), w / "run", progress=False),
        ["already holds a training run"],
    ),
    ("read-empty-checkpoint", lambda w: read_checkpoint(w / "empty.pt"), ["empty.pt", "empty"]),
    ("load-nan-weights", lambda w: load_model(w / "nan.pt"), ["non-finite weights"]),
    ("detector-garbage", lambda w: GraspDetector.from_checkpoint(w / "garbage.pt"), ["garbage.pt"]),
    ("synth-out-file", lambda w: generate_dataset(w / "notes.txt", n=1, progress=False), ["is a file"]),
    ("synth-out-empty", lambda w: generate_dataset("", n=1, progress=False), ["--out", "empty string"]),
    ("synth-seed", lambda w: generate_dataset(w / "new", n=1, seed=-1, progress=False), ["--seed"]),
    ("labels-folder", lambda w: load_cornell_rectangles(w / "data"), ["label file", "is a folder"]),
    ("jacquard-zero-width", _jacquard_zero_width, ["jacquard_grasps.txt, line 1", "width"]),
    ("read-truncated-png", lambda w: load_rgb(w / "trunc.png"), ["trunc.png", "not a valid image"]),
]


@pytest.mark.parametrize("call,needles", [c[1:] for c in API_CASES], ids=[c[0] for c in API_CASES])
def test_python_api_mistake(world, capfd, call, needles):
    before = snapshot(world)
    with pytest.raises(InputError) as raised:
        call(world)
    message = str(raised.value)
    assert "\n" not in message and all(needle in message for needle in needles), message
    assert capfd.readouterr().err == ""  # no library noise either
    assert snapshot(world) == before


# --- data loss ----------------------------------------------------------------------------


def cli(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_a_second_run_on_the_same_folder_refuses_naming_the_first(tiny_dataset, tmp_path, monkeypatch, capsys):
    out = tmp_path / "run"
    argv = ["train", "--data", tiny_dataset, *TINY, "--out", out]
    second = []

    def start_a_second_run_meanwhile(model, dataset):  # called while the first run holds the folder
        capsys.readouterr()  # the first run's progress bar so far
        second.append(cli(capsys, *argv, "--seed", "1"))
        return evaluate_model(model, dataset)

    monkeypatch.setattr(fit_module, "evaluate_model", start_a_second_run_meanwhile)
    assert cli(capsys, *argv)[0] == 0
    ((code, _, err),) = second
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "in use by another training run" in err and f"pid {os.getpid()}" in err and str(out) in err
    assert sorted(p.name for p in out.iterdir()) == ["best.pt", "history.json", "last.pt"]  # lock gone
    assert read_checkpoint(out / "last.pt")["config"]["seed"] == 0  # all files from the first run


def test_a_lock_left_by_a_killed_run_is_taken_over(tiny_dataset, tmp_path, capsys):
    gone = subprocess.Popen([sys.executable, "-c", ""])
    gone.wait()  # a pid that no longer runs, like a run killed with kill -9
    out = tmp_path / "run"
    out.mkdir()
    (out / LOCK_NAME).write_text(json.dumps({"pid": gone.pid, "host": socket.gethostname(), "started": "then"}))
    assert cli(capsys, "train", "--data", tiny_dataset, *TINY, "--out", out)[0] == 0
    assert not (out / LOCK_NAME).exists() and (out / "last.pt").is_file()


def test_retraining_needs_resume_or_overwrite(tiny_dataset, tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["train", "--data", tiny_dataset, *TINY, "--out", out]
    assert cli(capsys, *argv)[0] == 0
    before = snapshot(tmp_path)
    code, _, err = cli(capsys, *argv, "--seed", "1")
    assert code == 2 and "--resume" in err and "--overwrite" in err and snapshot(tmp_path) == before
    assert cli(capsys, *argv, "--seed", "1", "--overwrite")[0] == 0
    assert (
        read_checkpoint(out / "last.pt")["config"]["seed"] == 1
        and read_checkpoint(out / "best.pt")["config"]["seed"] == 1
    )


def test_predict_never_writes_over_its_input(world, tmp_path, capsys):
    image = tmp_path / "scene.png"
    shutil.copy(world / "img.png", image)
    before = image.read_bytes()
    for out in (image, tmp_path / ".." / tmp_path.name / "scene.png"):
        code, _, err = cli(capsys, "predict", image, "--checkpoint", world / "fcn.pt", "--out", out, "--overwrite")
        assert code == 2 and "input" in err
    assert image.read_bytes() == before
    overlay = tmp_path / "overlay.png"
    assert cli(capsys, "predict", image, "--checkpoint", world / "fcn.pt", "--out", overlay)[0] == 0
    assert cli(capsys, "predict", image, "--checkpoint", world / "fcn.pt", "--out", overlay)[0] == 2
    assert cli(capsys, "predict", image, "--checkpoint", world / "fcn.pt", "--out", overlay, "--overwrite")[0] == 0
    assert cv2.imread(str(overlay)).shape == (48, 64, 3) and sorted(p.name for p in tmp_path.iterdir()) == [
        "overlay.png",
        "scene.png",
    ]  # atomic: no temporary file left


def test_a_kill_between_last_pt_and_history_json_is_repaired_on_resume(tiny_dataset, tmp_path, monkeypatch):
    config = TrainConfig(data=str(tiny_dataset), **API_TINY | {"epochs": 2})
    train(config, tmp_path / "straight", progress=False)
    real_replace = os.replace
    renames = []

    def killed_before_the_final_history(tmp, path):  # the files are written together, then renamed one by one
        renames.append(Path(path).name)
        if renames.count("history.json") == config.epochs:
            raise KeyboardInterrupt  # last.pt of epoch 2 is on disk, history.json still says 1 epoch
        real_replace(tmp, path)

    monkeypatch.setattr(checkpoint_module.os, "replace", killed_before_the_final_history)
    with pytest.raises(KeyboardInterrupt):
        train(config, tmp_path / "killed", progress=False)
    monkeypatch.undo()
    killed = tmp_path / "killed"
    assert read_checkpoint(killed / "last.pt")["epoch"] == 2
    assert len(json.loads((killed / "history.json").read_text())["epochs"]) == 1
    (killed / ".history.json.k1ll3d.tmp").write_bytes(b"half a file")  # what kill -9 mid-write leaves
    history = train(config, killed, resume=True, progress=False)  # start epoch == epochs: nothing to train
    assert [e["epoch"] for e in history["epochs"]] == [1, 2]
    for name in ("history.json", "best.pt"):
        assert (killed / name).read_bytes() == (tmp_path / "straight" / name).read_bytes(), name
    assert sorted(p.name for p in killed.iterdir()) == ["best.pt", "history.json", "last.pt"]


def test_resume_compares_data_folders_as_paths(tiny_dataset, tmp_path):
    extended = API_TINY | {"epochs": 2, "schedule": "constant"}
    train(TrainConfig(data=str(tiny_dataset), **API_TINY | {"schedule": "constant"}), tmp_path / "c", progress=False)
    history = train(
        TrainConfig(data=f"{tiny_dataset}{os.sep}", **extended), tmp_path / "c", resume=True, progress=False
    )
    assert [e["epoch"] for e in history["epochs"]] == [1, 2]


def test_an_unwritable_out_is_refused_before_any_work(tiny_dataset, tmp_path, monkeypatch, capsys):
    def no_write(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(checks_module.tempfile, "TemporaryFile", no_write)  # as in a read-only folder
    monkeypatch.setattr(train_module, "make_splits", lambda *a, **k: pytest.fail("the data was read first"))
    for argv in (
        ["train", "--data", tiny_dataset, *TINY, "--out", tmp_path / "run"],
        ["synth", "--out", tmp_path / "set", "--n", "1"],
        ["reproduce", "--out", tmp_path / "rep"],
    ):
        code, _, err = cli(capsys, *argv)
        assert code == 2 and "cannot write in" in err and "Permission denied" in err, err
    assert list(tmp_path.iterdir()) == []  # nothing written


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0, reason="root writes into read-only folders")
def test_a_read_only_out_folder_is_refused(tiny_dataset, tmp_path, capsys):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o555)
    try:
        code, _, err = cli(capsys, "train", "--data", tiny_dataset, *TINY, "--out", locked / "run")
        assert code == 2 and "cannot write in" in err and str(locked) in err
        assert cli(capsys, "synth", "--out", locked, "--n", "1")[0] == 2
    finally:
        locked.chmod(0o755)


# --- warnings and what is accepted -----------------------------------------------------------


def test_dropped_rectangles_are_one_warning_per_run_naming_the_files(tiny_dataset_copy, tmp_path, capsys):
    train_split, val_split, _ = TrainConfig(data=str(tiny_dataset_copy), **API_TINY).splits()
    files = [s.positives for s in (train_split[:2] + val_split[:1])]  # the training and validation sets
    rectangles = ["NaN NaN\n1 1\n2 2\n3 3\n", "1e308 0\n9 0\n9 9\n0 9\n", "0 0\n9 9\n9 0\n0 9\n"]
    for path, rectangle in zip(files, rectangles):  # non-finite, out of range, out of order
        with open(path, "a") as f:
            f.write(rectangle)
    code, _, err = cli(capsys, "train", "--data", tiny_dataset_copy, *TINY, "--out", tmp_path / "run")
    warnings_ = [line for line in err.splitlines() if line.startswith("warning:")]
    assert code == 0 and len(warnings_) == 1 and "py:" not in err  # no Python source location
    assert "dropped 3 rectangle(s)" in warnings_[0] and all(path.name in warnings_[0] for path in files)


def test_unusable_label_rectangles_are_dropped_with_their_reason(tmp_path):
    path = tmp_path / "pcd0100cpos.txt"
    path.write_text(
        "1 1\n5 1\n5 3\n1 3\n"  # good
        "nan 1\n5 1\n5 3\n1 3\n"
        "1e308 1\n5 1\n5 3\n1 3\n"
        "1 1\n5 1\n5 1\n1 1\n"
        "1 1\n5 3\n5 1\n1 3\n"
    )
    rects, dropped = load_cornell_rectangles(path, return_dropped=True)
    assert len(rects) == 1 and dropped == {
        "non-finite corners": 1,
        "corners beyond 1e+06 px": 1,
        "zero area": 1,
        "corners out of order": 1,
    }
    with pytest.warns(UserWarning, match=r"pcd0100cpos\.txt: dropped 4 rectangle"):
        load_cornell_rectangles(path)


def test_metric_edge_cases_follow_the_docstrings():
    truth = [Grasp(50, 50, 0.0, 40, 20).to_rectangle()]
    assert is_correct(None, truth) is False and not point_correct(None, truth)
    flat = GraspRectangle([[0, 0], [10, 0], [10, 0], [0, 0]])  # zero area: allowed, overlaps nothing
    assert iou(flat, flat) == iou(flat, Grasp(5, 0, 0.0, 10, 4)) == 0.0


def test_negative_predicted_widths_are_clipped_at_decode():
    output = np.zeros((4, 32, 32), np.float32)
    output[0, 16, 16], output[3] = 1.0, -0.5  # a confident peak with a negative width
    q, angle, width = decode(*output)
    assert width.min() == MIN_WIDTH
    (grasp,) = detect_grasps(q, angle, width, threshold=0.01)
    assert grasp.width == MIN_WIDTH


def test_grayscale_is_accepted_as_three_equal_channels():
    gray = np.random.default_rng(0).integers(0, 256, (16, 24), dtype=np.uint8)
    np.testing.assert_array_equal(preprocess(gray), preprocess(np.stack([gray] * 3, axis=-1)))


def test_history_json_is_always_valid_json(tmp_path):
    write_json(tmp_path / "h.json", {"loss": float("nan"), "epochs": [{"val": math.inf}, 1.5]})
    text = (tmp_path / "h.json").read_text()
    assert json.loads(text, parse_constant=lambda name: pytest.fail(name)) == {
        "loss": None,
        "epochs": [{"val": None}, 1.5],
    }


def test_evaluate_says_what_it_evaluates(world, monkeypatch, capsys):
    monkeypatch.chdir(world)
    own = json.loads(cli(capsys, "evaluate", "--checkpoint", "run/best.pt", "--data", "data/", "--json")[1])
    assert own["subset"] == "test" and own["n_images"] == 2 and "checkpoint's run" in own["split"]
    other = json.loads(cli(capsys, "evaluate", "--checkpoint", "run/best.pt", "--data", "badlabel/../two", "--json")[1])
    assert other["subset"] == "all" and other["n_images"] == 2 and "trained on" in other["split"]
