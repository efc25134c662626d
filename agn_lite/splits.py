"""Which images train, validate and test: image-wise and object-wise splits, k folds.

Introduced in notebook 03. :func:`make_splits` is the one place a run's three splits
are made; it takes the split settings alone (``TrainConfig.splits()`` passes them, and
``train.held_out_samples`` those a checkpoint stores), so the same images come back
wherever it is called.
"""

from __future__ import annotations

import hashlib

import numpy as np

from .cornell import CornellSample, find_cornell_samples
from .errors import InputError
from .synthetic.dataset import check_complete

SPLIT_KINDS = ("image", "object")
# The settings that decide a run's splits: make_splits' keywords, fields of TrainConfig (where their defaults are).
SPLIT_SETTINGS = ("split", "split_seed", "test_fraction", "val_fraction", "folds", "fold", "max_images")


def _has_object_ids(samples: list[CornellSample]) -> bool:
    return all(s.object_id is not None for s in samples)


def _shuffled_objects(samples: list[CornellSample], rng: np.random.Generator) -> list[list[int]]:
    """Sample indices grouped by ``object_id``, the groups in random order."""
    groups: dict[str, list[int]] = {}
    for i, s in enumerate(samples):
        groups.setdefault(s.object_id, []).append(i)
    groups_list = list(groups.values())
    return [groups_list[i] for i in rng.permutation(len(groups_list))]


def _pick(samples, test_indices):
    test = set(test_indices)
    return [s for i, s in enumerate(samples) if i not in test], [s for i, s in enumerate(samples) if i in test]


def split_samples(
    samples: list[CornellSample], kind: str = "image", fraction: float = 0.1, seed: int = 0
) -> tuple[list[CornellSample], list[CornellSample]]:
    """Split into ``(train, test)`` with about ``fraction`` of the images in test.

    * ``kind="image"``: images shuffled with ``seed`` (the paper's "image-wise" split).
    * ``kind="object"``: no object on both sides. Objects come from ``object_id``
      (the synthetic set records it) and are shuffled with ``seed``. Real Cornell
      publishes no image -> object table; consecutive ids mostly show the same
      object, so without ids the test set is the last contiguous block of ids (the
      anchors' "object-wise" split). That is an approximation: say so when reporting
      (:func:`split_description`).

    Introduced in notebook 03.
    """
    if kind not in SPLIT_KINDS:
        raise InputError(f"split kind must be 'image' or 'object'; got {kind!r}")
    if not 0 < fraction < 1:
        raise InputError(f"split fraction must be between 0 and 1; got {fraction}")
    if len(samples) < 2:
        raise InputError(f"cannot split {len(samples)} sample(s) into train and test")
    rng = np.random.default_rng(seed)
    n_test = min(max(1, round(fraction * len(samples))), len(samples) - 1)  # neither side empty
    if kind == "image":
        return _pick(samples, rng.permutation(len(samples))[:n_test].tolist())
    if not _has_object_ids(samples):
        return _pick(samples, range(len(samples) - n_test, len(samples)))
    groups = _shuffled_objects(samples, rng)
    if len(groups) < 2:
        raise InputError(
            f"an object-wise split (--split object) needs at least two objects; these "
            f"{len(samples)} samples show one (objects.csv)"
        )
    test: list[int] = []
    for group in groups[:-1]:  # the last object always stays in train
        if len(test) >= n_test:
            break
        test.extend(group)
    return _pick(samples, test)


def split_description(samples: list[CornellSample], kind: str) -> str:
    """One line saying how a split was made, for reports and evaluation results."""
    if kind == "image":
        return "image-wise (shuffled images)"
    if _has_object_ids(samples):
        return "object-wise (grouped by recorded object id)"
    return "object-wise approximation (contiguous image ids: no image->object table exists)"


def k_folds(samples: list[CornellSample], k: int = 5, kind: str = "image", seed: int = 0):
    """Yield ``(train, test)`` for each of ``k`` disjoint test folds that together cover every sample.

    Train a fresh model per fold (TF-Grasp trains one network across all folds, so
    each later fold has already seen its test images). Object-wise folds keep each
    object in one fold: recorded objects are dealt largest first to the smallest
    fold; without object ids the folds are contiguous blocks of ids.
    """
    if not 2 <= k <= len(samples):
        raise InputError(f"k must be between 2 and the number of samples ({len(samples)}); got {k}")
    if kind not in SPLIT_KINDS:
        raise InputError(f"split kind must be 'image' or 'object'; got {kind!r}")
    rng = np.random.default_rng(seed)
    if kind == "image":
        folds = [part.tolist() for part in np.array_split(rng.permutation(len(samples)), k)]
    elif not _has_object_ids(samples):
        folds = [part.tolist() for part in np.array_split(np.arange(len(samples)), k)]
    else:
        groups = _shuffled_objects(samples, rng)
        if len(groups) < k:
            raise InputError(f"{len(groups)} objects cannot make {k} object-wise folds")
        folds = [[] for _ in range(k)]
        for group in sorted(groups, key=len, reverse=True):  # stable: ties keep the shuffled order
            min(folds, key=len).extend(group)
    for fold in folds:
        yield _pick(samples, fold)


def make_splits(
    data,
    *,
    split: str,
    split_seed: int,
    test_fraction: float,
    val_fraction: float,
    folds: int = 0,
    fold: int = 0,
    max_images: int | None = None,
):
    """``(train, val, test)`` sample lists of the Cornell-format folder ``data``, reproducible from the settings.

    They depend on ``split_seed``, never on a run's ``seed``: runs that differ only in
    their seed are scored on the same held-out images. ``test_fraction=0`` holds out no
    test images (e.g. to train on a whole small real set; evaluate on other data). With
    ``folds=k`` the test split is fold ``fold`` of :func:`k_folds`: k runs with folds
    0 .. k-1 test every image exactly once. ``max_images`` keeps the first N samples.
    """
    check_complete(data)  # a half-generated synthetic set is never trained or scored on
    samples = find_cornell_samples(data)[:max_images]
    if len(samples) < 3:
        raise InputError(
            f"'{data}' holds {len(samples)} sample(s): a run needs at least 3, one each for "
            f"training, validation and test"
        )
    if folds:
        if folds > len(samples):
            raise InputError(
                f"--folds {folds}: '{data}' holds {len(samples)} samples, so at most --folds {len(samples)} "
                f"(each fold tests at least one image)"
            )
        trainval, test = list(k_folds(samples, folds, split, split_seed))[fold]
    elif test_fraction == 0:
        trainval, test = samples, []
    else:
        trainval, test = split_samples(samples, split, test_fraction, split_seed)
    if len(trainval) < 2:
        raise InputError(
            f"--test-fraction {test_fraction} leaves {len(trainval)} of the {len(samples)} "
            f"samples in '{data}' for training and validation, which need at least 2"
        )
    train, val = split_samples(trainval, split, val_fraction, split_seed + 1)
    return train, val, test


def split_digest(train, val, test) -> str:
    """A short hash of which sample ids are in each split: runs store it, and refuse a folder whose splits changed.

    Adding, removing or renaming samples reshuffles the splits; a run that did not
    notice would score training images as test images, or resume on other images.
    """
    ids = "|".join(",".join(sorted(sample.id for sample in part)) for part in (train, val, test))
    return hashlib.sha256(ids.encode()).hexdigest()[:16]
