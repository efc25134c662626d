"""Results over several runs: the spread, and comparisons that call a gap inside it noise."""

import pytest

from agn_lite.analysis.over_seeds import compare_runs, per_seed, spread, summarise_runs


def result(*accuracies):
    return {"accuracy": {"0.25": accuracies[0], "0.30": accuracies[1]}}


def test_spread_against_hand_numbers():
    s = spread([70.0, 76.0, 72.0])
    assert s == {
        "n": 3,
        "mean": pytest.approx(72.6667, abs=1e-4),
        "sd": pytest.approx(3.0551, abs=1e-4),
        "min": 70.0,
        "max": 76.0,
    }
    assert spread([5.0])["sd"] is None  # one run: no spread, not a zero one


def test_summaries_are_percent_per_threshold():
    summary = summarise_runs([result(0.7, 0.5), result(0.8, 0.6)])
    assert summary["0.25"]["mean"] == pytest.approx(75.0) and summary["0.30"]["min"] == pytest.approx(50.0)


def test_a_gap_inside_the_spread_is_called_noise():
    a = summarise_runs([result(0.70, 0.50), result(0.76, 0.60), result(0.72, 0.52)])
    b = summarise_runs([result(0.66, 0.40), result(0.74, 0.42), result(0.68, 0.44)])
    text = compare_runs("AGN", a, "FCN", b)
    assert "over 3 run(s) each" in text
    assert "J 0.25: 72.7 vs 69.3, within the spread (no evidence either way)" in text
    assert "J 0.30: 54.0 vs 42.0, AGN better, beyond the spread" in text
    assert "J 0.30: 42.0 vs 54.0, FCN better, beyond the spread" in compare_runs("AGN", b, "FCN", a)


def test_per_seed_agrees_with_the_shipped_summary():
    from agn_lite.checkpoint import shipped_results

    results = shipped_results()
    table = per_seed(results)
    assert list(table) == ["FCN", "AGN", "AGN+att"] and all(list(seeds) == [0, 1, 2] for seeds in table.values())
    for key, label in (("fcn", "FCN"), ("agn", "AGN"), ("agn+att", "AGN+att")):
        s, shipped = spread(table[label].values()), results["summary"][key]["gt_centre"]["0.25"]
        assert s == pytest.approx(shipped)
    strict = per_seed(results, models=("agn",), crop="image_centre", jaccard="0.45")
    assert spread(strict["AGN"].values()) == pytest.approx(results["summary"]["agn"]["image_centre"]["0.45"])
    with pytest.raises(KeyError, match="no runs of 'unet'"):
        per_seed(results, models=("unet",))


def test_per_seed_by_hand():
    def run(model, seed, accuracy):
        return {"model": model, "seed": seed, "accuracy": {"gt_centre": {"accuracy": {"0.25": accuracy}}}}

    runs = {"agn_seed2": run("agn", 2, 0.5), "agn_seed0": run("agn", 0, 0.58), "fcn_seed0": run("fcn", 0, 0.6)}
    results = {"runs": runs | {"agn+att_seed0": run("agn", 0, 0.7)}}  # seeds sorted; 0.58 -> 58.0, not 57.99...
    assert per_seed(results, models=("agn", "agn+att")) == {"AGN": {0: 58.0, 2: 50.0}, "AGN+att": {0: 70.0}}


def test_one_run_against_one_run_gets_no_verdict():
    a, b = summarise_runs([result(0.90, 0.80)]), summarise_runs([result(0.60, 0.50)])
    text = compare_runs("AGN", a, "FCN", b)
    assert "no verdict" in text and "beyond the spread" not in text


def test_by_budget_groups_a_study_by_model_and_steps():
    from agn_lite.analysis.over_seeds import by_budget

    def run(model, steps, accuracy):
        return {"model": model, "steps": steps, "accuracy": accuracy}

    study = {"runs": [run("fcn", 5000, 90.0), run("agn", 5000, 96.0), run("agn", 1500, 88.0), run("agn", 5000, 92.0)]}
    table = by_budget(study)
    assert list(table) == ["agn", "fcn"] and list(table["agn"]) == [1500, 5000]  # sorted
    assert table["agn"][5000] == spread([96.0, 92.0]) and table["agn"][1500]["sd"] is None  # one run: no spread
    assert table["fcn"] == {5000: spread([90.0])}
