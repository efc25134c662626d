"""Run folders: one training run per ``--out`` folder, nothing lost, nothing mixed.

:func:`train <agn_lite.training.train.train>` holds its folder with :func:`run_folder` for the
whole run:

* **A lock.** ``train.lock`` names the holder (pid, host, start time). A second run on
  the same folder refuses, naming it. A lock left by a killed run (its process is gone)
  is taken over, so ``kill -9`` then ``--resume`` just works.
* **No silent replacement.** A folder that already holds a run (``best.pt``,
  ``last.pt`` or ``history.json``) is refused unless the run is resumed (``--resume``)
  or explicitly replaced (``--overwrite``).
* **No replacement that loses the old run.** ``--overwrite`` deletes nothing up front:
  the old run is moved aside only once every check has passed, and removed only once
  the new run has written its first complete set of files (:class:`RunFolder`); if the
  new run fails or is killed before that, the old one is put back (at the latest by the
  next run on the folder). A journal names the step it is at, so a kill between any two
  of its renames leaves a state the next run finishes or undoes, and ``evaluate``
  refuses a folder in between (:func:`replacement_in_progress`).
* **No leftovers.** Temporary files of an interrupted atomic write are removed, and a
  run that stops before writing anything leaves no new empty folder behind.

On resume, :func:`read_last_checkpoint` checks that ``last.pt`` really can continue a
run, :func:`changed_settings` compares the old and new settings, and
:func:`repair_history` rewrites ``history.json`` from the copy inside ``last.pt``.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import socket
import time
from pathlib import Path

from ..checkpoint import read_checkpoint, write_json
from ..checks import output_dir
from ..environment import stored_data_dir
from ..errors import InputError

RUN_FILES = ("best.pt", "last.pt", "history.json")
LOCK_NAME = "train.lock"
ASIDE_NAME = ".replaced-run"  # where --overwrite keeps the old run until the new one has written its files
JOURNAL_NAME = ".overwrite.json"  # the step an --overwrite is at (see RunFolder)


class RunFolder:
    """The folder :func:`run_folder` holds for one run; ``path`` is the folder.

    With ``--overwrite`` the old run stays untouched while the new one checks its
    settings, data and ``--init``. Then the journal (``.overwrite.json``) records each
    step before it is taken, and :func:`_settle_replaced_run` reads it to finish or undo
    a replacement that stopped:

    * ``"aside"``: the folder holds only files of the old run, the rest are in
      ``.replaced-run`` (:meth:`start` moves them there): undone by moving them back;
    * ``"new"``: the old run is all in ``.replaced-run``, the folder holds only files of
      the new run, perhaps not all of them yet: undone by deleting those first;
    * ``"done"``: the new run has written its first complete set of files
      (:meth:`checkpoint_written`): finished by removing ``.replaced-run``.
    """

    def __init__(self, path: Path, replace=()):
        self.path = path
        self._replace = list(replace)  # the old run's files that --overwrite replaces
        self._replacing = False  # the old run is aside, the new one has not written its files yet

    def start(self) -> None:
        """Every check has passed: move the run that is replaced aside (nothing to do otherwise)."""
        if self._replace:
            _set_phase(self.path, "aside")
            aside = self.path / ASIDE_NAME
            aside.mkdir(exist_ok=True)
            for name in self._replace:
                os.replace(self.path / name, aside / name)
            _set_phase(self.path, "new")
            self._replace, self._replacing = [], True

    def checkpoint_written(self) -> None:
        """The new run has written a complete set of files: the replaced run can go."""
        if self._replacing:
            _set_phase(self.path, "done")
            self._replacing = False
        _settle_replaced_run(self.path)


@contextlib.contextmanager
def run_folder(out_dir, resume: bool = False, overwrite: bool = False):
    """Hold ``out_dir`` for one training run (see the module docstring); yields a :class:`RunFolder`.

    Raises :class:`~agn_lite.errors.InputError` before any work when the folder cannot
    be written, is held by another run, or holds a run that is neither resumed nor
    overwritten. Under ``torchrun`` only rank 0, the process that writes, holds it.
    """
    out_dir = Path(out_dir)
    if resume and overwrite:
        raise InputError("--resume continues the run in --out and --overwrite replaces it: pass only one of them")
    if int(os.environ.get("RANK", "0")) != 0:
        yield RunFolder(out_dir)
        return
    output_dir(out_dir, "--out")
    created = [p for p in (out_dir, *out_dir.parents) if not p.exists()]  # deepest first
    try:
        with _lock(out_dir, LOCK_NAME):
            for name in (*RUN_FILES, JOURNAL_NAME):  # what an atomic write killed half-way left behind
                for tmp in out_dir.glob(f".{name}.*.tmp"):
                    tmp.unlink(missing_ok=True)
            _settle_replaced_run(out_dir)  # a replacement killed (kill -9) before its first files
            existing = [name for name in RUN_FILES if (out_dir / name).exists()]
            if existing and not resume and not overwrite:
                raise InputError(
                    f"--out '{out_dir}' already holds a training run ({', '.join(existing)}): "
                    f"continue it with --resume, replace it with --overwrite, or choose another --out"
                )
            try:
                yield RunFolder(out_dir, replace=existing if overwrite else ())
            finally:
                _settle_replaced_run(out_dir)
    finally:
        for folder in created:
            with contextlib.suppress(OSError):  # not empty: the run wrote something, keep it
                folder.rmdir()


def _settle_replaced_run(out_dir: Path) -> None:
    """Finish or undo a replacement by ``--overwrite`` that stopped, as its journal says (see :class:`RunFolder`)."""
    journal, aside = out_dir / JOURNAL_NAME, out_dir / ASIDE_NAME
    phase = _phase(out_dir)
    if phase is None:
        if not aside.is_dir():
            return
        phase = "done" if (out_dir / "last.pt").is_file() else "new"  # set aside by a kit without the journal
    if phase == "done":
        shutil.rmtree(aside, ignore_errors=True)
    else:
        if phase == "new":
            for name in RUN_FILES:  # the new run's first files, not all of them: it cannot resume
                (out_dir / name).unlink(missing_ok=True)
            _set_phase(out_dir, "aside")
        if aside.is_dir():
            for path in aside.iterdir():
                os.replace(path, out_dir / path.name)
            aside.rmdir()
    journal.unlink(missing_ok=True)


def _phase(out_dir: Path) -> str | None:
    """The step the journal of an ``--overwrite`` in ``out_dir`` records; None without a journal."""
    journal = out_dir / JOURNAL_NAME
    if not journal.exists():
        return None
    try:
        phase = json.loads(journal.read_text()).get("phase")
    except (OSError, ValueError, AttributeError):
        phase = None
    if phase not in ("aside", "new", "done"):
        raise InputError(
            f"'{journal}' cannot be read (expected the journal of an interrupted --overwrite): "
            f"'{out_dir / ASIDE_NAME}' may hold the replaced run; move its files back by hand"
        )
    return phase


def _set_phase(out_dir: Path, phase: str) -> None:
    write_json(out_dir / JOURNAL_NAME, {"phase": phase})


def replacement_in_progress(folder) -> bool:
    """True when ``folder`` is half-way through an ``--overwrite`` (the old run aside, the new one incomplete).

    Its files then belong to neither run; the next ``train`` on the folder finishes or
    undoes the replacement.
    """
    folder = Path(folder)
    phase = _phase(folder)
    if phase is None:
        return (folder / ASIDE_NAME).is_dir() and not (folder / "last.pt").is_file()
    return phase != "done"


@contextlib.contextmanager
def _lock(folder: Path, name: str):
    """Make ``folder`` and hold lock file ``folder/name``, naming this process, for the duration of the block."""
    path = folder / name
    holder = {"pid": os.getpid(), "host": socket.gethostname(), "started": time.strftime("%Y-%m-%d %H:%M:%S")}
    for attempt in (1, 2):
        try:
            folder.mkdir(parents=True, exist_ok=True)
            fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)  # atomic: exactly one run wins
            break
        except FileExistsError:
            other = _read_holder(path)
            if attempt == 1 and _is_dead(other):
                # Left by a killed run. (Two runs taking over one stale lock in the same
                # instant could both succeed: rare enough not to need more machinery.)
                path.unlink(missing_ok=True)
                continue
            who = f"pid {other['pid']} on {other['host']}, started {other['started']}" if other else "holder unknown"
            raise InputError(
                f"--out '{folder}' is in use by another training run ({who}): wait for it to end "
                f"or choose another --out (if no such run is alive, delete '{path}')"
            ) from None
        except OSError as e:
            raise InputError(f"--out '{folder}': cannot write in it ({e.strerror})") from None
    try:
        with os.fdopen(fd, "w") as f:
            json.dump(holder, f)
    except OSError as e:  # a full disk: an empty lock left behind would block the folder ("holder unknown")
        path.unlink(missing_ok=True)
        raise InputError(f"--out '{folder}': cannot write in it ({e.strerror})") from None
    try:
        yield
    finally:
        path.unlink(missing_ok=True)


def _read_holder(path: Path) -> dict | None:
    """The holder a lock file names, or None if it cannot be read (e.g. still being written)."""
    try:
        holder = json.loads(path.read_text())
        return holder if isinstance(holder, dict) and {"pid", "host", "started"} <= holder.keys() else None
    except (OSError, ValueError):
        return None


def _is_dead(holder: dict | None) -> bool:
    """True when ``holder`` is a process of this machine that no longer runs.

    Only on POSIX, where signal 0 asks "does this pid exist?" (on Windows ``os.kill``
    would end the process instead), and only for this host: another machine's
    processes cannot be seen from here.
    """
    if holder is None or os.name != "posix" or holder["host"] != socket.gethostname():
        return False
    try:
        os.kill(int(holder["pid"]), 0)
    except ProcessLookupError:
        return True
    except (OSError, TypeError, ValueError):  # PermissionError: alive, but another user's
        pass
    return False


def read_last_checkpoint(path, map_location="cpu") -> dict:
    """Load ``last.pt`` for ``--resume``: a checkpoint with its epoch, optimiser state and history.

    A ``best.pt`` (weights only) or a shipped checkpoint copied in its place is refused
    with an :class:`~agn_lite.errors.InputError` that says so.
    """
    payload = read_checkpoint(path, map_location)
    history = payload.get("history")
    try:
        ok = (
            isinstance(payload.get("epoch"), int)
            and isinstance(payload.get("optimizer"), dict)
            and isinstance(json.loads(history), dict)
        )
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise InputError(
            f"--resume: '{path}' holds weights but no epoch, optimiser state and history (a best.pt?): "
            f"only the last.pt that train writes can be resumed"
        )
    return payload


def repair_history(out_dir, history: dict) -> None:
    """Rewrite ``out_dir/history.json`` from ``history`` (the copy saved in ``last.pt``) unless it already matches.

    ``last.pt`` is written first, ``history.json`` second: a run killed between the two
    leaves the history one epoch short, and this puts it right on ``--resume``.
    """
    path = Path(out_dir) / "history.json"
    try:
        if json.loads(path.read_text()) == history:
            return
    except (OSError, ValueError):  # missing or half-written: rewrite it
        pass
    write_json(path, history)


def changed_settings(old: dict, new: dict, keys) -> list[str]:
    """``"key: old -> new"`` for each of ``keys`` whose value differs; data and init are compared as resolved paths."""

    def same(key):
        if key == "data" and old.get(key) and new.get(key):
            return stored_data_dir(old[key]).resolve() == stored_data_dir(new[key]).resolve()
        if key == "init" and old.get(key) and new.get(key):  # "w.pt" and "/home/me/w.pt" are one file
            return Path(old[key]).resolve() == Path(new[key]).resolve()
        return old.get(key) == new.get(key)

    return [f"{k}: {old.get(k)!r} -> {new.get(k)!r}" for k in keys if not same(k)]
