import json

import pytest

import agn_lite.reproduce as reproduce_module
from agn_lite.reproduce import reproduce


@pytest.mark.slow
def test_reproduce_writes_the_report_and_reuses_finished_runs(tiny_dataset, tmp_path, monkeypatch, capsys):
    tiny = dict(epochs=1, batches_per_epoch=1, ggcnn_batches_per_epoch=1, bench_runs=2, test_fraction=0.2,
                val_fraction=0.2, batch_size=2)
    monkeypatch.setitem(reproduce_module.BUDGETS, "quick", tiny)
    out = tmp_path / "rep"
    report = reproduce(data=tiny_dataset, quick=True, out_dir=out, device="cpu")
    text = report.read_text()
    for needed in ("Table I", "Table II", "AGN (paper) | paper | 97.8", "| AGN | measured", "| GGCNN | measured",
                   "QUICK MODE", "image-centred crop", "Does attention help here?"):
        assert needed in text, needed
    assert {p.name for p in out.iterdir()} >= {"report.md", "results.json", "curves.png", "grasp_maps.png",
                                               "attention.png", "agn", "fcn", "ggcnn"}
    results = json.loads((out / "results.json").read_text())
    assert set(results["accuracy"]["agn"]) == {"gt_centre", "image_centre"}
    capsys.readouterr()
    reproduce(data=tiny_dataset, quick=True, out_dir=out, device="cpu")
    assert capsys.readouterr().out.count("reusing the finished run") == 3
