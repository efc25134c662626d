"""Where the networks run: the ONNX export, onnxruntime against torch, and the fallback to torch."""

import importlib.util
import json
import subprocess
import sys

import numpy as np
import pytest
import torch

from agn_lite import runtime
from agn_lite.checkpoint import load_model, pretrained_path
from agn_lite.commands import bench
from agn_lite.commands.cli import main
from agn_lite.cornell import find_cornell_samples, load_images
from agn_lite.data import preprocess
from agn_lite.errors import InputError
from agn_lite.inference import GraspDetector, pad_to_stride
from agn_lite.maps import decode_grasps
from agn_lite.models import build_model
from agn_lite.synthetic import render_scene

# environment.txt installs onnxruntime; without it only the fallback and refusal tests run
needs_onnxruntime = pytest.mark.skipif(importlib.util.find_spec("onnxruntime") is None, reason="no onnxruntime")


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def assert_same_grasps(found, expected):
    assert [(g.x, g.y) for g in found] == [(g.x, g.y) for g in expected]
    for a, b in zip(found, expected):
        assert a.angle == pytest.approx(b.angle, abs=1e-3) and a.quality == pytest.approx(b.quality, abs=1e-4)


@pytest.fixture(scope="module")
def detectors():
    model, _ = load_model(pretrained_path("agn_real", "rgb"))
    return GraspDetector(model, runtime="torch"), GraspDetector(model, runtime="onnxruntime")


@needs_onnxruntime
def test_export_writes_a_file_onnxruntime_runs_like_torch(capsys, tmp_path, detectors):
    out = tmp_path / "agn.onnx"
    code, printed, _ = run(capsys, "export", pretrained_path("agn_real", "rgb"), "--onnx", out)
    assert code == 0 and str(out) in printed
    import onnxruntime

    session = onnxruntime.InferenceSession(out.read_bytes(), providers=["CPUExecutionProvider"])
    metadata = session.get_modelmeta().custom_metadata_map
    config = load_model(pretrained_path("agn_real", "rgb"))[1]
    assert json.loads(metadata[runtime.CONFIG_KEY]) == config and metadata[runtime.STRIDE_KEY] == "16"
    torch_detector, _ = detectors
    for scene in range(3):  # full synthetic frames, padded to the stride: the image size is free
        rgb = render_scene(scene).rgb[: 400 + 16 * scene]
        x = pad_to_stride(preprocess(rgb), 16)[None]
        maps = session.run(None, {runtime.INPUT: x})[0][0, :, : rgb.shape[0], : rgb.shape[1]]
        expected = torch_detector.maps(rgb)
        np.testing.assert_allclose(maps, expected, atol=1e-4)
        assert_same_grasps(decode_grasps(*maps, n=3), torch_detector(rgb, n=3))


@needs_onnxruntime
def test_onnxruntime_gives_torchs_maps_and_grasps_on_real_photos(cornell_dir, detectors):
    torch_detector, onnx_detector = detectors
    assert (torch_detector.runtime, onnx_detector.runtime) == ("torch", "onnxruntime")
    for sample in find_cornell_samples(cornell_dir):
        rgb, _ = load_images(sample.rgb)
        np.testing.assert_allclose(onnx_detector.maps(rgb), torch_detector.maps(rgb), atol=1e-4)
        assert_same_grasps(onnx_detector(rgb, n=3), torch_detector(rgb, n=3))


@needs_onnxruntime
def test_ggcnn_exports_for_any_size():
    model = runtime.fold_batchnorm(build_model("ggcnn").eval())
    network = runtime.OnnxNetwork(runtime.export_onnx(model))  # traced at 224, which GG-CNN pads to 228
    assert runtime.max_difference(model, network, shapes=((1, 240, 240), (2, 100, 130))) < runtime.TOLERANCE


def test_auto_falls_back_to_torch_without_onnxruntime(monkeypatch, capsys, tmp_path):
    monkeypatch.setitem(sys.modules, "onnxruntime", None)  # what `import onnxruntime` does when it is missing
    assert GraspDetector(build_model("agn")).runtime == "torch"
    with pytest.raises(InputError, match="onnxruntime package"):
        GraspDetector(build_model("agn"), runtime="onnxruntime")
    assert run(capsys, "synth", "--out", tmp_path / "set", "--n", "1")[0] == 0
    image = next((tmp_path / "set").glob("*r.png"))
    code, out, _ = run(capsys, "predict", image, "--json")
    assert code == 0 and json.loads(out)["runtime"] == "torch"
    for argv in (
        ["predict", image, "--runtime", "onnxruntime"],
        ["export", pretrained_path(), "--onnx", tmp_path / "x.onnx"],
    ):
        code, out, err = run(capsys, *argv)
        assert code == 2 and out == "" and err.count("\n") == 1 and "onnxruntime" in err


def test_auto_falls_back_to_torch_for_a_network_that_does_not_export(monkeypatch):
    def refuse(*args, **kwargs):
        raise RuntimeError("Unsupported operator")

    monkeypatch.setattr(torch.onnx, "export", refuse)
    assert GraspDetector(build_model("agn")).runtime == "torch"
    with pytest.raises(InputError, match="does not export"):
        GraspDetector(build_model("agn"), runtime="onnxruntime")


def test_export_refuses_what_it_cannot_write_with_one_line(capsys, tmp_path):
    (tmp_path / "taken.onnx").write_bytes(b"")
    (tmp_path / "notes.pt").write_text("not a checkpoint")
    shipped = pretrained_path()
    cases = [
        (["export", tmp_path / "missing.pt", "--onnx", tmp_path / "a.onnx"], "not found"),
        (["export", tmp_path / "notes.pt", "--onnx", tmp_path / "a.onnx"], "not a checkpoint"),
        (["export", shipped, "--onnx", tmp_path / "taken.onnx"], "--overwrite"),
        (["export", shipped, "--onnx", tmp_path / "a.txt"], ".onnx"),
        (["export", shipped], "--onnx"),
    ]
    for argv, expected in cases:
        code, out, err = run(capsys, *argv)
        assert code == 2 and out == "" and err.count("\n") == 1 and expected in err, (argv, err)
    assert not (tmp_path / "a.onnx").exists()


@needs_onnxruntime
def test_bench_times_both_runtimes_side_by_side(monkeypatch, capsys, tmp_path):
    monkeypatch.setattr(bench, "MIN_WARMUP_S", 0.0)
    result = bench.benchmark(device="cpu", runs=2, warmup=1, models=("agn", "ggcnn"), runtime="both")
    assert set(result["runtimes"]) == {"torch", "onnxruntime"} and result["models"] is result["runtimes"]["onnxruntime"]
    text = bench.format_benchmark(result)
    assert all(f"{name:8s} {rt}" in text for name in ("agn", "ggcnn") for rt in ("torch", "onnxruntime"))
    assert "onnxruntime: the AGN is" in text and "torch: the AGN is" in text
    plot = tmp_path / "cost.png"
    code, out, _ = run(
        capsys, "bench", "--sizes", 32, 48, "--batch", 1, 2, "--runtime", "both", "--runs", 1, "--plot", plot
    )
    assert code == 0 and plot.read_bytes().startswith(b"\x89PNG")
    rows = [line.split()[:4] for line in out.splitlines() if line.startswith(("agn ", "ggcnn "))]
    assert len(rows) == 2 * 2 * 2 * 2  # model x runtime x size x batch
    assert {r[1] for r in rows} == {"torch", "onnxruntime"} and {r[2] for r in rows} == {"32x32", "48x48"}


@pytest.mark.parametrize(
    "argv, expected",
    [
        (["bench", "--sizes", "8"], "--sizes"),
        (["bench", "--batch", "0"], "--batch"),
        (["bench", "--train", "--sizes", "224"], "--train"),
        (["bench", "--runtime", "tensorrt"], "--runtime"),
        (["bench", "--sizes", "224", "--plot", "cost.txt"], "--plot"),
    ],
)
def test_bench_refuses_bad_options_with_one_line(capsys, argv, expected):
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == "" and err.count("\n") == 1 and expected in err


def test_importing_the_kit_loads_neither_onnx_nor_onnxruntime():
    code = "import sys, agn_lite.inference, agn_lite.commands.cli; print({'onnx', 'onnxruntime'} & set(sys.modules))"
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout == "set()\n"
