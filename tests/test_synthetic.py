"""The synthetic Cornell-like set: layout, determinism, label physics, the default folder."""

import csv
import hashlib
import math
import os
from collections import Counter
from pathlib import Path

import cv2
import numpy as np
import pytest

from agn_lite import environment, synthetic
from agn_lite.cornell import find_cornell_samples, load_depth, load_rgb
from agn_lite.data import GraspDataset
from agn_lite.errors import InputError
from agn_lite.evaluate import label_ceiling
from agn_lite.grasp import load_cornell_rectangles
from agn_lite.synthetic import objects, parts, shapes

N = 6
SUFFIXES = ("r.png", "d.tiff", "cpos.txt", "cneg.txt")
#: Each family's subtypes: the object ids' prefixes.
SUBTYPES = {
    "long": ("pen", "marker", "screwdriver", "remote"),
    "box": ("box",),
    "round": ("can", "jar", "ball"),
    "ring": ("tape", "mug"),
    "angled": ("allen-key", "bracket", "hammer", "spatula"),
}


def _hashes(folder: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir()) if p.is_file()}


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    out = tmp_path_factory.mktemp("synthetic")
    paths = synthetic.generate_dataset(out, n=N, seed=0, progress=False)
    return out, paths


@pytest.fixture(scope="module")
def scenes():
    return [synthetic.render_scene(k, seed=0) for k in range(N)]


def test_the_package_exports_its_public_names():
    # what the kit imports from it
    folders = {"ensure_dataset", "generate_dataset", "read_marker", "sample_id", "default_data_dir", "ENV_VAR"}
    constants = {"DEFAULT_N", "FIRST_ID", "FAMILIES", "GENERATOR_VERSION", "MARKER_NAME", "MAX_OPENING"}
    images = {"render_scene", "Scene", "object_of_image"}
    assert folders | constants | images <= set(synthetic.__all__)
    assert all(hasattr(synthetic, name) for name in synthetic.__all__)
    assert synthetic.ENV_VAR == environment.DATA_ENV_VAR == "AGN_LITE_DATA"  # the name the README tells users to set
    # the README's results name the generator version they were measured on: the one the code writes
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    assert f"Synthetic set (generator version {synthetic.GENERATOR_VERSION}:" in readme


def test_files_are_written_in_the_cornell_layout(dataset):
    out, paths = dataset
    ids = [f"{100 + k:04d}" for k in range(N)]
    assert paths == [out / f"pcd{i}r.png" for i in ids]
    expected = {f"pcd{i}{s}" for i in ids for s in SUFFIXES} | {"objects.csv", synthetic.MARKER_NAME}
    assert {p.name for p in out.iterdir()} == expected
    marker = synthetic.read_marker(out)  # what ensure_dataset compares to decide whether to regenerate
    assert marker["version"] == synthetic.GENERATOR_VERSION and (marker["n"], marker["seed"]) == (N, 0)
    label = (out / "pcd0100cpos.txt").read_bytes()
    assert label.endswith(b"\r\n") and b"\r\n" in label.rstrip(b"\r\n")  # CRLF, like the real files
    with (out / "objects.csv").open(newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["id", "object"] and [r[0] for r in rows[1:]] == ids


def test_find_cornell_samples_reads_object_ids(dataset, scenes):
    out, _ = dataset
    samples = find_cornell_samples(out)
    assert [s.id for s in samples] == [f"{100 + k:04d}" for k in range(N)]
    assert all(s.depth is not None and s.negatives is not None for s in samples)
    assert [s.object_id for s in samples] == [sc.object_id for sc in scenes]
    subtype, number = samples[0].object_id.rsplit("-", 1)
    assert subtype in {s for subtypes in SUBTYPES.values() for s in subtypes} and number.isdigit()


def test_same_seed_gives_byte_identical_files_and_another_seed_differs(dataset, tmp_path):
    out, _ = dataset
    again, other = tmp_path / "again", tmp_path / "other"
    synthetic.generate_dataset(again, n=N, seed=0, progress=False)
    synthetic.generate_dataset(other, n=3, seed=1, progress=False)  # three images are enough to differ
    assert _hashes(again) == _hashes(out)
    first, second = _hashes(out), _hashes(other)
    for k in range(3):
        for suffix in SUFFIXES:
            name = f"pcd{100 + k:04d}{suffix}"
            assert first[name] != second[name], name


def test_image_k_does_not_depend_on_n(dataset, tmp_path):
    out, _ = dataset
    synthetic.generate_dataset(tmp_path, n=3, seed=0, progress=False)
    small, full = _hashes(tmp_path), _hashes(out)
    for k in range(3):
        for suffix in SUFFIXES:
            name = f"pcd{100 + k:04d}{suffix}"
            assert small[name] == full[name]


@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="one core: the set is always drawn in this process")
def test_worker_processes_write_the_same_bytes(dataset, tmp_path, monkeypatch):
    from agn_lite.synthetic import dataset as generator

    monkeypatch.setattr(generator, "IMAGES_PER_WORKER", 1)  # a pool even for a few images
    with generator._worker_pool(N) as pool:
        assert pool is not None
    synthetic.generate_dataset(tmp_path, n=N, seed=0, progress=False)
    assert _hashes(tmp_path) == _hashes(dataset[0])  # the fixture's set was drawn in this process


def test_each_object_appears_in_2_to_5_consecutive_images():
    objects = [synthetic.object_of_image(k, seed=0)[0] for k in range(120)]
    assert objects == sorted(objects)  # consecutive images show one object
    counts = Counter(objects)
    complete = [c for j, c in counts.items() if j != objects[-1]]
    assert min(complete) >= 2 and max(complete) <= 5
    assert 3.0 <= np.mean(complete) <= 4.4  # Cornell: ~3.7 images per object


def test_every_family_is_generated():
    families = {objects.make_object(0, j)["family"] for j in range(80)}
    assert families == set(synthetic.FAMILIES) == {"long", "box", "round", "ring", "angled"}


def test_every_subtype_has_builders_that_yield_valid_shapes():
    # the registry: each family's subtypes have an identity builder (objects) and a shape builder (shapes)
    assert objects.SUBTYPES == SUBTYPES and tuple(SUBTYPES) == synthetic.FAMILIES
    subtypes = {s for family in synthetic.FAMILIES for s in SUBTYPES[family]}
    assert subtypes == set(shapes.BUILDERS)
    seen = set()
    for j in range(400):
        spec = objects.make_object(0, j)
        assert spec["subtype"] in objects.SUBTYPES[spec["family"]] and spec["name"] == f"{spec['subtype']}-{j:03d}"
        if spec["subtype"] in seen:
            continue
        seen.add(spec["subtype"])
        shape = shapes.build_shape(spec, np.random.default_rng(j))
        assert shape.parts and shape.parts[0].kind == "solid"  # cuts, holes and decals need a solid before them
        for part in shape.parts:
            assert part.polygon.ndim == 2 and part.polygon.shape[1] == 2 and len(part.polygon) >= 3
            assert np.isfinite(part.polygon).all() and part.kind in ("solid", "decal", "cut", "hole")
            assert part.kind == "cut" or part.colour is not None
        assert 0.003 < shape.max_height < 0.2 and shape.max_height in {p.height for p in shape.parts}
        assert any(a.graspable for a in shape.affordances)
        for a in shape.affordances:
            assert isinstance(a, (parts.Bar, parts.Disc, parts.Wall)) and a.span > 0
    assert seen == subtypes  # 400 objects show every subtype


def test_rectangles_are_plausible_labels(dataset):
    out, _ = dataset
    with_negatives = 0
    for sample in find_cornell_samples(out):
        positives = load_cornell_rectangles(sample.positives)
        negatives = load_cornell_rectangles(sample.negatives)
        assert 2 <= len(positives) <= 60  # every feasible grasp, at fixed spacing
        assert 0 <= len(negatives) <= 4
        with_negatives += bool(negatives)
        for r in positives + negatives:
            assert (r.corners[:, 0] >= 0).all() and (r.corners[:, 0] <= 639).all()
            assert (r.corners[:, 1] >= 0).all() and (r.corners[:, 1] <= 479).all()
        for r in positives:
            assert 8 < r.width <= synthetic.MAX_OPENING + 1e-3 < 150  # the kit's width scale is 150 px
            assert 10 <= r.length <= 40
    assert with_negatives >= N // 2


def test_images_load_with_the_cornell_readers(dataset):
    out, _ = dataset
    holes = 0
    for sample in find_cornell_samples(out):
        rgb = load_rgb(sample.rgb)
        assert rgb.shape == (480, 640, 3) and rgb.dtype == np.uint8
        raw = cv2.imread(str(sample.depth), cv2.IMREAD_UNCHANGED)
        assert raw.dtype == np.float32 and raw.shape == (480, 640)
        holes += int((~np.isfinite(raw) | (raw == 0)).sum() > 0)
        depth = load_depth(sample.depth)
        assert depth.shape == (480, 640) and np.isfinite(depth).all()
        assert 0.5 < float(np.median(depth)) < 2.0  # metres, like GG-CNN's converted files
    assert holes >= 1  # the sensor leaves holes; load_depth fills them


def test_positive_centres_lie_on_the_object(dataset, scenes):
    out, _ = dataset
    for sample, scene in zip(find_cornell_samples(out), scenes):
        depth = load_depth(sample.depth)
        positives = load_cornell_rectangles(sample.positives)
        assert len(positives) == len(scene.positives)
        for r, expected in zip(positives, scene.positives):
            np.testing.assert_allclose(r.corners, expected.corners, atol=1e-3)
            x, y = np.round(r.center).astype(int)
            assert scene.height[y, x] > 0.004, (sample.id, r)  # on the object ...
            assert depth[y, x] < scene.table[y, x] - 0.003, (sample.id, r)  # ... above the table
            # the jaws (the rectangle's short edges) close on free space beside the part
            for a, b in ((r.corners[1], r.corners[2]), (r.corners[3], r.corners[0])):
                for t in np.linspace(0, 1, 5):
                    px, py = np.round(a + (b - a) * t).astype(int)
                    assert scene.height[py, px] < 0.5 * scene.height[y, x], (sample.id, r)


def test_generate_refuses_a_folder_of_other_cornell_files(tmp_path):
    (tmp_path / "pcd0100cpos.txt").write_text("1 2\r\n")
    with pytest.raises(InputError, match="did not write"):
        synthetic.generate_dataset(tmp_path, n=2, progress=False)


def test_ensure_dataset_generates_once(tmp_path):
    target = tmp_path / "data" / "synthetic"
    assert synthetic.ensure_dataset(target, n=3, progress=False) == target
    assert len(find_cornell_samples(target)) == 3
    stamp = (target / "pcd0100r.png").stat().st_mtime_ns
    os.utime(target / "pcd0100r.png", ns=(stamp - 10**9, stamp - 10**9))  # detect any rewrite
    stamp = (target / "pcd0100r.png").stat().st_mtime_ns
    assert synthetic.ensure_dataset(target, n=3, progress=False) == target
    assert (target / "pcd0100r.png").stat().st_mtime_ns == stamp
    assert sorted(p.name for p in target.parent.iterdir()) == ["synthetic"]  # no temporary folders left
    synthetic.ensure_dataset(target, n=4, progress=False)  # other settings: regenerated
    assert len(find_cornell_samples(target)) == 4


def test_interrupted_generation_leaves_no_half_set(tmp_path, monkeypatch):
    real = synthetic.render_scene

    def failing(index, seed=0):
        if index == 2:
            raise KeyboardInterrupt
        return real(index, seed)

    monkeypatch.setattr("agn_lite.synthetic.dataset.render_scene", failing)  # where generate_dataset looks it up
    with pytest.raises(KeyboardInterrupt):
        synthetic.ensure_dataset(tmp_path / "synthetic", n=4, progress=False)
    assert list(tmp_path.iterdir()) == []


def test_ensure_dataset_honours_agn_lite_data(tmp_path, monkeypatch):
    mine = tmp_path / "my-cornell"
    mine.mkdir()
    monkeypatch.setenv("AGN_LITE_DATA", str(mine))
    assert synthetic.default_data_dir() == mine
    assert synthetic.ensure_dataset() == mine
    assert list(mine.iterdir()) == []  # the user's folder: nothing generated into it
    with pytest.raises(InputError):
        find_cornell_samples(synthetic.ensure_dataset())  # the loader complains, not ensure_dataset


def test_default_folder_without_the_variable(monkeypatch):
    monkeypatch.delenv("AGN_LITE_DATA", raising=False)
    folder = synthetic.default_data_dir()
    assert folder.name == "synthetic"
    repo_data = Path(environment.__file__).resolve().parents[1] / "data"
    if repo_data.is_dir() and os.access(repo_data, os.W_OK):
        assert folder == repo_data / "synthetic"
    else:
        assert folder.parent.name == "agn_lite"


def test_labels_are_every_feasible_grasp_at_fixed_spacing(scenes):
    # Dense and deterministic: along a bar, neighbouring labels share angle and opening and lie BAR_STEP
    # apart; an object gets the same number of labels in each image (its geometry decides, not chance).
    from agn_lite.synthetic.labels import BAR_STEP

    spacings = []
    for scene in scenes:
        grasps = [r.to_grasp() for r in scene.positives]
        for a, b in zip(grasps, grasps[1:]):
            if abs(a.angle - b.angle) < 1e-6 and abs(a.width - b.width) < 1e-6:
                spacings.append(math.hypot(a.x - b.x, a.y - b.y))
    assert spacings and np.allclose(spacings, BAR_STEP, atol=1e-3)
    counts = {}
    for scene in scenes:
        counts.setdefault(scene.object_id, set()).add(len(scene.positives))
    assert all(len(c) == 1 for c in counts.values())


def test_a_perfect_network_scores_100_on_the_labels(dataset):
    out, _ = dataset
    samples = find_cornell_samples(out)
    for crop in ("gt_centre", "image_centre"):
        assert label_ceiling(GraspDataset(samples, crop=crop, warn=False)) == 1.0
