"""The data behind the lessons: a checkpoint's test split, display crops, collected outputs, explained verdicts."""

import json
import math

import numpy as np
import pytest
import torch

from agn_lite import checkpoint
from agn_lite.data import preprocess
from agn_lite.errors import InputError
from agn_lite.grasp import Grasp
from agn_lite.inference import predict_maps
from agn_lite.lessons import examples
from agn_lite.metrics import best_iou, is_correct
from agn_lite.models import AGN, FCN

from .samples import write_sample

CONFIG = {"seed": 0, "split": "image", "test_fraction": 0.1, "val_fraction": 0.1, "max_images": None}


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    """Twenty painted samples, shared by this module's tests: they only read it."""
    folder = tmp_path_factory.mktemp("lesson-data")
    for i in range(20):
        write_sample(folder, f"{100 + i:04d}", [Grasp(300 + 2 * i, 240, 0.1 * i, 50, 25)])
    return folder


def test_held_out_dataset(folder):
    for crop in ("gt_centre", "image_centre"):
        ds = examples.held_out_dataset(CONFIG, crop=crop, data=folder)
        assert len(ds) == 2 and ds.crop == crop and ds.augmentation is None
    assert examples.held_out_dataset(CONFIG | {"input": "depth"}, data=folder).input == "depth"
    whole = examples.held_out_dataset(CONFIG, data=folder).samples
    assert examples.held_out_dataset(CONFIG, data=folder, limit=1).samples == whole[:1]  # quick mode's first images


def test_crop_image_is_what_the_network_is_fed(folder):
    ds = examples.held_out_dataset(CONFIG, data=folder)
    for index in range(len(ds)):
        image = examples.crop_image(ds, index)
        assert image.shape == (224, 224, 3) and image.dtype == np.uint8
        assert np.allclose(preprocess(image), ds[index][0].numpy())  # the same crop, through the same transform
    depth = examples.crop_image(examples.held_out_dataset(CONFIG | {"input": "depth"}, data=folder), 0)
    assert depth.shape == (224, 224, 3) and np.all(depth[..., 0] == depth[..., 2])  # grey levels


def test_augmented_crop_moves_image_and_rectangles_together():
    image = np.zeros((480, 640, 3), np.uint8)
    crop, rects, matrix = examples.augmented_crop(image, [Grasp(320, 240, 0.0, 50, 25)], rotation_deg=90)
    assert crop.shape == (224, 224, 3) and math.degrees(rects[0].angle) == pytest.approx(-90)
    assert rects[0].center == pytest.approx([111.5, 111.5]) and matrix.shape == (2, 3)
    image[230:251, 300:341] = 255  # a bright bar under the grasp: it must land under the moved rectangle
    crop, rects, _ = examples.augmented_crop(image, [Grasp(320, 240, 0.0, 50, 25)], 30, zoom=1.5)
    x, y = np.round(rects[0].center).astype(int)
    assert crop[y, x].tolist() == [255, 255, 255] and crop[5, 5].tolist() == [0, 0, 0]
    assert rects[0].width == pytest.approx(75) and math.degrees(rects[0].angle) == pytest.approx(30)


def test_collect_runs_each_model_once_on_the_same_images(folder):
    ds = examples.held_out_dataset(CONFIG, data=folder)
    torch.manual_seed(0)
    models = {"AGN": AGN(), "FCN": FCN()}
    data = examples.collect(models, ds, indices=[1, 0], top_n=2, batch_size=1)
    assert data.indices == [1, 0] and data.ids == [ds.samples[1].id, ds.samples[0].id]
    assert len(data.images) == len(data.inputs) == len(data.truths) == 2
    assert np.allclose(data.inputs[0], ds[1][0].numpy())
    assert data.truths[1][0].corners == pytest.approx(ds[0][2].numpy()[0])
    expected = predict_maps(models["FCN"], torch.stack([ds[1][0], ds[0][0]]))
    assert np.allclose(np.stack(data.outputs["FCN"]), expected, atol=1e-5)
    assert set(data.grasps) == {"AGN", "FCN"} and all(len(g) <= 2 for g in data.grasps["AGN"])


def test_attention_summary(folder):
    torch.manual_seed(0)
    model = AGN()
    data = examples.collect({"AGN": model}, examples.held_out_dataset(CONFIG, data=folder))
    rows = examples.attention_summary(model, data)
    assert [r[0] for r in rows] == data.ids
    assert len(rows[0]) == 5 and all(0 < v < 1 for v in rows[0][1:])


def test_explain_agrees_with_the_metric():
    gt = [Grasp(100, 100, 0.0, 60, 30).to_rectangle(), Grasp(300, 100, 1.0, 60, 30).to_rectangle()]
    assert examples.explain([], gt) == (False, 0.0, "no grasp found")
    rng = np.random.default_rng(0)
    reasons = set()
    for _ in range(60):
        grasps = [Grasp(rng.uniform(60, 340), 100, rng.uniform(-1.5, 1.5), 60, 30) for _ in range(rng.integers(1, 3))]
        for jaccard, tol in ((0.25, 30.0), (0.5, 10.0)):
            passed, best, reason = examples.explain(grasps, gt, jaccard, tol)
            assert passed == is_correct(grasps, gt, jaccard, tol) and best == best_iou(grasps, gt, tol)
            reasons.add(reason.split()[0])
    assert reasons == {"IoU", "angle", "best"}  # passes, fails for the angle only, fails for the overlap


def test_explain_says_how_far_the_angle_is_off():
    gt = [Grasp(100, 100, 0.0, 60, 30).to_rectangle()]
    passed, best, reason = examples.explain([Grasp(100, 100, math.radians(40), 60, 30)], gt)
    assert not passed and best == 0.0 and reason.startswith("angle 40 deg off (IoU 0.")
    assert examples.explain([Grasp(400, 100, 0.0, 60, 30)], gt) == (False, 0.0, "best IoU 0.00 <= 0.25")
    assert examples.explain([Grasp(100, 100, 0.0, 60, 30)], gt) == (True, 1.0, "IoU 1.00 > 0.25")


def test_load_history_beside_a_checkpoint(tmp_path):
    history = {"config": {"batches_per_epoch": 10}, "epochs": [{"epoch": 1, "train_loss": 1.0}]}
    (tmp_path / "agn_rgb_history.json").write_text(json.dumps(history))
    assert checkpoint.load_history(tmp_path / "agn_rgb.pt") == history
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "history.json").write_text(json.dumps(history))
    assert checkpoint.load_history(tmp_path / "run" / "best.pt") == history
    with pytest.raises(InputError, match="no training history"):
        checkpoint.load_history(tmp_path / "nothing" / "best.pt")
    assert checkpoint.load_history(checkpoint.pretrained_path("agn"))["epochs"]  # the shipped weights have one


def test_seed_table_spread_per_model():
    header, rows = examples.seed_table({"FCN": {0: 74.0, 1: 74.0, 2: 72.0}, "AGN": {0: 82.0, 1: 64.0, 2: 68.0}})
    assert header == ["model", "seed 0", "seed 1", "seed 2", "mean ± sd", "min–max"]
    assert rows == [["FCN", 74.0, 74.0, 72.0, "73.3 ± 1.2", "72–74"], ["AGN", 82.0, 64.0, 68.0, "71.3 ± 9.5", "64–82"]]


def test_score_runs_scores_each_run_on_its_own_test_split(folder, tmp_path):
    def run(name, **settings):
        config = {"model": "agn", "input": "rgb", "epochs": 3, "batches_per_epoch": 5} | CONFIG | settings
        torch.manual_seed(0)
        checkpoint.save_checkpoint(tmp_path / name / "best.pt", AGN(), config)
        (tmp_path / name / "history.json").write_text(json.dumps({"config": config, "best_epoch": 2}))
        return tmp_path / name / "best.pt"

    runs = {"seed 0": run("a"), "seed 1": run("b", seed=1, split_seed=0)}
    header, rows, caption = examples.score_runs(runs, data=folder)
    assert header[:4] == ["model", "trained (batches)", "best epoch", "test images"] and len(header) == 7
    assert [r[:4] for r in rows] == [["seed 0", "3 × 5 = 15", 2, 2], ["seed 1", "3 × 5 = 15", 2, 2]]
    assert caption == "every run on the same 2 held-out test images"  # the seed does not move the split
    assert [r[3] for r in examples.score_runs(runs, data=folder, limit=1)[1]] == [1, 1]
    runs["split 1"] = run("c", split_seed=1)
    same = examples.held_out_dataset(CONFIG, data=folder).samples
    other = examples.held_out_dataset(CONFIG | {"split_seed": 1}, data=folder).samples
    assert [s.id for s in same] != [s.id for s in other]
    assert "each run on its own held-out test split" in examples.score_runs(runs, data=folder)[2]
