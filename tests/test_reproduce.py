import json
import os
from pathlib import Path

import pytest

import agn_lite.commands.reproduce as reproduce_module
from agn_lite.commands.reproduce import reproduce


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
    # the second call is about reusing the runs: its speed measurements and figures are the first call's again
    monkeypatch.setattr(reproduce_module, "benchmark", lambda **_: results["speed"])
    monkeypatch.setattr(reproduce_module, "training_speed", lambda **_: results["training_speed"])
    monkeypatch.setattr(reproduce_module, "_figures", lambda *_: None)
    reproduce(data=tiny_dataset, quick=True, out_dir=out, device="cpu")
    assert capsys.readouterr().out.count("reusing the finished run") == len(runs)
    again = json.loads((out / "results.json").read_text())
    for name, run in again["runs"].items():  # the same runs, scored again (the loss may differ in its last bits)
        for crop, scores in run["accuracy"].items():
            assert scores["accuracy"] == results["runs"][name]["accuracy"][crop]["accuracy"], (name, crop)


# --- faults ---------------------------------------------------------------------------------

# A parent that starts two workers as reproduce does (spawned, with exit_with_parent), then waits.
PARENT = """
import concurrent.futures, multiprocessing, multiprocessing.managers, os, sys, time
from agn_lite.workers import exit_with_parent
from tests import reproduce_jobs

context = multiprocessing.get_context("spawn")
manager = multiprocessing.managers.SyncManager(ctx=context)
manager.start(exit_with_parent, (os.getpid(),))
watch = dict(initializer=exit_with_parent, initargs=(os.getpid(),))
pool = concurrent.futures.ProcessPoolExecutor(2, mp_context=context, **watch)
for name in "ab":
    pool.submit(reproduce_jobs.forever, None, os.path.join(sys.argv[1], name))
time.sleep(600)
"""


def test_a_killed_worker_is_one_line_that_says_rerunning_resumes(tmp_path, monkeypatch):
    from agn_lite.errors import InputError

    from . import reproduce_jobs

    monkeypatch.setattr(reproduce_module, "_train_job", reproduce_jobs.killed)
    monkeypatch.setattr(reproduce_module.os, "cpu_count", lambda: 2)
    with pytest.raises(InputError, match="worker of 'reproduce' was killed .*run the same command again to resume"):
        reproduce_module._train_all({"a": reproduce_jobs.Job(), "b": reproduce_jobs.Job()}, tmp_path, "cpu")


def _alive(pid: int) -> bool:
    """Running (a zombie, dead but not yet reaped by its new parent, counts as gone)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def _children(pid: int) -> list[int]:
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            if int(stat.read_text().rsplit(")", 1)[1].split()[1]) == pid:
                found.append(int(stat.parent.name))
        except (FileNotFoundError, ValueError, IndexError):
            pass
    return found


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc to find the worker processes")
def test_killing_the_parent_ends_its_workers_and_manager(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time

    repo = Path(__file__).resolve().parents[1]
    parent = subprocess.Popen([sys.executable, "-c", PARENT, str(tmp_path)], cwd=repo, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60
        while len(list(tmp_path.glob("*.pid"))) < 2 and time.monotonic() < deadline:
            time.sleep(0.1)
        children = _children(parent.pid)  # the two workers and the manager
        assert len(children) >= 3 and {int(p.read_text()) for p in tmp_path.glob("*.pid")} <= set(children)
    finally:
        os.kill(parent.pid, signal.SIGKILL)  # killed by pid: what `kill -9` does, no cleanup runs
        parent.wait()
    deadline = time.monotonic() + 5
    while any(_alive(pid) for pid in children) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not [pid for pid in children if _alive(pid)], "workers outlived their parent"


@pytest.mark.skipif(os.name != "posix" or os.geteuid() != 0, reason="mounting a small tmpfs needs root on Linux")
def test_a_full_disk_at_the_figure_stage_is_one_line(tmp_path):
    import subprocess

    import matplotlib.pyplot as plt

    from agn_lite.errors import InputError

    disk = tmp_path / "disk"
    disk.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(disk)], capture_output=True).returncode:
        pytest.skip("cannot mount a small tmpfs here (no permission in this container)")
    try:
        (disk / "filler").write_bytes(b"x" * 60_000)
        fig, ax = plt.subplots()
        ax.plot(range(100))
        with pytest.raises(InputError, match=r"cannot write '.*curves.png' \(No space left on device\)"):
            reproduce_module._save(fig, disk / "curves.png", dpi=110)
        plt.close(fig)
        assert sorted(p.name for p in disk.iterdir()) == ["filler"]  # no half-written figure left
    finally:
        subprocess.run(["umount", str(disk)], check=True)


def test_the_report_of_the_shipped_run_has_each_section_once_and_its_numbers():
    from agn_lite.checkpoint import shipped_results
    from agn_lite.commands.report import markdown_report

    results = shipped_results()
    text = markdown_report(results)
    titles = ("Table I:", "The paper's claims", "Does attention help", "What the gates", "What more training")
    for title in (*titles, "Table II:", "Every run"):
        assert text.count(f"## {title}") == 1, title
    s = results["summary"]["agn"]["gt_centre"]["0.25"]
    row = "| AGN | measured, crop on labels (standard, leaks position), 3 seed(s) | "
    assert f"{row}{s['mean']:.1f} ± {s['sd']:.1f} ({s['min']:.0f}–{s['max']:.0f}) |" in text
    assert all(f"| {name} | " in text for name in results["runs"])  # every run's row
    assert sum(f"| {name} | " in text for name in results["runs"] if "alpha" in results["runs"][name]) == 6
    more = results["more_training"]["agn"]["5000"]  # the budget study's AGN at 5,000 steps
    assert f"{more['mean']:.1f} ± {more['sd']:.1f} ({more['min']:.0f}–{more['max']:.0f}), {more['n']} run(s) |" in text
