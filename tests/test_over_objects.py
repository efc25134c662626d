"""Accuracy on new objects: a bootstrap over whole objects, and k-fold runs summarised three ways."""

from types import SimpleNamespace

import pytest

from agn_lite.analysis.over_objects import bootstrap_interval, object_groups, over_folds


def test_the_bootstrap_resamples_whole_objects():
    # 10 objects of 10 images, 5 always hit and 5 always missed: a draw scores k/10 with
    # k ~ Binomial(10, 1/2), whose 2.5% and 97.5% points are 2 and 8. Resampling the 100
    # images one by one would give a far narrower interval (about 40-60%).
    hits = [1] * 50 + [0] * 50
    groups = [i // 10 for i in range(100)]
    interval = bootstrap_interval(hits, groups)
    assert (interval["low"], interval["high"], interval["n_objects"]) == (20.0, 80.0, 10)
    assert bootstrap_interval(hits, groups) == interval  # a fixed seed: the same interval every time


def test_objects_are_recorded_ids_else_blocks_of_consecutive_ids():
    # in any order, an image scored by two runs listed twice
    real = [SimpleNamespace(id=f"{i:04d}", object_id=None) for i in (105, 100, 101, 102, 103, 104, 100)]
    assert object_groups(real, block=4) == {
        "0100": "ids 0100-0103",
        "0101": "ids 0100-0103",
        "0102": "ids 0100-0103",
        "0103": "ids 0100-0103",
        "0104": "ids 0104-0105",
        "0105": "ids 0104-0105",
    }
    synthetic = [SimpleNamespace(id=f"{i:04d}", object_id=str(i % 2)) for i in range(4)]
    assert object_groups(synthetic, block=4) == {
        "0000": "object 0",
        "0001": "object 1",
        "0002": "object 0",
        "0003": "object 1",
    }


def run(seed, fold, hits):
    return {
        "seed": seed,
        "fold": fold,
        "images": [{"id": f"{fold}{i}", "correct": {"0.25": h}} for i, h in enumerate(hits)],
    }


def test_k_fold_runs_are_summarised_over_folds_seeds_and_objects():
    runs = [run(0, 0, [1, 1]), run(0, 1, [1, 0]), run(1, 0, [1, 0]), run(1, 1, [0, 0])]
    groups = {"00": "a", "01": "a", "10": "b", "11": "b"}
    summary = over_folds(runs, groups)["accuracy"]["0.25"]
    assert summary["per_fold"] == [75.0, 25.0]  # each fold's accuracy, the mean over the two seeds
    assert (summary["over_seeds"]["min"], summary["over_seeds"]["max"]) == (25.0, 75.0)  # 3 of 4, 1 of 4
    # per image over the seeds: object a scores 1 and 1/2, object b 1/2 and 0: draws give 0.25, 0.5 or 0.75
    assert (summary["over_objects"]["low"], summary["over_objects"]["high"]) == (25.0, 75.0)


def test_a_cross_validation_missing_a_fold_is_refused():
    with pytest.raises(Exception, match="every fold once for every seed"):
        over_folds([run(0, 0, [1]), run(0, 1, [1]), run(1, 0, [0])], {"00": "a", "10": "b"})
