from agn_lite.bench import benchmark, format_benchmark
from agn_lite.doctor import problems, versions


def test_doctor_flags_a_widget_version_mismatch():
    assert problems({"ipywidgets": "8.1.9", "jupyterlab_widgets": "3.0.17", "torch": "2.13.0"}) == []
    assert "needs jupyterlab_widgets 3.x" in problems({"ipywidgets": "8.1.9", "jupyterlab_widgets": "1.1.0",
                                                      "torch": "2.13.0"})[0]
    assert "ipywidgets is not installed" in problems({"ipywidgets": "missing", "jupyterlab_widgets": "3.0.0",
                                                     "torch": "x"})
    assert set(versions()) >= {"ipywidgets", "jupyterlab_widgets", "jupyterlab", "torch"}


def test_benchmark_reports_every_model_and_stage():
    result = benchmark(device="cpu", runs=2, warmup=1)
    assert set(result["models"]) == {"agn", "fcn", "ggcnn"} and "CPU" in result["device"]
    for r in result["models"].values():
        assert r["params"] > 0 and r["forward_ms"] > 0 and r["post_ms"] > 0
        assert r["end_to_end_ms"] >= r["post_ms"]
    assert "end-to-end" in format_benchmark(result)
