"""The command line: one clear line and exit status 2 for user mistakes, JSON where promised."""

import csv
import json
import subprocess
import sys

import cv2
import numpy as np
import pytest

from agn_lite.checkpoint import save_checkpoint
from agn_lite.commands.cli import main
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


@pytest.mark.slow  # a fresh interpreter importing torch: seconds of CPU for one error line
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
        "3",  # Adam's first step moves each weight by about lr * sign(gradient): folds could tie after one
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
    [group] = result["over_runs"]  # one model, one input: one group
    assert group["n"] == 3 and group["accuracy"]["0.25"]["n"] == 3 and not group["same_images"]
    [cv] = result["cross_validations"]  # one seed of 3 folds: every image once, 2 blocks of 8 ids
    assert (cv["folds"], cv["seeds"], cv["n_images"]) == (3, [0], 12)
    assert len(cv["accuracy"]["0.25"]["per_fold"]) == 3 and cv["accuracy"]["0.25"]["over_objects"]["n_objects"] == 2
    code, text, _ = run(capsys, "evaluate", "--checkpoint", *checkpoints)
    assert code == 0 and "fcn (rgb) over the 3 checkpoints" in text and "each on its own images" in text
    assert "3-fold cross-validation" in text and "read the interval over objects" in text
    code, _, err = run(capsys, "evaluate", "--checkpoint", *checkpoints[:2])
    assert code == 0 and "no estimate over folds and objects" in err  # a fold missing: no interval


def _random_checkpoint(folder, model, input="rgb", seed=0, **config):
    import torch

    torch.manual_seed(seed)
    path = folder / f"{model}_{input}_{seed}_{len(config)}.pt"
    save_checkpoint(path, build_model(model, input), {"model": model, "input": input, "seed": seed, **config})
    return str(path)


def test_evaluate_summarises_per_model_kind_and_input(capsys, tiny_dataset, tmp_path):
    """AGN, AGN+att, FCN, FCN RGB-D: no pooled spread; two FCN seeds on the same images: one spread."""
    mixed = [
        _random_checkpoint(tmp_path, "agn"),
        _random_checkpoint(tmp_path, "agn", seed=1, attention_loss=0.5),
        _random_checkpoint(tmp_path, "fcn"),
        _random_checkpoint(tmp_path, "fcn", "rgbd"),
    ]
    data = ["--data", str(tiny_dataset), "--subset", "all"]
    code, text, err = run(capsys, "evaluate", "--checkpoint", *mixed, *data, "--json")
    assert code == 0, err
    groups = json.loads(text)["over_runs"]
    assert code == 0 and [(g["kind"], g["input"], g["n"]) for g in groups] == [
        ("agn", "rgb", 1),
        ("agn+att", "rgb", 1),
        ("fcn", "rgb", 1),
        ("fcn", "rgbd", 1),
    ]
    assert all(g["accuracy"] is None for g in groups)  # one run is no spread
    seeds = [_random_checkpoint(tmp_path, "fcn", seed=s) for s in (1, 2)]
    code, text, _ = run(capsys, "evaluate", "--checkpoint", mixed[0], *seeds, *data)
    assert code == 0 and "agn (rgb): 1 checkpoint, no spread" in text and "agn (rgb) over" not in text
    assert "fcn (rgb) over the 2 checkpoints" in text and "all on the same test images" in text


def test_evaluate_keys_thresholds_by_their_exact_value(capsys, tiny_dataset, tmp_path):
    checkpoint = _random_checkpoint(tmp_path, "fcn")
    argv = ["evaluate", "--checkpoint", checkpoint, "--data", str(tiny_dataset), "--subset", "all"]
    code, text, _ = run(capsys, *argv, "--jaccard", "0.251", "0.254", "0.3", "0.004", "--json")
    assert code == 0 and list(json.loads(text)["accuracy"]) == ["0.251", "0.254", "0.30", "0.004"]
    code, text, _ = run(capsys, *argv, "--jaccard", "0.004")
    assert code == 0 and "Jaccard > 0.004," in text and "0.00," not in text


def test_evaluate_scores_the_whole_image(capsys, tiny_dataset, checkpoint):
    argv = ["evaluate", "--checkpoint", str(checkpoint), "--data", str(tiny_dataset), "--subset", "all"]
    code, out, _ = run(capsys, *argv, "--crop", "full", "--json")
    assert code == 0 and json.loads(out)["crop"] == "full" and json.loads(out)["n_images"] == 12


def test_evaluate_writes_one_row_per_image(capsys, tiny_dataset, checkpoint, tmp_path):
    argv = ["evaluate", "--checkpoint", str(checkpoint), "--data", str(tiny_dataset), "--subset", "all"]
    code, _, err = run(capsys, *argv, "--per-image", str(tmp_path / "rows.csv"), "--jaccard", "0.25", "0.3")
    assert code == 0, err
    with open(tmp_path / "rows.csv") as f:
        rows = list(csv.DictReader(f))
    assert sorted(row["id"] for row in rows) == [f"{100 + i:04d}" for i in range(12)]
    assert list(rows[0]) == [
        "checkpoint",
        "id",
        "hit_0.25",
        "hit_0.30",
        "best_iou",
        "angle_error_deg",
        "grasp_x",
        "grasp_y",
        "grasp_angle_deg",
        "grasp_width",
    ]
    code, _, _ = run(capsys, *argv, "--per-image", str(tmp_path / "rows.json"))
    assert code == 0 and len(json.loads((tmp_path / "rows.json").read_text())) == 12


def test_evaluate_draws_a_gallery_of_the_worst_images(capsys, tiny_dataset, checkpoint, tmp_path):
    argv = ["evaluate", "--checkpoint", str(checkpoint), "--data", str(tiny_dataset), "--subset", "all"]
    code, out, err = run(capsys, *argv, "--gallery", str(tmp_path / "worst.png"), "--gallery-n", "3")
    assert code == 0 and "gallery of the worst images written" in out, err
    assert cv2.imread(str(tmp_path / "worst.png")).shape[2] == 3


def test_evaluate_refuses_bad_output_options(capsys, tiny_dataset, checkpoint, tmp_path):
    (tmp_path / "taken.csv").write_text("x")
    argv = ["evaluate", "--checkpoint", str(checkpoint), "--data", str(tiny_dataset), "--subset", "all"]
    cases = [
        (["--per-image", str(tmp_path / "rows.txt")], "--per-image"),
        (["--per-image", str(tmp_path / "taken.csv")], "already exists"),
        (["--gallery", str(tmp_path / "g.jpg")], "--gallery"),
        (["--gallery", str(tmp_path / "g.png"), "--gallery-n", "0"], "--gallery-n"),
        (["--gallery-n", "3"], "pass --gallery"),
        (["--object-block", "0"], "--object-block"),
    ]
    for extra, message in cases:
        code, _, err = run(capsys, *argv, *extra)
        assert code == 2 and message in err and len(err.strip().splitlines()) == 1, (extra, err)
    assert (tmp_path / "taken.csv").read_text() == "x"
