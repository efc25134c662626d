"""Worker processes that end when their parent does (``reproduce``'s training workers and their manager).

Standard library only, so a worker that only needs this starts without loading torch.
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
import time


def exit_with_parent(parent: int) -> None:
    """In a worker: a thread that ends this process once ``parent`` is gone.

    Without it, killing ``reproduce`` left its workers training (holding their memory) and writing run
    folders with no one to read them. When a parent dies its children get a new parent
    (``os.getppid()`` changes), which a poll every half second notices, on any system
    (no Linux-only ``prctl``).
    """

    def watch():
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, daemon=True, name="exit-with-parent").start()


def start_worker(parent: int) -> None:
    """A worker's initializer, here so that starting it imports nothing heavy: end with ``parent``, quiet Ctrl+C."""
    exit_with_parent(parent)
    quiet_interrupts()


_in_job = False  # whether this worker is running a job that cleans up after itself (see job)


def quiet_interrupts() -> None:
    """In a worker: Ctrl+C (which reaches every process of the terminal's group) prints no traceback.

    The parent reports the interruption in one line. Between jobs (waiting, or importing
    the next one's modules) the worker just exits; inside :func:`job` it is interrupted
    as usual, so the job's clean-up runs (a training run removes its lock) and the
    parent receives the KeyboardInterrupt as the job's result, not as printed text.
    """
    signal.signal(signal.SIGINT, _interrupted)


def _interrupted(signum, frame) -> None:
    if _in_job:
        raise KeyboardInterrupt
    os._exit(128 + signal.SIGINT)  # the status of a process ended by the signal


@contextlib.contextmanager
def job():
    """Mark the block as a job that Ctrl+C interrupts, clean-up included, instead of ending (see above)."""
    global _in_job
    _in_job = True
    try:
        yield
    finally:
        _in_job = False
