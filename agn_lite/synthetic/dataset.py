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

import csv
import io
import json
import os
import shutil
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import cv2
from tqdm.auto import tqdm

from .. import checks
from ..config import DATA_ENV_VAR, default_data_dir
from ..errors import InputError
from ..grasp import save_cornell_rectangles
from .scene import Scene, render_scene

#: Images in the default set (about 135 objects), generated in 48 s (2 idle CPU cores) to 2 minutes on first use
#: (141 MB on disk; measured on 2 CPU cores). Measured: AGN trained on 200 images reached 65% on the test
#: split, on 500 images 82% -- the 7k-parameter net needs the variety.
DEFAULT_N = 500
#: Bump when the generator's output changes, so stale default sets are regenerated.
GENERATOR_VERSION = 3
FIRST_ID = 100
MARKER_NAME = "synthetic.json"

# Lossless: deflate after TIFF's horizontal-difference predictor (measured 1.4x smaller than deflate alone
# on these quantised depths). OpenCV, tifffile (imageio) and Pillow read it as is; the floating-point
# predictor is smaller still, but tifffile then needs the extra 'imagecodecs' package.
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


def _write_scene(folder: Path, sample_id: str, scene: Scene) -> Path:
    """Write one scene's four Cornell files; return the RGB image's path."""
    rgb = folder / f"pcd{sample_id}r.png"
    rgb.write_bytes(_encode(".png", cv2.cvtColor(scene.rgb, cv2.COLOR_RGB2BGR), _PNG_PARAMS))
    (folder / f"pcd{sample_id}d.tiff").write_bytes(_encode(".tiff", scene.depth, _TIFF_PARAMS))
    save_cornell_rectangles(folder / f"pcd{sample_id}cpos.txt", scene.positives)
    save_cornell_rectangles(folder / f"pcd{sample_id}cneg.txt", scene.negatives)
    return rgb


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
    set in the folder is replaced. Shows a progress bar when ``progress`` is true.
    """
    n = checks.count(n, "--n (the number of synthetic images)")
    seed = checks.count(seed, "--seed", minimum=0, maximum=2**32 - 1)
    out = checks.output_dir(out_dir, "--out")  # before any old file is removed
    out.mkdir(parents=True, exist_ok=True)
    old = sorted(out.glob("pcd*"))
    if old:
        if read_marker(out) is None:
            raise InputError(
                f"'{out}' already holds Cornell-format files (e.g. '{old[0].name}') that the "
                f"generator did not write; choose an empty folder for the synthetic set"
            )
        for path in old:
            path.unlink()
    (out / MARKER_NAME).unlink(missing_ok=True)
    rows, writes = [], []
    # encoding and writing (OpenCV and file I/O release the GIL) overlap the next render
    with ThreadPoolExecutor(max_workers=1) as writer:
        for index in tqdm(range(n), desc="synthetic Cornell set", unit="img", disable=not progress):
            scene = render_scene(index, seed)
            sid = sample_id(index)
            writes.append(writer.submit(_write_scene, out, sid, scene))
            rows.append((sid, scene.object_id))
            if len(writes) > 2:
                writes[-3].result()  # keep at most two scenes waiting; re-raises a write error
        paths = [w.result() for w in writes]
    text = io.StringIO(newline="")
    table = csv.writer(text, lineterminator="\n")
    table.writerow(["id", "object"])
    table.writerows(rows)
    (out / "objects.csv").write_bytes(text.getvalue().encode("ascii"))
    (out / MARKER_NAME).write_text(json.dumps(_marker(n, seed), sort_keys=True) + "\n")
    return paths


def ensure_dataset(path=None, n: int = DEFAULT_N, seed: int = 0, progress: bool = True) -> Path:
    """The data folder, generating the synthetic set there on first use; returns its path.

    * ``path=None`` and ``$AGN_LITE_DATA`` set: that folder is the user's own data (e.g.
      a real Cornell download) and is returned untouched; the loaders complain if it
      holds no sample.
    * Otherwise (``path`` or :func:`~agn_lite.config.default_data_dir`): a folder already
      generated with the same ``n``, ``seed`` and generator version is returned as is; a
      missing one is generated (with a progress bar) into a temporary sibling folder that
      is renamed into place at the end, so an interrupted run never leaves a half set
      behind. A synthetic set made with other settings is replaced; a non-empty folder
      the generator did not make is returned untouched.
    """
    if path is None and os.environ.get(DATA_ENV_VAR):
        return default_data_dir()
    target = Path(path).expanduser() if path is not None else default_data_dir()
    marker = read_marker(target)
    if marker == _marker(n, seed):
        return target
    if marker is None and target.is_dir() and any(target.iterdir()):
        return target  # someone's own data: never overwrite it
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}-partial-", dir=target.parent))
    try:
        generate_dataset(tmp, n=n, seed=seed, progress=progress)
        old = None
        if target.exists():  # an empty folder, or a synthetic set made with other settings
            old = Path(tempfile.mkdtemp(prefix=f".{target.name}-old-", dir=target.parent))
            os.replace(target, old / target.name)
        try:
            os.replace(tmp, target)
        except OSError:
            if read_marker(target) == _marker(n, seed):  # another process won the race
                return target
            raise
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return target
