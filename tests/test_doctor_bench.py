import torch

from agn_lite.commands import bench
from agn_lite.commands.bench import (
    benchmark,
    format_benchmark,
    format_training_speed,
    machine_warning,
    row_warning,
    training_speed,
)
from agn_lite.commands.doctor import problems, versions
from agn_lite.training.device import default_threads, ensure_threads, use_threads


def test_doctor_flags_a_widget_version_mismatch():
    assert problems({"ipywidgets": "8.1.9", "jupyterlab_widgets": "3.0.17", "torch": "2.13.0"}) == []
    assert (
        "needs jupyterlab_widgets 3.x"
        in problems({"ipywidgets": "8.1.9", "jupyterlab_widgets": "1.1.0", "torch": "2.13.0"})[0]
    )
    assert "ipywidgets is not installed" in problems(
        {"ipywidgets": "missing", "jupyterlab_widgets": "3.0.0", "torch": "x"}
    )
    assert set(versions()) >= {"ipywidgets", "jupyterlab_widgets", "jupyterlab", "torch"}


def test_benchmark_reports_every_model_and_stage(monkeypatch):
    monkeypatch.setattr(bench, "MIN_WARMUP_S", 0.0)  # the half second of warm-up per model is for real timings
    result = benchmark(device="cpu", runs=2, warmup=1)
    assert set(result["models"]) == {"agn", "fcn", "ggcnn"} and "CPU" in result["device"]
    for r in result["models"].values():
        assert r["params"] > 0 and r["preprocess_ms"] > 0 and r["forward_ms"] > 0 and r["post_ms"] > 0
        assert r["end_to_end_ms"] > 0 and "warning" in r  # no order between timings: a shared machine is noisy
    assert "end-to-end" in format_benchmark(result) and "warning" in result


def test_benchmark_flags_rows_that_do_not_add_up_and_a_busy_machine():
    row = {"preprocess_ms": 0.2, "forward_ms": 3.0, "post_ms": 1.0, "end_to_end_ms": 4.5}
    assert row_warning(row) is None
    assert "more than the sum of its parts" in row_warning(row | {"end_to_end_ms": 290.0})  # notebook 05's first run
    assert machine_warning(None, 2, 1) is None and machine_warning(1.4, 2, 1) is None
    assert "busy" in machine_warning(2.6, 2, 1)
    result = {
        "device": "cpu",
        "torch": "x",
        "runs": 3,
        "warning": machine_warning(2.6, 2, 1),
        "matmul_macs_per_s": 5e9,
        "models": {
            "agn": row
            | {"params": 1, "macs": 10e6, "forward_vs_arithmetic": 1.5, "end_to_end_ms": 290.0, "warning": "rerun it"}
        },
    }
    text = format_benchmark(result)
    assert "(!)" in text and "agn (torch): rerun it" in text and "warning: the machine was busy" in text
    assert " 10.0 " in text and "1.5x" in text and "5.0 GMAC/s" in text  # MACs, the ratio, the machine's rate


def test_training_speed_runs_the_training_loop_with_data():
    result = training_speed(device="cpu", steps=2, warmup=1, n_images=4)
    assert result["steps"] == 2 and result["batch_size"] == 8 and result["model"] == "agn"
    assert result["steps_per_s"] > 0 and 0 < result["data_ms"] < result["ms_per_step"]
    assert "steps/s" in format_training_speed(result) and "data included" in format_training_speed(result)
    assert result["step_vs_arithmetic"] > 0 and "its arithmetic time" in format_training_speed(result)


def test_thread_policy(monkeypatch):
    monkeypatch.setenv("AGN_LITE_THREADS", "3")
    assert default_threads() == 3
    monkeypatch.delenv("AGN_LITE_THREADS")
    monkeypatch.setenv("OMP_NUM_THREADS", "x")  # not a number: ignored
    monkeypatch.setattr("os.cpu_count", lambda: 8)
    assert default_threads() == 4
    before = torch.get_num_threads()
    try:
        assert use_threads(2) == 2 and torch.get_num_threads() == 2
        monkeypatch.setattr("agn_lite.training.device._chosen", None)  # a process that has chosen nothing yet
        assert ensure_threads() == 4  # gets the policy (half of the 8 cores above)
        use_threads(1)  # reproduce's workers choose one thread each ...
        assert ensure_threads() == 1 and torch.get_num_threads() == 1  # ... and train() keeps their choice
    finally:
        torch.set_num_threads(before)


# A sitecustomize that makes cv2 and torch unimportable, as in an environment where they are missing.
_HIDE = """
import sys

class _Hide:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in ("cv2", "torch"):
            raise ModuleNotFoundError(f"No module named {name!r}")
        return None

sys.meta_path.insert(0, _Hide())
"""


def test_doctor_runs_without_cv2_and_torch_and_says_they_are_missing(tmp_path):
    import os
    import subprocess
    import sys
    from pathlib import Path

    (tmp_path / "sitecustomize.py").write_text(_HIDE)
    env = os.environ | {"PYTHONPATH": str(tmp_path)}
    repo = Path(__file__).resolve().parents[1]

    def run(*argv):
        return subprocess.run(
            [sys.executable, "-m", "agn_lite", *argv], cwd=repo, env=env, capture_output=True, text=True, timeout=60
        )

    doctor = run("doctor")
    assert doctor.returncode == 0 and "Traceback" not in doctor.stderr, doctor.stderr
    assert "PROBLEM: cannot import cv2" in doctor.stdout and "opencv-python-headless" in doctor.stdout
    assert "PROBLEM: cannot import torch" in doctor.stdout and "cannot import numpy" not in doctor.stdout
    other = run("bench")  # any other command: one line that points at doctor
    assert other.returncode == 2 and other.stderr.count("\n") == 1 and "agn_lite doctor" in other.stderr


def test_count_macs_agrees_with_the_formula_by_hand():
    import torch

    from agn_lite.commands.bench import count_macs

    class Tiny(torch.nn.Module):
        def __init__(self):
            super().__init__()
            self.conv = torch.nn.Conv2d(3, 8, 3, padding=1)  # 224 * 224 * 8 outputs, 3 * 9 MACs each
            self.depthwise = torch.nn.Conv2d(8, 8, 3, stride=2, padding=1, groups=8)  # 112 * 112 * 8, 9 each
            self.up = torch.nn.ConvTranspose2d(8, 4, 2, stride=2)  # 112 * 112 * 8 inputs, 4 * 4 each

        def forward(self, x):
            return self.up(self.depthwise(self.conv(x)))

    assert count_macs(Tiny()) == 224 * 224 * 8 * 27 + 112 * 112 * 8 * 9 + 112 * 112 * 8 * 16
