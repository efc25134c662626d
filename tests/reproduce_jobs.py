"""Stand-ins for reproduce's training jobs, run in worker processes by tests/test_reproduce.py.

Light on purpose (no torch): a spawned worker that imports only this starts in a fraction of a second.
"""

import os
import signal
import threading
import time
from dataclasses import dataclass
from pathlib import Path


@dataclass
class Job:
    """What ``reproduce._train_all`` reads of a TrainConfig before handing it to a worker."""

    epochs: int = 1
    batches_per_epoch: int = 1


def killed(config, run_dir, *args):
    """A worker killed mid-run (by a user, or by the system when memory runs out).

    It first checks that reproduce started it with its parent watchdog; if not, it fails
    with another error than the BrokenProcessPool the test expects.
    """
    if not any(t.name == "exit-with-parent" for t in threading.enumerate()):
        raise RuntimeError("worker started without exit_with_parent")
    os.kill(os.getpid(), signal.SIGKILL)


def forever(config, run_dir, *args):
    """A worker that trains 'forever': its pid is left beside its run folder."""
    Path(f"{run_dir}.pid").write_text(str(os.getpid()))
    while True:
        time.sleep(0.1)
