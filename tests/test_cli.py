"""The command line: one clear line and exit status 2 for user mistakes, JSON where promised."""

import json
import subprocess
import sys

import cv2
import numpy as np
import pytest

from agn_lite.checkpoint import save_checkpoint
from agn_lite.cli import main
from agn_lite.models import build_model


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture
def checkpoint(tmp_path):
    path = tmp_path / "agn.pt"
    save_checkpoint(
        path,
        build_model("agn"),
        {"model": "agn", "input": "rgb", "seed": 0, "split": "image", "test_fraction": 0.2, "val_fraction": 0.2},
    )
    return path


def test_user_mistakes_exit_2_with_one_line(capsys, tmp_path, checkpoint):
    (tmp_path / "broken.png").write_bytes(b"\x89PNG garbage")
    cases = [
        (["evaluate", "--checkpoint", str(tmp_path / "nope.pt")], "checkpoint not found"),
        (["train", "--data", str(tmp_path / "typo"), "--out", str(tmp_path / "r")], "data folder not found"),
        (["predict", str(tmp_path / "broken.png"), "--checkpoint", str(checkpoint)], "not a valid image"),
        (["predict", str(tmp_path / "missing.png"), "--checkpoint", str(checkpoint)], "image not found"),
        (["evaluate", "--checkpoint", str(tmp_path / "broken.png")], "not a checkpoint of this kit"),
        (
            ["predict", str(tmp_path / "broken.png"), "--checkpoint", str(checkpoint), "--depth", "d.tiff"],
            "takes rgb input only",
        ),
    ]
    for argv, message in cases:
        code, _, err = run(capsys, *argv)
        assert code == 2 and message in err and len(err.strip().splitlines()) == 1, (argv, err)
        assert "Traceback" not in err


def test_predict_json_and_overlay(capsys, tmp_path, checkpoint):
    image = np.full((96, 128, 3), 200, np.uint8)
    cv2.rectangle(image, (50, 30), (70, 70), (20, 20, 200), -1)
    cv2.imwrite(str(tmp_path / "scene.png"), image)
    out_png = tmp_path / "overlay.png"
    code, out, _ = run(
        capsys,
        "predict",
        str(tmp_path / "scene.png"),
        "--checkpoint",
        str(checkpoint),
        "--json",
        "--out",
        str(out_png),
        "--n",
        "3",
    )
    assert code == 0
    result = json.loads(out)
    assert result["image"].endswith("scene.png") and isinstance(result["grasps"], list)
    assert cv2.imread(str(out_png)).shape == (96, 128, 3)


def test_predict_rejects_odd_sizes_never(capsys, tmp_path, checkpoint):
    # Any image size works: the detector pads to the network's stride and crops back.
    cv2.imwrite(str(tmp_path / "odd.png"), np.full((101, 77, 3), 128, np.uint8))
    assert run(capsys, "predict", str(tmp_path / "odd.png"), "--checkpoint", str(checkpoint))[0] == 0


def test_evaluate_json_on_all_samples(capsys, tiny_dataset, checkpoint):
    code, out, _ = run(
        capsys,
        "evaluate",
        "--checkpoint",
        str(checkpoint),
        "--data",
        str(tiny_dataset),
        "--subset",
        "all",
        "--json",
        "--crop",
        "image_centre",
        "--jaccard",
        "0.25",
        "0.3",
    )
    assert code == 0
    result = json.loads(out)
    assert result["n_images"] == 12 and result["crop"] == "image_centre" and result["model"] == "agn"
    assert set(result["accuracy"]) == {"0.25", "0.30"} and all(0 <= v <= 1 for v in result["accuracy"].values())


def test_evaluate_test_subset_uses_the_checkpoints_split(capsys, tiny_dataset, checkpoint):
    code, out, _ = run(capsys, "evaluate", "--checkpoint", str(checkpoint), "--data", str(tiny_dataset), "--json")
    assert code == 0 and json.loads(out)["n_images"] == 2  # 20% of 12, rounded


def test_module_entry_point_exits_2_without_traceback(tmp_path):
    done = subprocess.run(
        [sys.executable, "-m", "agn_lite", "evaluate", "--checkpoint", str(tmp_path / "x.pt")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 2 and "Traceback" not in done.stderr and "checkpoint not found" in done.stderr


def test_doctor_prints_widget_versions(capsys):
    code, out, _ = run(capsys, "doctor")
    assert code == 0 and "ipywidgets" in out and "jupyterlab_widgets" in out and "VS Code" in out


def test_k_fold_training_then_one_evaluate_over_the_folds(capsys, tiny_dataset, tmp_path):
    out = tmp_path / "cv"
    code, text, _ = run(
        capsys,
        "train",
        "--data",
        str(tiny_dataset),
        "--model",
        "fcn",
        "--epochs",
        "1",
        "--batches-per-epoch",
        "1",
        "--batch-size",
        "2",
        "--folds",
        "3",
        "--out",
        str(out),
    )
    assert code == 0 and "fold 3 of 3" in text and "fold*/best.pt" in text
    checkpoints = sorted(str(p) for p in out.glob("fold*/best.pt"))
    assert len(checkpoints) == 3
    code, text, _ = run(capsys, "evaluate", "--checkpoint", *checkpoints, "--json")
    result = json.loads(text)
    assert code == 0 and [r["n_images"] for r in result["runs"]] == [4, 4, 4]  # every image tested once
    assert result["over_runs"]["0.25"]["n"] == 3
    code, text, _ = run(capsys, "evaluate", "--checkpoint", *checkpoints)
    assert code == 0 and "over the 3 checkpoints" in text
