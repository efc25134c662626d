import math

import cv2
import numpy as np
import pytest
import torch

from agn_lite.cornell import CornellSample, find_cornell_samples, load_rgb
from agn_lite.data import Augmentation, GraspDataset, crop_transform, preprocess
from agn_lite.errors import InputError
from agn_lite.grasp import Grasp, GraspRectangle
from agn_lite.maps import decode, detect_grasps
from agn_lite.metrics import is_correct
from agn_lite.splits import k_folds, split_description, split_samples

from .samples import write_sample


@pytest.fixture
def painted(tmp_path):
    write_sample(tmp_path, "0100", [Grasp(300, 250, 0.3, 60, 30), Grasp(340, 220, -1.2, 40, 24)])
    return find_cornell_samples(tmp_path)


def test_preprocess_channels_and_normalisation():
    rgb = np.random.default_rng(0).integers(0, 256, (32, 48, 3), dtype=np.uint8)
    depth = np.full((32, 48), 0.6, np.float32)
    depth[0, 0] = 5.0
    assert preprocess(rgb).shape == (3, 32, 48) and abs(preprocess(rgb).mean()) < 1e-6
    d = preprocess(depth=depth, input="depth")
    assert d.shape == (1, 32, 48) and d.max() == 1.0  # clipped
    rgbd = preprocess(rgb, depth, "rgbd")
    np.testing.assert_array_equal(rgbd[:3], preprocess(rgb))
    np.testing.assert_array_equal(rgbd[3:], d)
    with pytest.raises(InputError, match="needs a depth image"):
        preprocess(rgb, None, "rgbd")


def test_dataset_and_inference_preprocessing_agree(painted):
    # Unaugmented image-centred crop of a 640x480 image is the slice [128:352, 208:432].
    x, _, _ = GraspDataset(painted, crop="image_centre")[0]
    rgb = load_rgb(painted[0].rgb)
    np.testing.assert_allclose(x.numpy(), preprocess(rgb[128:352, 208:432]), atol=1e-6)


def test_shapes_and_targets(painted):
    x, y, rects = GraspDataset(painted, input="rgbd")[0]
    assert x.shape == (4, 224, 224) and y.shape == (4, 224, 224) and rects.shape == (2, 4, 2)
    assert x.dtype == y.dtype == torch.float32
    assert set(np.unique(y[0].numpy())) == {0.0, 1.0} and y[3].max() <= 1.0


def test_gt_centre_crop_is_centred_on_the_labels(painted):
    _, _, rects = GraspDataset(painted, crop="gt_centre")[0]
    np.testing.assert_allclose(rects.reshape(-1, 2).mean(0).numpy(), [111.5, 111.5], atol=1e-3)


def test_evaluation_is_never_augmented(painted):
    ds = GraspDataset(painted)
    a, b = ds[0], ds[0]
    assert all(torch.equal(u, v) for u, v in zip(a, b))


def test_an_unaugmented_dataset_keeps_its_items_an_augmented_one_draws_anew(painted):
    kept = GraspDataset(painted)
    first = kept[0]
    assert kept[0] is first  # the same crop every time: kept, not cut again
    uncached = GraspDataset(painted, cache=False)
    for cached, fresh in zip(first, uncached[0]):
        assert torch.equal(cached, fresh)
    assert uncached[0][0] is not uncached[0][0]
    augmented = GraspDataset(painted, augment=True, seed=0)
    assert not torch.equal(augmented[0][0], augmented[0][0])  # a new random transform each time


def test_augmentation_moves_image_labels_and_maps_together(painted):
    ds = GraspDataset(painted, augment=True, seed=3)
    seen, widths = set(), []
    for _ in range(20):
        x, y, corners = ds[0]
        rects = [GraspRectangle(c) for c in corners.numpy()]
        seen.add(round(rects[0].angle, 3))
        widths.append(rects[0].width)
        # The maps decoded at their peak still match the moved rectangles ...
        q, angle, width = decode(*y.numpy())
        assert is_correct(detect_grasps(q, angle, width), rects)
        # ... and the painted pixels moved with them: the rectangles' centres are white.
        brightness = x.numpy().mean(axis=0)
        for r in rects:
            cx, cy = np.round(r.center).astype(int)
            if 0 <= cx < 224 and 0 <= cy < 224:
                assert brightness[cy, cx] > brightness.mean() + 0.2
    assert len(seen) > 10  # rotations really vary
    zooms = np.array(widths) / 60  # the painted grasp's opening is 60 px
    assert zooms.min() < 0.95 and zooms.max() > 1.05 and np.all((zooms > 1 / 1.26) & (zooms < 1.26))  # in and out


def test_background_crops_are_centred_anywhere_in_the_photo_and_teach_no_grasp(painted):
    # The painted grasps lie near (320, 235); a crop centred anywhere on the 640 x 480 photo lands
    # with its centre in [112, 528] x [112, 368] (where a 224 crop fits), far from them.
    still = Augmentation(max_rotation=0.0, max_zoom=1.0, max_shift=0.0, background=1.0)
    ds = GraspDataset(painted, augment=still, seed=0)
    centres, empty = [], 0
    for _ in range(200):
        inverse = cv2.invertAffineTransform(ds.transform(0))
        centres.append(inverse @ [111.5, 111.5, 1.0])  # the crop's centre in the photo
        _, y, _ = ds[0]
        empty += y[0].max().item() == 0  # no labelled pixel: every target says "no grasp"
    centres = np.array(centres)
    assert np.all((centres >= 111.5 - 1e-6) & (centres <= [528.5, 368.5]))
    assert centres[:, 0].min() < 150 and centres[:, 0].max() > 490 and np.ptp(centres[:, 1]) > 200
    assert empty > 20  # many crops show background only


def test_without_background_crops_the_generator_draws_what_it_always_did(painted):
    # background=0 takes no extra random number, so a seed gives the crops it gave before the option
    # existed: shift, rotation, zoom, in that order, from the dataset's generator.
    aug = Augmentation()
    ds = GraspDataset(painted, augment=aug, seed=5)
    rng = np.random.default_rng(5)
    centre = ds.crop_centre(0)
    for _ in range(3):
        shift = rng.uniform(-aug.max_shift, aug.max_shift, size=2)
        rotation = rng.uniform(-aug.max_rotation, aug.max_rotation)
        zoom = math.exp(rng.uniform(-math.log(aug.max_zoom), math.log(aug.max_zoom)))
        np.testing.assert_array_equal(ds.transform(0), crop_transform(centre + shift, 224, rotation, zoom))


def test_coarse_targets_sit_where_the_full_size_ones_do_with_widths_in_crop_pixels(tmp_path):
    # Training compares the AGN's H/4 maps with targets drawn on that grid (target_stride=4).
    write_sample(tmp_path, "0100", [Grasp(320, 240, 0.4, 90, 30)])
    samples = find_cornell_samples(tmp_path)
    _, fine, _ = GraspDataset(samples, crop="gt_centre")[0]
    _, coarse, _ = GraspDataset(samples, crop="gt_centre", target_stride=4)[0]
    assert coarse.shape == (4, 56, 56)
    # One rectangle centred on the crop: coarse cell j covers crop pixels 4j .. 4j + 3, centre 4j + 1.5
    for targets, to_crop in ((fine, lambda c: c), (coarse, lambda c: 4 * c + 1.5)):
        rows, cols = np.nonzero(targets[0].numpy())
        np.testing.assert_allclose(to_crop(np.array([cols.mean(), rows.mean()])), [111.5, 111.5], atol=0.25)
        np.testing.assert_allclose(targets[3].numpy()[rows, cols], 90 / 150, rtol=1e-4)  # opening / 150


def test_missing_depth_is_a_clear_error(tmp_path):
    write_sample(tmp_path, "0100", [Grasp(300, 250, 0, 40, 20)], depth=False)
    with pytest.raises(InputError, match=r"pcd0100d\.tiff.*missing"):
        GraspDataset(find_cornell_samples(tmp_path), input="depth")


def test_image_smaller_than_the_crop_is_a_clear_error(tmp_path):
    write_sample(tmp_path, "0100", [Grasp(60, 60, 0, 40, 20)], size=(120, 160))
    ds = GraspDataset(find_cornell_samples(tmp_path))
    with pytest.raises(InputError, match=r"pcd0100r\.png.*160x120.*smaller"):
        ds[0]


def test_sample_without_usable_rectangles_is_skipped_and_counted(tmp_path):
    write_sample(tmp_path, "0100", [Grasp(300, 250, 0, 40, 20)])
    write_sample(tmp_path, "0101", [Grasp(300, 250, 0, 40, 20)])
    (tmp_path / "pcd0101cpos.txt").write_text("NaN NaN\n1 1\n2 2\n3 3\n")
    with pytest.warns(UserWarning, match="skipped 1 sample"):
        ds = GraspDataset(find_cornell_samples(tmp_path))
    assert len(ds) == 1 and ds.skipped == 1


def fake(n, objects=None):
    return [
        CornellSample(
            id=f"{i:04d}", rgb=None, positives=None, object_id=None if objects is None else f"obj{i // objects}"
        )
        for i in range(n)
    ]


def test_image_split_is_a_seeded_shuffle():
    samples = fake(50)
    train, test = split_samples(samples, "image", 0.1, seed=0)
    assert len(test) == 5 and len(train) == 45 and not {s.id for s in train} & {s.id for s in test}
    assert split_samples(samples, "image", 0.1, seed=0)[1] == test
    assert split_samples(samples, "image", 0.1, seed=1)[1] != test
    assert [s.id for s in test] != [f"{i:04d}" for i in range(45, 50)]


def test_object_split_never_shares_an_object():
    samples = fake(60, objects=4)
    for seed in range(5):
        train, test = split_samples(samples, "object", 0.1, seed)
        assert not {s.object_id for s in train} & {s.object_id for s in test}
        assert 6 <= len(test) <= 9
    assert "recorded object id" in split_description(samples, "object")


def test_object_split_without_ids_is_the_last_contiguous_block():
    train, test = split_samples(fake(40), "object", 0.1)
    assert [s.id for s in test] == ["0036", "0037", "0038", "0039"]
    assert "contiguous" in split_description(fake(40), "object")


@pytest.mark.parametrize("kind,objects", [("image", None), ("object", 3), ("object", None)])
def test_k_folds_are_disjoint_and_cover_everything(kind, objects):
    samples = fake(31, objects)
    tests = [test for _, test in k_folds(samples, 5, kind)]
    ids = [s.id for t in tests for s in t]
    assert len(tests) == 5 and sorted(ids) == [s.id for s in samples] and min(map(len, tests)) >= 4
    if objects:
        for train, test in k_folds(samples, 5, kind):
            assert not {s.object_id for s in train} & {s.object_id for s in test}


def test_real_samples_make_exact_augmented_maps(cornell_dir):
    ds = GraspDataset(find_cornell_samples(cornell_dir)[:12], input="rgbd", augment=True, seed=0)
    for i in range(len(ds)):
        x, y, corners = ds[i]
        assert x.shape == (4, 224, 224)
        q, angle, width = decode(*y.numpy())
        assert is_correct(detect_grasps(q, angle, width), [GraspRectangle(c) for c in corners.numpy()])
