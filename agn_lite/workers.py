"""Worker processes that end when their parent does (``reproduce``'s training workers and their manager).

Standard library only, so a worker that only needs this starts without loading torch.
"""

from __future__ import annotations

import os
import threading
import time


def exit_with_parent(parent: int) -> None:
    """In a worker: a thread that ends this process once ``parent`` is gone.

    Without it, killing ``reproduce`` left its workers training (~1 GB) and writing run
    folders with no one to read them. When a parent dies its children get a new parent
    (``os.getppid()`` changes), which a poll every half second notices, on any system
    (no Linux-only ``prctl``).
    """

    def watch():
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, daemon=True, name="exit-with-parent").start()
