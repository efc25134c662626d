"""The dataset on disk: Cornell-format files, the marker of what generated them, the default folder.

File layout of :func:`generate_dataset` (ids start at 0100, like Cornell)::

    out_dir/pcd0100r.png      RGB, 640x480
    out_dir/pcd0100d.tiff     float32 depth in metres (deflate-compressed)
    out_dir/pcd0100cpos.txt   positive rectangles (Cornell format, CRLF)
    out_dir/pcd0100cneg.txt   negative rectangles
    ...
    out_dir/objects.csv       id,object  (e.g. 0100,pen-003): for object-wise splits
    out_dir/synthetic.json    what generated the folder (n, seed, generator version)

:func:`ensure_dataset` is the kit's default data folder: it generates :data:`DEFAULT_N`
images there on first use.
"""

from __future__ import annotations

import contextlib
import csv
import functools
import hashlib
import io
import json
import multiprocessing
import os
import shutil
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import cv2
from tqdm.auto import tqdm

from .. import checks
from ..environment import DATA_ENV_VAR, default_data_dir
from ..errors import InputError
from ..grasp import cornell_rectangles_bytes
from ..workers import exit_with_parent, quiet_interrupts
from .scene import Scene, render_scene

#: Images in the default set: about 135 objects (its size on disk and time on first use: README).
DEFAULT_N = 500
#: Bump when the generator's output changes, so stale default sets are regenerated.
GENERATOR_VERSION = 3
FIRST_ID = 100
MARKER_NAME = "synthetic.json"

# Lossless: deflate after TIFF's horizontal-difference predictor (smaller than deflate alone on these
# quantised depths: neighbouring depths differ little). OpenCV, tifffile (imageio) and Pillow read it
# as is; the floating-point predictor is smaller still, but tifffile then needs the extra 'imagecodecs' package.
_TIFF_PARAMS = [
    cv2.IMWRITE_TIFF_COMPRESSION,
    cv2.IMWRITE_TIFF_COMPRESSION_ADOBE_DEFLATE,
    cv2.IMWRITE_TIFF_PREDICTOR,
    cv2.IMWRITE_TIFF_PREDICTOR_HORIZONTAL,
]
_PNG_PARAMS = [cv2.IMWRITE_PNG_COMPRESSION, 6]


def _encode(ext, image, params) -> bytes:
    """An image encoded by OpenCV as ``ext`` (".png", ".tiff")."""
    ok, buf = cv2.imencode(ext, image, params)
    if not ok:  # pragma: no cover
        raise RuntimeError(f"OpenCV could not encode a {ext} image")
    return buf.tobytes()


def _scene_files(sample_id: str, scene: Scene) -> dict[str, bytes]:
    """One scene's four Cornell files, ``{file name: contents}``."""
    return {
        f"pcd{sample_id}r.png": _encode(".png", cv2.cvtColor(scene.rgb, cv2.COLOR_RGB2BGR), _PNG_PARAMS),
        f"pcd{sample_id}d.tiff": _encode(".tiff", scene.depth, _TIFF_PARAMS),
        f"pcd{sample_id}cpos.txt": cornell_rectangles_bytes(scene.positives),
        f"pcd{sample_id}cneg.txt": cornell_rectangles_bytes(scene.negatives),
    }


def _marker(n: int, seed: int) -> dict:
    """What ``synthetic.json`` holds for a set of ``n`` images of ``seed``."""
    return {"generator": "agn_lite.synthetic", "version": GENERATOR_VERSION, "n": int(n), "seed": int(seed)}


def read_marker(folder: Path) -> dict | None:
    """The settings a synthetic set was generated with (``synthetic.json``), or None for other data."""
    try:
        return json.loads((folder / MARKER_NAME).read_text())
    except (OSError, ValueError):
        return None


def sample_id(index: int) -> str:
    """The Cornell-style id of image ``index``: 0 -> ``"0100"``."""
    return f"{FIRST_ID + index:04d}"


def generate_dataset(out_dir, n: int = DEFAULT_N, seed: int = 0, progress: bool = True) -> list[Path]:
    """Write ``n`` synthetic Cornell-format samples into ``out_dir``; return their RGB paths.

    Files are named ``pcdXXXX{r.png,d.tiff,cpos.txt,cneg.txt}`` from id 0100 on, plus
    ``objects.csv`` (``id,object``) and ``synthetic.json``. The same ``(n, seed)`` gives
    byte-identical files. A folder holding other Cornell files (not made by this
    generator) is refused rather than mixed with synthetic ones; an earlier synthetic
    set, or a half-finished one, is replaced. Shows a progress bar when ``progress`` is true.

    The set is written into a hidden temporary folder beside ``out_dir``
    (``.NAME-partial-PID-...``) and moved into place once complete, so a generation
    killed midway never leaves a half set that looks finished (:func:`is_partial`);
    what killed generations left behind is removed first.
    """
    n = checks.count(n, "--n (the number of synthetic images)")
    seed = checks.count(seed, "--seed", minimum=0, maximum=2**32 - 1)
    out = Path(os.path.abspath(checks.output_dir(out_dir, "--out")))  # abspath: "." has no name to put beside
    old = sorted(out.glob("pcd*")) if out.is_dir() else []
    if old and read_marker(out) is None and not is_partial(out):  # before any work
        raise InputError(
            f"'{out}' already holds Cornell-format files (e.g. '{old[0].name}') that the "
            f"generator did not write; choose an empty folder for the synthetic set"
        )
    out.parent.mkdir(parents=True, exist_ok=True)
    _remove_leftovers(out)
    try:
        tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}-partial-{os.getpid()}-", dir=out.parent))
    except OSError as e:
        raise InputError(f"--out '{out}': cannot write in '{out.parent}' ({e.strerror})") from None
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o777 & ~umask)  # mkdtemp makes folders private (0700); give the set the usual mode
    try:
        _write_set(tmp, n, seed, progress)
        _move_into_place(tmp, out)
    except OSError as e:  # a full disk: one line; the partial set is removed below
        raise InputError(
            f"--out '{out}': cannot write the synthetic set ({e.strerror or e}); nothing was kept"
        ) from None
    finally:
        shutil.rmtree(tmp, ignore_errors=True)  # already gone when it was renamed into place
    return [out / f"pcd{sample_id(i)}r.png" for i in range(n)]


#: Images per worker process below which the set is drawn in this process (a worker takes about a
#: second to start, an image a fifth of one).
IMAGES_PER_WORKER = 25


def _write_set(folder: Path, n: int, seed: int, progress: bool) -> None:
    """Render and write the whole set into ``folder``; ``synthetic.json`` says "not complete" until the end.

    Image k depends on ``(seed, k)`` only, so the images are drawn on every core at once
    and the files are byte-identical to drawing them one by one.
    """
    (folder / MARKER_NAME).write_text(json.dumps(_marker(n, seed) | {"complete": False}) + "\n")
    draw = functools.partial(_draw_sample, seed=seed)
    rows = []
    with _worker_pool(n) as pool:
        samples = pool.map(draw, range(n), chunksize=4) if pool else map(draw, range(n))
        bar = tqdm(samples, total=n, desc="synthetic Cornell set", unit="img", disable=not progress)
        for sid, object_id, files in bar:
            for name, contents in files.items():  # written here only: a worker never writes into the folder
                (folder / name).write_bytes(contents)
            rows.append((sid, object_id))
    text = io.StringIO(newline="")
    table = csv.writer(text, lineterminator="\n")
    table.writerow(["id", "object"])
    table.writerows(rows)
    (folder / "objects.csv").write_bytes(text.getvalue().encode("ascii"))
    (folder / MARKER_NAME).write_text(json.dumps(_marker(n, seed), sort_keys=True) + "\n")  # last: complete


@contextlib.contextmanager
def _worker_pool(n: int):
    """A process per core for a set of ``n`` images, or None where that would not pay."""
    workers = min(os.cpu_count() or 1, n // IMAGES_PER_WORKER)
    if workers < 2:
        yield None
        return
    # spawn, as reproduce's workers: a clean interpreter on every system; they end if this process is killed
    context = multiprocessing.get_context("spawn")
    pool = ProcessPoolExecutor(workers, context, initializer=_start_worker, initargs=(os.getpid(),))
    try:
        yield pool
    finally:
        pool.shutdown(cancel_futures=True)  # after an error: the images not drawn yet are not drawn


def _start_worker(parent: int) -> None:
    """In a worker: one OpenCV thread (the pool already has a process per core); end with ``parent``;
    a Ctrl+C ends it without a traceback (this process reports it)."""
    cv2.setNumThreads(1)
    exit_with_parent(parent)
    quiet_interrupts()


def _draw_sample(index: int, seed: int) -> tuple[str, str, dict[str, bytes]]:
    """Image ``index`` of ``seed``, rendered and encoded: ``(id, object, {file name: contents})``."""
    scene = render_scene(index, seed)
    sid = sample_id(index)
    return sid, scene.object_id, _scene_files(sid, scene)


def _move_into_place(tmp: Path, out: Path) -> None:
    """Move the complete set in ``tmp`` to ``out``.

    A missing ``out`` is one rename (atomic). An existing one (empty, or an older
    synthetic set) keeps its other files: it is marked "not complete" first, its old
    samples are removed, the new files moved in and the complete marker moved last, so
    a kill in between leaves a folder that :func:`is_partial` recognises.
    """
    if not out.exists():  # (an existing folder is kept: it may be the shell's current folder)
        try:
            os.rename(tmp, out)
            return
        except OSError:
            if not out.is_dir():  # not another process creating it meanwhile
                raise
    marker = (tmp / MARKER_NAME).read_text()
    if (out / MARKER_NAME).is_file() and (out / MARKER_NAME).read_text() == marker:
        return  # another process has just generated the same set here: keep it
    (out / MARKER_NAME).write_text(json.dumps({"generator": "agn_lite.synthetic", "complete": False}) + "\n")
    for path in out.glob("pcd*"):
        path.unlink()
    for path in sorted(tmp.iterdir()):
        if path.name != MARKER_NAME:
            os.replace(path, out / path.name)
    os.replace(tmp / MARKER_NAME, out / MARKER_NAME)


def _remove_leftovers(out: Path) -> None:
    """Remove the ``.NAME-partial-PID-*`` / ``.NAME-old-*`` folders of generations whose process is gone."""
    for prefix in (f".{out.name}-partial-", f".{out.name}-old-"):
        for folder in out.parent.glob(f"{prefix}*"):
            pid = folder.name[len(prefix) :].split("-")[0]
            if not (pid.isdigit() and _alive(int(pid))):  # no pid: left by an older kit
                shutil.rmtree(folder, ignore_errors=True)


def _alive(pid: int) -> bool:
    """True unless process ``pid`` surely no longer runs (on POSIX, signal 0 asks; elsewhere assume alive)."""
    if os.name != "posix":
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # PermissionError: alive, another user's
        pass
    return True


#: SHA-256 of ``pcd0100r.png`` of seed 0 as generator version 2 wrote it. Kits before
#: ``synthetic.json`` said "not complete" wrote straight into the folder: a folder that
#: starts with this exact image, without the marker and ``objects.csv`` written at the
#: end, is such a half-finished set (of seed 0, the default).
_LEGACY_FIRST_IMAGE = "10454e7baecfa7ce5d697da74c95cfcd56ffe2fefa6189975cf44caf9b6b3205"


def is_partial(folder) -> bool:
    """True when ``folder`` holds a synthetic set whose generation did not finish (killed, crashed).

    Such a folder is never used as data: ``synth`` and :func:`ensure_dataset` replace
    it, ``train`` and ``evaluate`` refuse it (:func:`check_complete`).
    """
    folder = Path(folder)
    marker = read_marker(folder)
    if marker is not None:
        return isinstance(marker, dict) and marker.get("complete") is False
    first = folder / f"pcd{sample_id(0)}r.png"
    if (folder / "objects.csv").exists() or not first.is_file():
        return False
    try:
        return hashlib.sha256(first.read_bytes()).hexdigest() == _LEGACY_FIRST_IMAGE
    except OSError:
        return False


def check_complete(folder, flag: str = "--data") -> None:
    """Raise an :class:`InputError` when ``folder`` is a half-finished synthetic set (:func:`is_partial`)."""
    if is_partial(folder):
        raise InputError(
            f"{flag} '{folder}' holds a synthetic set whose generation did not finish (interrupted?): "
            f"generate it again with 'python -m agn_lite synth --out {folder}'"
        )


def ensure_dataset(path=None, n: int = DEFAULT_N, seed: int = 0, progress: bool = True) -> Path:
    """The data folder, generating the synthetic set there on first use; returns its path.

    * ``path=None`` and ``$AGN_LITE_DATA`` set: that folder is the user's own data (e.g.
      a real Cornell download) and is returned untouched; the loaders complain if it
      holds no sample.
    * Otherwise (``path`` or :func:`~agn_lite.environment.default_data_dir`): a folder already
      generated with the same ``n``, ``seed`` and generator version is returned as is; a
      missing one, a half-finished one (:func:`is_partial`) or one made with other
      settings is generated (with a progress bar) by :func:`generate_dataset`, which
      moves it into place only once complete. A non-empty folder the generator did not
      make is returned untouched.
    """
    if path is None and os.environ.get(DATA_ENV_VAR):
        return default_data_dir()
    target = Path(path).expanduser() if path is not None else default_data_dir()
    if read_marker(target) == _marker(n, seed):
        if target.parent.is_dir():
            _remove_leftovers(target)  # e.g. of a second first use killed while this one finished
        return target
    if read_marker(target) is None and target.is_dir() and any(target.iterdir()) and not is_partial(target):
        return target  # someone's own data: never overwrite it
    generate_dataset(target, n=n, seed=seed, progress=progress)
    return target
