"""Issue 32: nothing lost, round 3. One section per problem of the issue, each table-driven.

Bounded TIFFs, an ``--overwrite`` that no kill can break, runs that know their data
changed, checkpoints checked end to end, a full disk, crashes of the process, and the
instructor page's server.
"""

import contextlib
import dataclasses
import errno
import http.client
import json
import math
import os
import re
import shutil
import signal
import socket
import struct
import subprocess
import sys
import time
import urllib.parse
import zipfile
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import torch
import tornado.web

import agn_lite.commands.reproduce as reproduce_module
import agn_lite.cornell as cornell_module
import agn_lite.workers as workers
from agn_lite.checkpoint import read_checkpoint, save_checkpoint
from agn_lite.commands import demo
from agn_lite.commands.cli import main
from agn_lite.cornell import find_cornell_samples, load_depth, load_rgb
from agn_lite.data import GraspDataset
from agn_lite.errors import InputError
from agn_lite.grasp import Grasp, save_cornell_rectangles
from agn_lite.lessons.examples import augmented_crop, explain, held_out_dataset
from agn_lite.lessons.explorers import maps_explorer
from agn_lite.models import build_model
from agn_lite.training.runs import LOCK_NAME, RUN_FILES, run_folder
from agn_lite.training.train import TrainConfig, train

from .samples import write_sample
from .test_bad_inputs import API_TINY, TINY, _samples, snapshot
from .test_nothing_lost import cli, one_error_line

# --- 1. TIFF decompression bombs are refused from the header, before any decoding ---------------


def tiff(width: int, height: int, samples: int = 1, bits: int = 32, big: bool = False) -> bytes:
    """A TIFF of a few hundred bytes whose header declares ``width`` x ``height`` pixels (and holds no pixel).

    Little-endian; ``big``: BigTIFF (8-byte counts and offsets), with one sample a pixel.
    One BitsPerSample value fits in its directory entry; several are stored after the directory.
    """
    assert samples == 1 or not big  # (several values would fit in a BigTIFF entry: not written here)
    count_format, offset_format, entry_size = ("Q", "Q", 20) if big else ("H", "I", 12)
    ifd_at = 16 if big else 8
    n_entries = 5
    values_at = (
        ifd_at + struct.calcsize("<" + count_format) + n_entries * entry_size + struct.calcsize("<" + offset_format)
    )
    entries = [  # (tag, type: 3 SHORT, 4 LONG, count, value or offset of the values)
        (256, 4, 1, width),
        (257, 4, 1, height),
        (258, 3, samples, bits if samples == 1 else values_at),
        (277, 3, 1, samples),
        (339, 3, 1, 3 if bits == 32 else 1),  # SampleFormat: float, or unsigned integers
    ]
    header = b"II+\0" + struct.pack("<HHQ", 8, 0, ifd_at) if big else b"II*\0" + struct.pack("<I", ifd_at)
    ifd = struct.pack("<" + count_format, n_entries)
    for entry in entries:
        ifd += struct.pack(f"<HH{offset_format}{offset_format}", *entry)
    ifd += struct.pack("<" + offset_format, 0)  # no next directory
    return header + ifd + (struct.pack(f"<{samples}H", *[bits] * samples) if samples > 1 else b"")


@pytest.fixture
def never_decoded(monkeypatch):
    """Make decoding a header-only file (a bomb: under 200 bytes) fail the test; other images decode as usual."""
    real = cornell_module.decode_image

    def decode(data, flags):
        assert len(data) >= 200, "a bomb was decoded before its header was checked"
        return real(data, flags)

    monkeypatch.setattr(cornell_module, "decode_image", decode)


BOMBS = [  # (case, file name, content, reader, what the refusal says)
    ("float-depth", "bomb.tiff", tiff(30000, 30000), load_depth, ["too large", "30000 x 30000"]),
    ("rgb", "bomb.tiff", tiff(30000, 30000, 3, 8), load_rgb, ["too large", "30000 x 30000"]),
    ("bigtiff", "bomb.tif", tiff(30000, 30000, big=True), load_depth, ["too large", "30000 x 30000"]),
    ("16-bytes-a-pixel", "deep.tiff", tiff(7000, 7000, 4, 32), load_depth, ["too large", "MB decoded"]),
    ("tiff-named-png", "bomb.png", tiff(30000, 30000, 3, 8), load_rgb, ["holds a TIFF image", "PNG"]),
    ("tiff-named-jpg", "small.jpg", tiff(64, 48, 3, 8), load_rgb, ["holds a TIFF image", "JPEG"]),
]


@pytest.mark.parametrize("name,content,reader,needles", [c[1:] for c in BOMBS], ids=[c[0] for c in BOMBS])
def test_tiff_bombs_are_refused_from_their_header(tmp_path, never_decoded, name, content, reader, needles):
    assert len(content) < 200  # the whole file: a header, no pixels
    (tmp_path / name).write_bytes(content)
    with pytest.raises(InputError) as refused:
        reader(tmp_path / name)
    message = str(refused.value)
    assert name in message and "corrupt" not in message and all(n in message for n in needles), message


BOMB_COMMANDS = [  # (case, how the folder's files are changed, argv, what the one line says)
    ("predict-depth", {}, ["predict", "img.png", "--checkpoint", "depth.pt", "--depth", "bomb.tiff"], ["bomb.tiff"]),
    ("train-depth-data", {"data/pcd0101d.tiff": "bomb"}, ["--input", "depth"], ["pcd0101d.tiff"]),
    ("train-rgb-data-tiff-as-png", {"data/pcd0101r.png": "bomb"}, [], ["pcd0101r.png", "holds a TIFF"]),
]


@pytest.mark.parametrize("changes,argv,needles", [c[1:] for c in BOMB_COMMANDS], ids=[c[0] for c in BOMB_COMMANDS])
def test_tiff_bombs_are_refused_by_every_command(tmp_path, monkeypatch, capsys, never_decoded, changes, argv, needles):
    monkeypatch.chdir(tmp_path)
    _samples(tmp_path / "data", 6, depth=True)
    save_checkpoint("depth.pt", build_model("fcn", "depth"), {"model": "fcn", "input": "depth"})
    shutil.copy("data/pcd0100r.png", "img.png")
    Path("bomb.tiff").write_bytes(tiff(30000, 30000))
    for path in changes:
        Path(path).write_bytes(tiff(30000, 30000, 3, 8) if path.endswith(".png") else tiff(30000, 30000))
    if argv[:1] != ["predict"]:
        argv = ["train", "--data", "data", *TINY, "--out", "run", *argv]
    one_error_line(*cli(capsys, *argv)[::2], *needles)
    assert not Path("run").exists()


# --- 2. --overwrite killed between any two of its renames loses neither run -------------------------


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory):
    """A finished run (seed 0) in ``run`` beside its data, and the config of the run that replaces it (seed 1)."""
    w = tmp_path_factory.mktemp("replaced")
    data = _samples(w / "data", 12)
    train(TrainConfig(data=str(data), **API_TINY), w / "run", progress=False)
    return w / "run", TrainConfig(data=str(data), **API_TINY | {"seed": 1})


def run_state(folder: Path, old: dict) -> str:
    """``"old"``: ``folder`` holds the old run's files as they were; ``"new"``: the new run's complete set."""
    present = sorted(name for name in RUN_FILES if (folder / name).exists())
    if {name: snapshot(folder)[name] for name in present} == old:
        return "old"
    seeds = {read_checkpoint(folder / name)["config"]["seed"] for name in ("best.pt", "last.pt") if name in present}
    if "history.json" in present:
        seeds.add(json.loads((folder / "history.json").read_text())["config"]["seed"])
    return "new" if present == sorted(RUN_FILES) and seeds == {1} else f"mixed: {present}, seeds {sorted(seeds)}"


def interrupt_overwrite(monkeypatch, config, run: Path, killed: Path, k: int, when: str) -> None:
    """``train(config, run, overwrite=True)`` interrupted (Ctrl+C) just ``when`` its ``k``-th rename.

    "before": the folder is first copied to ``killed`` as a kill -9 there would leave it
    (without the lock, whose holder would be dead).
    """
    real_replace, seen = os.replace, []

    def interrupted(src, dst):
        seen.append(src)
        if len(seen) - 1 == k:
            if when == "before":
                shutil.copytree(run, killed, ignore=shutil.ignore_patterns(LOCK_NAME))
            else:
                real_replace(src, dst)
            raise KeyboardInterrupt
        real_replace(src, dst)

    with monkeypatch.context() as m, pytest.raises(KeyboardInterrupt):
        m.setattr(os, "replace", interrupted)
        train(config, run, overwrite=True, progress=False)


def test_overwrite_killed_at_every_rename_keeps_the_old_run_or_the_complete_new_one(
    finished_run, tmp_path, monkeypatch, capsys
):
    old_run, new_config = finished_run
    old = snapshot(old_run)
    real_replace, calls = os.replace, []

    def counting(src, dst):
        calls.append(src)
        real_replace(src, dst)

    with monkeypatch.context() as m:  # how many renames a replacement that succeeds makes
        m.setattr(os, "replace", counting)
        shutil.copytree(old_run, tmp_path / "counted")
        train(new_config, tmp_path / "counted", overwrite=True, progress=False)
    assert run_state(tmp_path / "counted", old) == "new" and len(calls) >= 6

    failures = []
    for k in range(len(calls)):
        for when in ("before", "after"):
            run, killed = tmp_path / f"{k}{when}" / "run", tmp_path / f"{k}{when}" / "killed"
            shutil.copytree(old_run, run)
            interrupt_overwrite(monkeypatch, new_config, run, killed, k, when)
            outcomes = {f"Ctrl+C {when}": run_state(run, old)}
            if killed.exists():
                code, _, err = cli(capsys, "evaluate", "--checkpoint", killed / "best.pt")
                if code == 0 and run_state(killed, old) not in ("old", "new"):
                    outcomes["evaluate after kill -9"] = f"scored a {run_state(killed, old)} folder"
                for resume in (True, False):  # the next train on the folder: --resume or --overwrite
                    folder = Path(shutil.copytree(killed, tmp_path / f"{k}{when}" / f"next-{resume}"))
                    with run_folder(folder, resume=resume, overwrite=not resume):
                        pass
                    outcomes[f"kill -9, then resume={resume}"] = run_state(folder, old)
                    left = sorted(p.name for p in folder.iterdir() if p.name not in RUN_FILES)
                    outcomes[f"kill -9, then resume={resume}, left behind"] = str(left) if left else "old"
            failures += [
                f"rename {k} {when}, {case}: {state}" for case, state in outcomes.items() if state not in ("old", "new")
            ]
    assert not failures, "\n".join(failures)


# --- 3. a run notices that its data folder changed --------------------------------------------------


def _add(data: Path) -> None:
    for i in range(4):
        write_sample(data, f"{200 + i:04d}", [Grasp(320, 240, 0.3, 50, 25)])


def _remove(data: Path) -> None:
    for path in data.glob("pcd0105*"):
        path.unlink()


def _rename(data: Path) -> None:
    for path in data.glob("pcd0105*"):
        path.rename(path.with_name(path.name.replace("0105", "0199")))


DATA_CHANGES = [("added", _add), ("removed", _remove), ("renamed", _rename)]


@pytest.mark.parametrize("change", [c[1] for c in DATA_CHANGES], ids=[c[0] for c in DATA_CHANGES])
def test_a_run_refuses_its_data_folder_once_its_samples_changed(tmp_path, monkeypatch, capsys, change):
    monkeypatch.chdir(tmp_path)
    _samples(tmp_path / "data", 12)
    argv = ["train", "--data", "data", *TINY, "--out", "run"]
    assert cli(capsys, *argv)[0] == 0
    shutil.copy("run/best.pt", "older-kit.pt")  # the same run, as a kit that stored no digest wrote it
    payload = torch.load("older-kit.pt", weights_only=True)
    payload["config"].pop("split_digest", None)
    torch.save(payload, "older-kit.pt")
    change(tmp_path / "data")
    one_error_line(*cli(capsys, "evaluate", "--checkpoint", "run/best.pt")[::2], "best.pt", "changed", "--subset all")
    one_error_line(*cli(capsys, *argv, "--resume")[::2], "--resume", "changed")
    assert cli(capsys, "evaluate", "--checkpoint", "older-kit.pt")[0] == 0  # older checkpoints keep working


# --- 4. a hand-edited checkpoint config is checked as strictly as the command line -----------------

EDITED_CONFIGS = [  # (case, the edit, what the one line names)
    ("output-size-0", {"output_size": 0}, ["output_size", "0"]),
    ("output-size-negative", {"output_size": -5}, ["output_size", "-5"]),
    ("output-size-text", {"output_size": "224"}, ["output_size", "'224'"]),
    ("split-seed-negative", {"split_seed": -1}, ["--split-seed", "-1"]),
    ("split-seed-text", {"split_seed": "abc"}, ["--split-seed", "'abc'"]),
    ("max-images-text", {"max_images": "5"}, ["max_images", "'5'"]),
    ("fold-7-of-5", {"folds": 5, "fold": 7}, ["fold", "7"]),
    ("data-number", {"data": 123}, ["data", "123"]),
    ("data-empty", {"data": ""}, ["data", "''"]),
    ("crop-unknown", {"crop": "centre"}, ["--crop", "'centre'"]),
]


@pytest.fixture(scope="module")
def trained_config(tmp_path_factory):
    """A config as train stores it, for a run on twelve samples."""
    data = _samples(tmp_path_factory.mktemp("edited") / "data", 12)
    return dataclasses.asdict(TrainConfig(data=str(data), model="fcn", test_fraction=0.2, val_fraction=0.2))


@pytest.mark.parametrize("edit,needles", [c[1:] for c in EDITED_CONFIGS], ids=[c[0] for c in EDITED_CONFIGS])
def test_an_edited_checkpoint_config_is_refused_in_one_line(tmp_path, capsys, trained_config, edit, needles):
    save_checkpoint(tmp_path / "edited.pt", build_model("fcn"), trained_config | edit)
    data = trained_config["data"]
    for argv in (["--checkpoint", tmp_path / "edited.pt"], ["--checkpoint", tmp_path / "edited.pt", "--data", data]):
        one_error_line(*cli(capsys, "evaluate", *argv)[::2], "edited.pt", "config", *needles)


def test_an_unedited_config_and_the_shipped_weights_still_load(tmp_path, capsys, trained_config):
    save_checkpoint(tmp_path / "run.pt", build_model("fcn"), trained_config)
    code, out, err = cli(capsys, "evaluate", "--checkpoint", tmp_path / "run.pt")
    assert code == 0 and "test split of the checkpoint's run" in out, err
    for path in sorted((Path(cornell_module.__file__).parent / "weights").glob("*.pt")):
        read_checkpoint(path)


RESUME_EDITS = [c for c in EDITED_CONFIGS if c[0] in ("output-size-text", "split-seed-text", "fold-7-of-5")]


@pytest.mark.parametrize("edit,needles", [c[1:] for c in RESUME_EDITS], ids=[c[0] for c in RESUME_EDITS])
def test_resume_refuses_an_edited_last_pt_config(tmp_path, monkeypatch, capsys, edit, needles):
    monkeypatch.chdir(tmp_path)
    _samples(tmp_path / "data", 12)
    argv = ["train", "--data", "data", *TINY, "--out", "run"]
    assert cli(capsys, *argv)[0] == 0
    payload = torch.load("run/last.pt", weights_only=True)
    payload["config"] |= edit
    torch.save(payload, "run/last.pt")
    one_error_line(*cli(capsys, *argv, "--resume")[::2], "last.pt", "config", *needles)


# --- 5. a checkpoint with one changed byte is refused, naming the part that changed ---------------


def flip_byte(path: Path, member_suffix: str) -> str:
    """Invert one byte in the middle of the stored data of the zip member whose name ends in ``member_suffix``."""
    with zipfile.ZipFile(path) as archive:
        info = next(i for i in archive.infolist() if i.filename.endswith(member_suffix))
    content = bytearray(path.read_bytes())
    name_length, extra_length = struct.unpack_from("<HH", content, info.header_offset + 26)  # the local header
    start = info.header_offset + 30 + name_length + extra_length
    content[start + info.compress_size // 2] ^= 0xFF
    path.write_bytes(bytes(content))
    return info.filename


@pytest.mark.parametrize("member", ["data/0", "data/3", "data.pkl"])
def test_a_changed_byte_in_a_checkpoint_is_refused(tmp_path, capsys, member):
    path = tmp_path / "best.pt"
    save_checkpoint(path, build_model("fcn"), {"model": "fcn", "input": "rgb"})
    name = flip_byte(path, member)
    with pytest.raises(InputError, match="damaged") as refused:
        read_checkpoint(path)
    assert str(path) in str(refused.value) and name in str(refused.value)
    one_error_line(*cli(capsys, "predict", "x.png", "--checkpoint", path)[::2], "best.pt", name, "damaged")


# --- 6. a full disk is one line, and leaves nothing behind --------------------------------------------


def _disk_full(*args, **kwargs):
    raise OSError(errno.ENOSPC, "No space left on device")


def _torch_short_write(*args, **kwargs):  # what torch.save raises when the disk takes fewer bytes than written
    raise RuntimeError("[enforce fail at inline_container.cc:672] . unexpected pos 4416 vs 4352")


FULL_DISKS = [  # (case, what fails, argv, what the one line names)
    ("synth", [(Path, "write_text"), (Path, "write_bytes")], _disk_full, ["synth", "--out", "set", "--n", "2"], "set"),
    ("train-lock", [(json, "dump")], _disk_full, ["train", "--data", "data", *TINY, "--out", "run"], "run"),
    (
        "train-checkpoint",
        [(torch, "save")],
        _torch_short_write,
        ["train", "--data", "data", *TINY, "--out", "run"],
        "run",
    ),
    (
        "train-checkpoint-oserror",
        [(torch, "save")],
        _disk_full,
        ["train", "--data", "data", *TINY, "--out", "run"],
        "run",
    ),
]


@pytest.mark.parametrize("targets,failure,argv,named", [c[1:] for c in FULL_DISKS], ids=[c[0] for c in FULL_DISKS])
def test_a_full_disk_is_one_line_and_leaves_nothing(tmp_path, monkeypatch, capsys, targets, failure, argv, named):
    monkeypatch.chdir(tmp_path)
    _samples(tmp_path / "data", 12)
    before = snapshot(tmp_path)
    for owner, name in targets:
        monkeypatch.setattr(owner, name, failure)
    code, _, err = cli(capsys, *argv)
    monkeypatch.undo()
    last = err.strip().splitlines()[-1]  # (train's progress bar is on stderr too)
    assert code == 2 and "Traceback" not in err and last.startswith("error: ") and named in last, err
    assert "No space left" in last or "disk is full" in last
    assert snapshot(tmp_path) == before  # no lock, no temporary file, no new empty folder


def test_reproduce_stopped_by_a_full_disk_leaves_no_empty_out_folder(tmp_path, monkeypatch, capsys):
    data = _samples(tmp_path / "data", 12)

    def full_disk(jobs, out_dir, device):  # as the workers' runs fail: each removed its own empty folder
        out_dir.mkdir()
        raise InputError(
            f"cannot write '{out_dir}/fcn_seed0/best.pt' (the disk is full, or the file system refused a write)"
        )

    monkeypatch.setattr(reproduce_module, "_train_all", full_disk)
    code, _, err = cli(capsys, "reproduce", "--quick", "--data", data, "--out", tmp_path / "out")
    one_error_line(code, err, "disk is full")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["data"]


# --- 7. geometry and settings that crashed the process (segmentation faults) are refused ---------

BAD_GEOMETRY = [  # (case, augmented_crop's keywords, the argument named)
    ("centre-nan", {"centre": (math.nan, math.nan)}, "centre"),
    ("centre-inf", {"centre": (math.inf, 10.0)}, "centre"),
    ("centre-minus-inf", {"centre": (10.0, -math.inf)}, "centre"),
    ("centre-one-number", {"centre": 5.0}, "centre"),
    ("rotation-nan", {"rotation_deg": math.nan}, "rotation_deg"),
    ("zoom-inf", {"zoom": math.inf}, "zoom"),
    ("zoom-0", {"zoom": 0}, "zoom"),
]


@pytest.mark.parametrize("keywords,argument", [c[1:] for c in BAD_GEOMETRY], ids=[c[0] for c in BAD_GEOMETRY])
def test_non_finite_crop_geometry_is_refused(keywords, argument):
    image = np.full((480, 640, 3), 90, np.uint8)
    rectangles = [Grasp(320, 240, 0.3, 50, 25).to_rectangle()]
    with pytest.raises(InputError, match=f"augmented_crop: {argument}"):
        augmented_crop(image, rectangles, **keywords)


BAD_THREADS = [  # (case, environment variable, value)
    ("above-the-cores", "AGN_LITE_THREADS", "100000"),
    ("not-a-number", "AGN_LITE_THREADS", "abc"),
    ("zero", "AGN_LITE_THREADS", "0"),
    ("fraction", "AGN_LITE_THREADS", "1.5"),
    ("openmp-above-the-cores", "OMP_NUM_THREADS", "100000"),
]


@pytest.mark.parametrize("variable,value", [c[1:] for c in BAD_THREADS], ids=[c[0] for c in BAD_THREADS])
def test_thread_counts_the_machine_cannot_run_are_refused(monkeypatch, capsys, variable, value):
    monkeypatch.setattr("agn_lite.training.device._chosen", None)
    monkeypatch.delenv("AGN_LITE_THREADS", raising=False)
    monkeypatch.setenv(variable, value)
    one_error_line(*cli(capsys, "predict", "nowhere.png")[::2], variable, repr(value), "whole number")


# --- 8. the instructor page's server: a cap on its kernels, local Hosts only, a leave that shuts down --------


class FakePageRequest:
    """What the page guard sees of a page load: the server's running kernels, and whether it read the XSRF token."""

    def __init__(self, kernels: int):
        self.kernel_manager = SimpleNamespace(list_kernel_ids=lambda: [f"kernel-{i}" for i in range(kernels)])
        self.token_read = False

    @property
    def xsrf_token(self):
        self.token_read = True  # (Tornado sets the _xsrf cookie here)
        return b"token"


PAGE_LOADS = [(0, 4, True), (3, 4, True), (4, 4, False), (9, 4, False), (0, 1, True), (1, 1, False)]


@pytest.mark.parametrize("running,limit,served", PAGE_LOADS)
def test_the_page_guard_caps_the_kernels_and_sets_the_xsrf_cookie(running, limit, served):
    request = FakePageRequest(running)
    guard = demo.page_guard(limit)
    if served:
        guard(request, notebook=None, cwd=".")
        assert request.token_read  # the page's leave request needs the cookie
    else:
        with pytest.raises(tornado.web.HTTPError) as refused:
            guard(request, notebook=None, cwd=".")
        assert refused.value.status_code == 503 and f"--max-pages {limit}" in refused.value.reason


def test_a_page_limit_below_1_is_refused(capsys):
    one_error_line(*cli(capsys, "demo", "--max-pages", "0", "--no-browser")[::2], "--max-pages", "got 0")


def test_a_just_stopped_demos_port_is_free_at_once():
    with socket.socket() as server:  # a server that closed a connection first: the port waits in TIME_WAIT
        server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # (as Tornado binds)
        server.bind(("127.0.0.1", 0))
        server.listen()
        port = server.getsockname()[1]
        client = socket.create_connection(("127.0.0.1", port))
        accepted, _ = server.accept()
        accepted.close()  # the server's side closes first
        time.sleep(0.1)
        client.close()
    assert demo.choose_port(port) == port


def _page_request(port: int, method: str, path: str, host: str | None = None, **headers):
    """``(status, Set-Cookie header, body)`` of one request to the demo server, with the given Host header."""
    body = headers.pop("body", None)
    connection = http.client.HTTPConnection("127.0.0.1", port, timeout=300)
    connection.request(method, path, body=body, headers={"Host": host or f"127.0.0.1:{port}", **headers})
    response = connection.getresponse()
    content = response.read()
    connection.close()
    return response.status, response.getheader("Set-Cookie") or "", content


@pytest.mark.slow  # starts Voilà and one page's kernel
def test_the_page_server_answers_local_hosts_only_caps_its_kernels_and_shuts_a_left_page_down(tmp_path, synthetic_data):
    pytest.importorskip("voila", reason="voila is not installed (python -m pip install voila==0.5.13)")
    port = demo.choose_port(None)
    env = os.environ | {"AGN_LITE_QUICK": "1", "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    env |= {name: str(tmp_path / name) for name in ("JUPYTER_CONFIG_DIR", "JUPYTER_DATA_DIR", "JUPYTER_RUNTIME_DIR")}
    with open(tmp_path / "demo.log", "w") as log:
        server = subprocess.Popen(
            [sys.executable, "-m", "agn_lite", "demo", "--no-browser", "--port", str(port), "--max-pages", "1"],
            stdout=log, stderr=subprocess.STDOUT, env=env, start_new_session=True,
        )  # fmt: skip
    try:
        for _ in range(600):  # until it listens
            assert server.poll() is None, (tmp_path / "demo.log").read_text()
            with contextlib.suppress(OSError):
                socket.create_connection(("127.0.0.1", port), timeout=1).close()
                break
            time.sleep(0.2)
        for host in ("evil.example", f"evil.example:{port}", f"127.0.0.1.evil.example:{port}"):  # DNS rebinding
            assert _page_request(port, "GET", "/", host)[0] == 403
        status, cookie, page = _page_request(port, "GET", "/")  # the one page allowed: no kernel started above
        assert status == 200 and "_xsrf=" in cookie
        assert _page_request(port, "GET", "/", f"localhost:{port}")[0] == 503  # a second page: over the cap
        kernel = re.search(rb'"kernelId": "([0-9a-f-]+)"', page).group(1).decode()
        xsrf = re.search(r"_xsrf=([^;]+)", cookie).group(1)
        leave = f"/voila/api/shutdown/{kernel}"  # what the page sends when its tab is closed or reloaded
        assert _page_request(port, "POST", leave, body="")[0] == 403  # without the cookie: refused, as before
        form = {"Cookie": f"_xsrf={xsrf}", "Content-Type": "application/x-www-form-urlencoded"}
        assert _page_request(port, "POST", leave, body=urllib.parse.urlencode({"_xsrf": xsrf}), **form)[0] == 204
        assert _page_request(port, "GET", "/")[0] == 200  # its kernel gone, a new page opens
    finally:
        os.killpg(server.pid, signal.SIGTERM)  # Voilà shuts its kernels down on SIGTERM
        server.wait(timeout=30)


# --- the issue's minor list -------------------------------------------------------------------------------


class ClosedPipe:
    """Standard output whose reader has gone (``evaluate --json | head -c 300``)."""

    def write(self, text):
        raise BrokenPipeError(32, "Broken pipe")

    def flush(self):
        pass


def test_output_into_a_closed_pipe_ends_quietly(tmp_path, monkeypatch, capsys):
    _samples(tmp_path / "data", 1)
    save_checkpoint(tmp_path / "fcn.pt", build_model("fcn"), {"model": "fcn", "input": "rgb"})
    monkeypatch.setattr(sys, "stdout", ClosedPipe())
    code = main(
        ["predict", str(tmp_path / "data" / "pcd0100r.png"), "--checkpoint", str(tmp_path / "fcn.pt"), "--json"]
    )
    assert code == 1 and capsys.readouterr().err == ""  # no traceback


MINOR_MISTAKES = [  # (case, argv after the folder is made, what the one line says)
    ("bench-runs-huge", ["bench", "--runs", "1000000000"], ["--runs", "from 1 to", "1000000000"]),
    ("fifo-as-image", ["predict", "pipe.png"], ["pipe.png", "not a regular file"]),
    ("fifo-as-checkpoint", ["predict", "x.png", "--checkpoint", "pipe.png"], ["pipe.png", "not a regular file"]),
]


@pytest.mark.parametrize("argv,needles", [c[1:] for c in MINOR_MISTAKES], ids=[c[0] for c in MINOR_MISTAKES])
def test_minor_mistakes_are_one_line(tmp_path, monkeypatch, capsys, argv, needles):
    monkeypatch.chdir(tmp_path)
    os.mkfifo("pipe.png")  # reading it would wait for a writer forever
    one_error_line(*cli(capsys, *argv)[::2], *needles)


def test_evaluate_never_pools_runs_trained_on_different_data(tmp_path, capsys):
    data = _samples(tmp_path / "data", 6)
    runs = []
    for seed, trained_on in ((0, "real"), (1, "real"), (2, "synthetic"), (3, "synthetic")):
        torch.manual_seed(seed)
        runs.append(tmp_path / f"{trained_on}{seed}.pt")
        save_checkpoint(
            runs[-1], build_model("fcn"), {"model": "fcn", "input": "rgb", "data": str(tmp_path / trained_on)}
        )
    code, text, err = cli(capsys, "evaluate", "--checkpoint", *runs, "--data", data, "--subset", "all", "--json")
    groups = json.loads(text)["over_runs"]
    assert code == 0 and [(Path(g["trained_on"]).name, g["n"]) for g in groups] == [("real", 2), ("synthetic", 2)], err


def test_labels_entirely_outside_the_image_are_dropped_and_said(tmp_path):
    write_sample(tmp_path, "0100", [Grasp(320, 240, 0.3, 50, 25)])
    write_sample(tmp_path, "0101", [Grasp(320, 240, 0.3, 50, 25)])
    write_sample(tmp_path, "0102", [Grasp(320, 240, 0.3, 50, 25)])
    outside = [Grasp(2000, 240, 0.3, 50, 25), Grasp(320, -500, 1.0, 50, 25), Grasp(-40, -40, 0.8, 40, 20)]
    save_cornell_rectangles(
        tmp_path / "pcd0101cpos.txt",
        [Grasp(320, 240, 0.3, 50, 25).to_rectangle()] + [g.to_rectangle() for g in outside],
    )
    save_cornell_rectangles(tmp_path / "pcd0102cpos.txt", [g.to_rectangle() for g in outside])
    edge = Grasp(-10, 240, 0.0, 50, 25).to_rectangle()  # partly inside: kept
    save_cornell_rectangles(tmp_path / "pcd0100cpos.txt", [edge])
    with pytest.warns(UserWarning, match="dropped 6 rectangle.* no part inside the image.*skipped 1 sample.*pcd0102"):
        dataset = GraspDataset(find_cornell_samples(tmp_path), 224, "rgb", "gt_centre")
    assert [s.id for s in dataset.samples] == ["0100", "0101"]
    assert [len(r) for r in dataset.rectangles] == [1, 1]


@pytest.mark.parametrize("in_job", [True, False], ids=["inside-a-job", "between-jobs"])
def test_ctrl_c_in_a_worker_prints_no_traceback(monkeypatch, in_job):
    """A worker's Ctrl+C: inside a job, a KeyboardInterrupt (the job cleans up, the parent gets it as the result);
    between jobs (waiting, importing), an exit with the signal's status, before any traceback is printed."""
    exits = []
    monkeypatch.setattr(workers.os, "_exit", exits.append)
    previous = signal.getsignal(signal.SIGINT)
    try:
        workers.quiet_interrupts()
        if in_job:
            with pytest.raises(KeyboardInterrupt), workers.job():
                signal.raise_signal(signal.SIGINT)
        else:
            signal.raise_signal(signal.SIGINT)
    finally:
        signal.signal(signal.SIGINT, previous)
    assert exits == ([] if in_job else [130])


LESSON_MISTAKES = [  # (case, the call, the argument the one line names)
    ("explain-jaccard-nan", lambda img, rects: explain([], rects, jaccard=math.nan), "explain: jaccard"),
    ("explain-jaccard-2", lambda img, rects: explain([], rects, jaccard=2), "explain: jaccard"),
    ("explain-angle-negative", lambda img, rects: explain([], rects, angle_tol_deg=-1), "explain: angle_tol_deg"),
    ("limit-negative", lambda img, rects: held_out_dataset({}, limit=-1), "held_out_dataset: limit"),
    ("crop-size-huge", lambda img, rects: augmented_crop(img, rects, size=100000), "augmented_crop: size"),
    ("explorer-size-huge", lambda img, rects: maps_explorer(img, rects, size=100000), "maps_explorer: size"),
    (
        "explorer-centre-nan",
        lambda img, rects: maps_explorer(img, rects, centre=(math.nan, 0)),
        "maps_explorer: centre",
    ),
]


@pytest.mark.parametrize("call,argument", [c[1:] for c in LESSON_MISTAKES], ids=[c[0] for c in LESSON_MISTAKES])
def test_lesson_functions_name_a_bad_argument(call, argument):
    image = np.full((480, 640, 3), 90, np.uint8)
    with pytest.raises(InputError, match=argument):
        call(image, [Grasp(320, 240, 0.3, 50, 25).to_rectangle()])
