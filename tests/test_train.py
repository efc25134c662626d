import dataclasses
import json
import os
import socket
import subprocess
import sys

import numpy as np
import pytest
import torch

import agn_lite.fit as fit_module
import agn_lite.training.train as train_module
from agn_lite.checkpoint import load_model, read_checkpoint, save_checkpoint
from agn_lite.errors import InputError
from agn_lite.evaluate import evaluate_model
from agn_lite.fit import epoch_indices, lr_schedule
from agn_lite.models import build_model
from agn_lite.training.train import TrainConfig, train

TINY = dict(epochs=2, batches_per_epoch=2, batch_size=2, test_fraction=0.2, val_fraction=0.2)


def tiny_config(data, **overrides):
    return TrainConfig(data=str(data), **(TINY | {"model": "fcn"} | overrides))


def weights(path):
    return torch.load(path, weights_only=True)["state_dict"]


@pytest.mark.parametrize("schedule", ["cosine", "constant"])
def test_the_learning_rate_falls_to_zero_over_the_run_or_stays(schedule):
    config = TrainConfig(data="unused", epochs=2, batches_per_epoch=4, lr=0.01, schedule=schedule)
    optimiser = torch.optim.SGD(torch.nn.Linear(1, 1).parameters(), lr=config.lr)
    scheduler = lr_schedule(optimiser, config)
    rates = []
    for _ in range(8):  # the run's 2 x 4 steps, as fit takes them
        rates.append(optimiser.param_groups[0]["lr"])
        optimiser.step()
        scheduler.step()
    rates.append(optimiser.param_groups[0]["lr"])
    if schedule == "constant":
        assert rates == [0.01] * 9
    else:  # a half cosine: the full rate, half of it halfway, nothing at the end, falling all along
        assert rates[0] == 0.01 and rates[4] == pytest.approx(0.005) and rates[8] == pytest.approx(0.0, abs=1e-12)
        assert all(a > b for a, b in zip(rates, rates[1:]))
    resumed = torch.optim.SGD(torch.nn.Linear(1, 1).parameters(), lr=config.lr)
    lr_schedule(resumed, config, start_step=4)  # a run resumed after epoch 1 continues the schedule
    assert resumed.param_groups[0]["lr"] == pytest.approx(rates[4])


def test_warmup_rises_to_the_full_rate_then_falls_as_a_cosine():
    # 20 steps, a fifth of them warm-up: 0.25, 0.5, 0.75, 1 of the rate, then a half cosine over the 16 left.
    config = TrainConfig(data="unused", epochs=2, batches_per_epoch=10, lr=0.01, schedule="warmup-cosine", warmup=0.2)
    optimiser = torch.optim.SGD(torch.nn.Linear(1, 1).parameters(), lr=config.lr)
    scheduler = lr_schedule(optimiser, config)
    rates = []
    for _ in range(20):
        rates.append(optimiser.param_groups[0]["lr"])
        optimiser.step()
        scheduler.step()
    rates.append(optimiser.param_groups[0]["lr"])
    assert rates[:5] == pytest.approx([0.0025, 0.005, 0.0075, 0.01, 0.01])
    assert rates[12] == pytest.approx(0.005) and rates[20] == pytest.approx(0.0, abs=1e-12)
    assert all(a > b for a, b in zip(rates[4:], rates[5:]))
    resumed = torch.optim.SGD(torch.nn.Linear(1, 1).parameters(), lr=config.lr)
    lr_schedule(resumed, config, start_step=2)  # resumed inside the warm-up
    assert resumed.param_groups[0]["lr"] == pytest.approx(rates[2])


def test_a_run_from_before_warmup_existed_resumes(tiny_dataset, tmp_path):
    train(tiny_config(tiny_dataset, epochs=1, schedule="constant"), tmp_path / "run", progress=False)
    last = tmp_path / "run" / "last.pt"
    payload = torch.load(last, weights_only=True)
    del payload["config"]["warmup"]  # as a checkpoint written before the setting existed
    torch.save(payload, last)
    history = train(tiny_config(tiny_dataset, schedule="constant"), tmp_path / "run", resume=True, progress=False)
    assert [e["epoch"] for e in history["epochs"]] == [1, 2]


def test_training_writes_checkpoints_and_history(tiny_dataset, tmp_path):
    history = train(tiny_config(tiny_dataset), tmp_path / "run", progress=False)
    run = tmp_path / "run"
    assert {p.name for p in run.iterdir()} == {"best.pt", "last.pt", "history.json"}  # no temp files left
    saved = json.loads((run / "history.json").read_text())
    assert saved == json.loads(json.dumps(history)) and len(saved["epochs"]) == 2
    assert set(saved["epochs"][0]) == {"epoch", "train_loss", "val_loss", "val_accuracy", "val_iou"}
    payload = torch.load(run / "best.pt", weights_only=True, map_location="cpu")
    assert payload["config"]["model"] == "fcn" and payload["config"]["seed"] == 0
    model, config = load_model(run / "best.pt")
    assert config["input"] == "rgb" and not model.training


def test_validation_and_test_splits_are_disjoint(tiny_dataset):
    train_s, val_s, test_s = tiny_config(tiny_dataset).splits()
    ids = [s.id for s in train_s + val_s + test_s]
    assert len(ids) == len(set(ids)) == 12 and val_s and test_s


def test_same_seed_same_weights(tiny_dataset, tmp_path):
    train(tiny_config(tiny_dataset), tmp_path / "a", progress=False)
    train(tiny_config(tiny_dataset), tmp_path / "b", progress=False)
    train(tiny_config(tiny_dataset, seed=1), tmp_path / "c", progress=False)
    a, b, c = (weights(tmp_path / r / "last.pt") for r in "abc")
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert not all(torch.equal(a[k], c[k]) for k in a)


def test_an_interrupted_run_resumes_exactly(tiny_dataset, tmp_path, monkeypatch):
    config = tiny_config(tiny_dataset, epochs=3)
    train(config, tmp_path / "straight", progress=False)
    calls = []

    def interrupt_in_epoch_2(model, dataset):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt  # Ctrl-C during the second epoch's validation
        return evaluate_model(model, dataset)

    monkeypatch.setattr(fit_module, "evaluate_model", interrupt_in_epoch_2)
    with pytest.raises(KeyboardInterrupt):
        train(config, tmp_path / "resumed", progress=False)
    monkeypatch.undo()
    assert read_checkpoint(tmp_path / "resumed" / "last.pt")["epoch"] == 1
    history = train(config, tmp_path / "resumed", resume=True, progress=False)
    assert [e["epoch"] for e in history["epochs"]] == [1, 2, 3]
    a, b = weights(tmp_path / "straight" / "last.pt"), weights(tmp_path / "resumed" / "last.pt")
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_a_constant_rate_run_can_be_extended(tiny_dataset, tmp_path):
    train(tiny_config(tiny_dataset, epochs=1, schedule="constant"), tmp_path / "run", progress=False)
    history = train(tiny_config(tiny_dataset, schedule="constant"), tmp_path / "run", resume=True, progress=False)
    assert [e["epoch"] for e in history["epochs"]] == [1, 2]
    with pytest.raises(InputError, match="epochs: 2 -> 3"):  # a cosine schedule depends on the total
        train(tiny_config(tiny_dataset, epochs=3), tmp_path / "run", resume=True, progress=False)


def test_resume_refuses_changed_settings(tiny_dataset, tmp_path):
    train(tiny_config(tiny_dataset, epochs=1), tmp_path / "run", progress=False)
    with pytest.raises(InputError, match="lr: 0.001 -> 0.01"):
        train(tiny_config(tiny_dataset, lr=0.01), tmp_path / "run", resume=True, progress=False)
    with pytest.raises(InputError, match="no .* to resume from"):
        train(tiny_config(tiny_dataset), tmp_path / "other", resume=True, progress=False)


def test_epochs_are_seeded_and_ranks_disjoint():
    config = TrainConfig(data="", batches_per_epoch=3, batch_size=4)
    assert epoch_indices(50, config, 0) == epoch_indices(50, config, 0) != epoch_indices(50, config, 1)
    r0, r1 = epoch_indices(50, config, 0, 0, 2), epoch_indices(50, config, 0, 1, 2)
    assert len(r0) == len(r1) == 12
    # Together the two ranks draw each position of the one seeded list exactly once (none twice, none lost).
    whole = np.random.default_rng([config.seed, 0]).integers(0, 50, size=24).tolist()
    assert [i for pair in zip(r0, r1) for i in pair] == whole


def test_best_pt_is_the_last_epoch_with_select_last(tiny_dataset, tmp_path):
    history = train(tiny_config(tiny_dataset, epochs=3, select="last"), tmp_path / "run", progress=False)
    assert history["best_epoch"] == 3 and read_checkpoint(tmp_path / "run" / "best.pt")["epoch"] == 3


def test_best_pt_is_the_best_validation_epoch(tiny_dataset, tmp_path):
    history = train(tiny_config(tiny_dataset, epochs=4), tmp_path / "run", progress=False)
    records = history["epochs"]
    # Best: highest validation accuracy, ties to the lower validation loss, the earlier epoch on a full tie.
    expected = max(records, key=lambda r: (r["val_accuracy"], -r["val_loss"], -r["epoch"]))["epoch"]
    assert len({(r["val_accuracy"], r["val_loss"]) for r in records}) > 1  # else any epoch would pass
    assert history["best_epoch"] == expected
    best = read_checkpoint(tmp_path / "run" / "best.pt")
    assert best["epoch"] == expected and best["validation"] == records[expected - 1]


def test_checkpoint_of_another_architecture_is_a_clear_error(tmp_path):
    save_checkpoint(tmp_path / "fcn.pt", build_model("fcn"), {"model": "fcn", "input": "rgb"})
    with pytest.raises(InputError, match="holds a fcn model for rgb input, but model 'agn' was expected"):
        load_model(tmp_path / "fcn.pt", model="agn")
    with pytest.raises(InputError, match="input 'depth' was expected"):
        load_model(tmp_path / "fcn.pt", input="depth")
    # Weights that do not fit the architecture named in the config.
    save_checkpoint(tmp_path / "lie.pt", build_model("fcn"), {"model": "agn", "input": "rgb"})
    with pytest.raises(InputError, match="do not fit a agn model"):
        load_model(tmp_path / "lie.pt")


def test_foreign_and_corrupt_files_are_clear_errors(tmp_path):
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(InputError, match="not a checkpoint of this kit"):
        read_checkpoint(tmp_path / "junk.pt")
    torch.save(build_model("agn").state_dict(), tmp_path / "bare.pt")  # a bare state_dict, no config
    with pytest.raises(InputError, match="not a checkpoint of this kit: expected a dict"):
        read_checkpoint(tmp_path / "bare.pt")
    with pytest.raises(InputError, match="not found"):
        read_checkpoint(tmp_path / "missing.pt")


def test_interrupted_save_keeps_the_old_checkpoint(tmp_path, monkeypatch):
    path = tmp_path / "last.pt"
    save_checkpoint(path, build_model("fcn"), {"model": "fcn", "input": "rgb"}, epoch=1)

    def broken_save(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(torch, "save", broken_save)
    with pytest.raises(KeyboardInterrupt):
        save_checkpoint(path, build_model("fcn"), {"model": "fcn", "input": "rgb"}, epoch=2)
    monkeypatch.undo()
    assert read_checkpoint(path)["epoch"] == 1 and [p.name for p in tmp_path.iterdir()] == ["last.pt"]


@pytest.mark.slow
def test_two_process_ddp_ends_with_identical_weights(tiny_dataset, tmp_path):
    with socket.socket() as s:  # a free port for the rendezvous (torchrun cannot take port 0)
        s.bind(("127.0.0.1", 0))
        port = str(s.getsockname()[1])
    env = os.environ | {"OMP_NUM_THREADS": "1"}
    cmd = [
        sys.executable,
        "-m",
        "torch.distributed.run",
        "--nproc_per_node",
        "2",
        "--master_addr",
        "127.0.0.1",
        "--master_port",
        port,
        "-m",
        "agn_lite",
        "train",
        "--data",
        str(tiny_dataset),
        "--model",
        "fcn",
        "--epochs",
        "2",
        "--batches-per-epoch",
        "2",
        "--batch-size",
        "2",
        "--val-fraction",
        "0.2",
        "--out",
        str(tmp_path / "ddp"),
    ]
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-3000:]
    digests = json.loads((tmp_path / "ddp" / "history.json").read_text())["ddp_weight_digests"]
    assert len(digests) == 2 and digests[0] == digests[1]


def test_the_split_depends_on_split_seed_only(tiny_dataset):
    ids = lambda config: [[s.id for s in part] for part in config.splits()]  # noqa: E731
    assert ids(tiny_config(tiny_dataset, seed=0)) == ids(tiny_config(tiny_dataset, seed=1))
    assert ids(tiny_config(tiny_dataset, split_seed=1)) != ids(tiny_config(tiny_dataset))


def test_no_test_split_and_k_folds(tiny_dataset):
    train_s, val_s, test_s = tiny_config(tiny_dataset, test_fraction=0).splits()
    assert test_s == [] and len(train_s) + len(val_s) == 12
    tests = [tiny_config(tiny_dataset, folds=3, fold=k).splits()[2] for k in range(3)]
    ids = [s.id for part in tests for s in part]
    assert sorted(ids) == sorted(set(ids)) and len(ids) == 12  # every image tested exactly once
    for k, part in enumerate(tests):
        train_s, val_s, _ = tiny_config(tiny_dataset, folds=3, fold=k).splits()
        assert not {s.id for s in part} & {s.id for s in train_s + val_s}
    with pytest.raises(InputError, match="fold"):
        train(tiny_config(tiny_dataset, folds=3, fold=3), "unused", progress=False)


def test_init_starts_from_the_given_weights(tiny_dataset, tmp_path):
    train(tiny_config(tiny_dataset, epochs=1), tmp_path / "a", progress=False)
    model = build_model("fcn")
    train_module.initial_weights(model, tiny_config(tiny_dataset, init=str(tmp_path / "a" / "last.pt")))
    a = weights(tmp_path / "a" / "last.pt")
    assert all(torch.equal(model.state_dict()[k], a[k]) for k in a)
    with pytest.raises(InputError, match="holds a fcn model"):
        train_module.initial_weights(
            build_model("agn"), tiny_config(tiny_dataset, model="agn", init=str(tmp_path / "a" / "last.pt"))
        )


def test_fine_tuning_defaults_to_its_own_learning_rate(tmp_path):
    from agn_lite.commands.cli import build_parser

    assert TrainConfig(data="d").lr == train_module.PAPER_LR == 1e-3  # from scratch: the paper's
    assert TrainConfig(data="d", init="w.pt").lr == train_module.FINE_TUNE_LR < train_module.PAPER_LR
    assert TrainConfig(data="d", init="w.pt", lr=0.01).lr == 0.01  # a given rate wins
    args = build_parser().parse_args(["train", "--lr", "0.002", "--out", str(tmp_path)])
    assert args.lr == 0.002 and isinstance(args.lr, float)
    with pytest.raises(InputError, match="--lr: invalid float value: 'fast'"):
        build_parser().parse_args(["train", "--lr", "fast", "--out", str(tmp_path)])


def test_attention_loss_trains_the_gates_and_is_recorded(tiny_dataset, tmp_path):
    plain = tiny_config(tiny_dataset, model="agn")
    supervised = tiny_config(tiny_dataset, model="agn", attention_loss=0.5)
    epochs = []
    train(plain, tmp_path / "plain", progress=False)
    train(supervised, tmp_path / "att", progress=False, on_epoch=epochs.append)
    a, b = weights(tmp_path / "plain" / "last.pt"), weights(tmp_path / "att" / "last.pt")
    assert not torch.equal(a["gate1.psi.weight"], b["gate1.psi.weight"])
    assert read_checkpoint(tmp_path / "att" / "best.pt")["config"]["attention_loss"] == 0.5
    assert [e["epoch"] for e in epochs] == [1, 2]


@pytest.mark.parametrize(
    "setting, value, message",
    [
        ("background", 1.5, "--background: expected a number from 0 to 1, got 1.5"),
        ("background", -0.1, "--background: expected a number from 0 to 1"),
        ("max_shift", -1.0, "--max-shift: expected a number from 0 to 224"),
        ("max_shift", 300.0, "--max-shift: expected a number from 0 to 224, got 300"),
    ],
)
def test_crop_placement_settings_out_of_range_are_refused_by_their_flag(setting, value, message):
    with pytest.raises(InputError, match=message):
        TrainConfig(data="d", **{setting: value}).validate()


def test_runs_stored_before_crop_placement_settings_read_as_what_they_used():
    old = dataclasses.asdict(TrainConfig(data="d"))
    del old["background"], old["max_shift"]
    stored = train_module.as_trained(old)
    assert stored["background"] == 0.0 and stored["max_shift"] == 20.0  # the crops those runs were trained on
    assert train_module.as_trained(old | {"background": 0.3})["background"] == 0.3
