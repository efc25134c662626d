import json

import pytest

import agn_lite.reproduce as reproduce_module
from agn_lite.reproduce import reproduce


@pytest.mark.slow
def test_reproduce_over_seeds_writes_report_and_results_and_reuses_runs(tiny_dataset, tmp_path, monkeypatch, capsys):
    tiny = dict(
        seeds=(0, 1),
        ggcnn_seeds=(0,),
        ggcnn_batches_per_epoch=1,
        bench_runs=2,
        train_steps=1,
        epochs=1,
        batches_per_epoch=1,
        test_fraction=0.2,
        val_fraction=0.2,
        batch_size=2,
    )
    monkeypatch.setitem(reproduce_module.BUDGETS, "quick", tiny)
    out = tmp_path / "rep"
    report = reproduce(data=tiny_dataset, quick=True, out_dir=out, device="cpu")
    text = report.read_text()
    for needed in (
        "Table I",
        "Table II",
        "AGN (paper) | paper | 97.8",
        "| AGN | measured",
        "| GG-CNN | measured",
        "QUICK MODE",
        "image-centred crop",
        "Does attention help here?",
        "over 2 run(s) each",
        "What the gates attend to",
        "α := mean",
        "2 seed(s)",
        "| agn+att_seed1 |",
    ):
        assert needed in text, needed
    runs = {"fcn_seed0", "fcn_seed1", "agn_seed0", "agn_seed1", "agn+att_seed0", "agn+att_seed1", "ggcnn_seed0"}
    assert {p.name for p in out.iterdir()} >= {
        "report.md",
        "results.json",
        "curves.png",
        "grasp_maps.png",
        "attention.png",
    } | runs
    results = json.loads((out / "results.json").read_text())
    assert set(results["runs"]) == runs
    agn = results["runs"]["agn_seed1"]
    assert agn["seed"] == 1 and set(agn["accuracy"]) == {"gt_centre", "image_centre"}
    assert "images" not in agn["accuracy"]["gt_centre"] and set(agn["alpha"]) == {"gate1", "gate2"}
    assert {"gates_mean", "gates_ones"} <= set(agn) and "alpha" not in results["runs"]["fcn_seed0"]
    assert results["summary"]["agn"]["gt_centre"]["0.25"]["n"] == 2
    assert results["training_speed"]["steps_per_s"] > 0 and set(results["speed"]["models"]) == {"agn", "fcn", "ggcnn"}
    capsys.readouterr()
    reproduce(data=tiny_dataset, quick=True, out_dir=out, device="cpu")
    assert capsys.readouterr().out.count("reusing the finished run") == len(runs)
