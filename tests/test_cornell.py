import shutil

import cv2
import numpy as np
import pytest

from agn_lite.cornell import find_cornell_samples, load_depth, load_rgb
from agn_lite.errors import InputError


def make_sample(folder, sample_id, rgb=True, depth=False):
    folder.mkdir(parents=True, exist_ok=True)
    (folder / f"pcd{sample_id}cpos.txt").write_text("1 1\n5 1\n5 3\n1 3\n")
    if rgb:
        cv2.imwrite(str(folder / f"pcd{sample_id}r.png"), np.zeros((8, 8, 3), np.uint8))
    if depth:
        cv2.imwrite(str(folder / f"pcd{sample_id}d.tiff"), np.ones((8, 8), np.float32))


def test_finds_samples_at_any_depth_sorted_by_id(tmp_path):
    make_sample(tmp_path / "02", "0210", depth=True)
    make_sample(tmp_path / "01", "0101")
    make_sample(tmp_path, "0150")
    samples = find_cornell_samples(tmp_path)
    assert [s.id for s in samples] == ["0101", "0150", "0210"]
    assert samples[2].depth is not None and samples[0].depth is None and samples[0].object_id is None


def test_label_without_rgb_is_skipped_with_a_warning(tmp_path):
    make_sample(tmp_path, "0100")
    make_sample(tmp_path, "0101", rgb=False)
    with pytest.warns(UserWarning, match=r"pcd0101cpos\.txt"):
        assert [s.id for s in find_cornell_samples(tmp_path)] == ["0100"]


def test_objects_csv_gives_object_ids(tmp_path):
    make_sample(tmp_path, "0100")
    (tmp_path / "objects.csv").write_text("id,object\n0100,mug-01\n")
    assert find_cornell_samples(tmp_path)[0].object_id == "mug-01"


def test_missing_and_empty_folders_are_clear_errors(tmp_path):
    with pytest.raises(InputError, match="not found"):
        find_cornell_samples(tmp_path / "missing")
    with pytest.raises(InputError, match="no Cornell-format samples"):
        find_cornell_samples(tmp_path)


def test_corrupt_and_missing_images(tmp_path):
    bad = tmp_path / "pcd0100r.png"
    bad.write_bytes(b"not a png")
    with pytest.raises(InputError, match=r"pcd0100r\.png.*not a valid image"):
        load_rgb(bad)
    with pytest.raises(InputError, match="not found"):
        load_depth(tmp_path / "pcd0100d.tiff")


def test_rgb_is_rgb_not_bgr(tmp_path):
    bgr = np.zeros((32, 32, 3), np.uint8)
    bgr[..., 2] = 255  # red in OpenCV's BGR order
    cv2.imwrite(str(tmp_path / "red.png"), bgr)
    assert load_rgb(tmp_path / "red.png")[0, 0].tolist() == [255, 0, 0]


def test_depth_holes_are_filled(tmp_path):
    depth = np.full((32, 32), 0.7, np.float32)
    depth[5, 5], depth[10:12, 10:12] = np.nan, 0
    cv2.imwrite(str(tmp_path / "d.tiff"), depth)
    filled = load_depth(tmp_path / "d.tiff")
    assert filled.dtype == np.float32 and np.isfinite(filled).all()
    np.testing.assert_allclose(filled, 0.7, atol=1e-3)


def test_rgb_image_is_not_a_depth_image(tmp_path):
    cv2.imwrite(str(tmp_path / "x.png"), np.zeros((32, 32, 3), np.uint8))
    with pytest.raises(InputError, match="single-channel float32"):
        load_depth(tmp_path / "x.png")


def test_real_samples_load(cornell_dir, tmp_path):
    samples = find_cornell_samples(cornell_dir)
    assert len(samples) == 60 and samples[0].id == "0100" and all(s.depth for s in samples)
    assert load_rgb(samples[0].rgb).shape == (480, 640, 3)
    depth = load_depth(samples[0].depth)
    assert depth.shape == (480, 640) and np.isfinite(depth).all()
    # A nested copy (as in the original 01/ ... 10/ layout) is found too.
    shutil.copytree(cornell_dir, tmp_path / "01", ignore=shutil.ignore_patterns("*.tiff", "pcd01[1-5]*"))
    assert [s.id for s in find_cornell_samples(tmp_path)] == [f"0{i}" for i in range(100, 110)]
