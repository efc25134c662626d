"""Cornell-format samples on disk: the image readers and the sample index (notebook 01).

The Cornell Grasping Dataset stores, per image id ``XXXX``:
``pcdXXXXr.png`` (RGB, 640x480), ``pcdXXXXcpos.txt`` / ``pcdXXXXcneg.txt`` (positive /
negative rectangles) and, after GG-CNN's conversion script, ``pcdXXXXd.tiff``
(float32 depth in metres). The original download has folders ``01/`` ... ``10/``;
mirrors often flatten them, so :func:`find_cornell_samples` searches at any depth.
The kit's synthetic set (:mod:`agn_lite.synthetic`) is written in the same format, plus
an ``objects.csv`` (``id,object``) that records which object each image shows.
"""

from __future__ import annotations

import contextlib
import csv
import os
import re
import sys
import warnings
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from .checks import input_file
from .errors import InputError
from .images import check_bytes, check_image

_LABEL_NAME = re.compile(r"pcd(\d+)cpos\.txt$")


@contextlib.contextmanager
def _quiet_decoders():
    """Silence the image libraries' own messages: a corrupt file gets one line from the kit, not theirs.

    OpenCV logs through its own logger (TIFF errors); libpng writes to the process's
    stderr itself ("libpng error: ..."), so file descriptor 2 is pointed at the null
    device for the duration of the block (a few milliseconds: anything another thread
    writes to stderr meanwhile is lost too).
    """
    level = cv2.utils.logging.getLogLevel()
    cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)
    sys.stderr.flush()
    saved = os.dup(2)
    null = os.open(os.devnull, os.O_WRONLY)
    os.dup2(null, 2)
    try:
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(null)
        cv2.utils.logging.setLogLevel(level)


def _read_image(path, flags) -> np.ndarray:
    """Read an image the way every user image is read: the checks of :mod:`agn_lite.images`, then decoding."""
    path = input_file(path, "image")
    try:
        check_bytes(str(path), path.stat().st_size)  # before reading: a 5 GB file is refused unread
        content = path.read_bytes()
    except OSError as e:
        raise InputError(f"cannot read '{path}' ({e.strerror})") from None
    if not content:
        raise InputError(f"cannot decode '{path}': the file is empty (0 bytes)")
    check_image(str(path), content)  # the format, and the header's width and height, before decoding them
    # imdecode rather than imread: it also opens non-ASCII paths on Windows.
    data = np.frombuffer(content, np.uint8)
    image, as_is = decode_image(data, flags), None
    if image is None and flags != cv2.IMREAD_UNCHANGED:
        as_is = decode_image(data, cv2.IMREAD_UNCHANGED)  # an image after all, just not a colour one?
    if as_is is not None:
        raise InputError(
            f"'{path}' is not an 8-bit colour image: it holds {as_is.dtype} values of shape "
            f"{as_is.shape} (a depth image where an RGB one was expected?)"
        )
    if image is None:
        raise InputError(f"cannot decode '{path}': not a valid image file (corrupt or wrong format)")
    return image


def decode_image(data: np.ndarray, flags) -> np.ndarray | None:
    """``cv2.imdecode``, quietly: ``None`` for data that is not an image of that kind."""
    try:
        with _quiet_decoders():
            return cv2.imdecode(data, flags)
    except cv2.error:
        return None


def load_rgb(path) -> np.ndarray:
    """Read an image as RGB uint8, H x W x 3 (OpenCV's BGR order is converted)."""
    return cv2.cvtColor(_read_image(path, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)


def load_depth(path) -> np.ndarray:
    """Read a float depth image (``pcdXXXXd.tiff``, metres) as float32 H x W, holes filled.

    Depth sensors leave holes, stored as NaN or 0. They are filled with OpenCV's
    Navier-Stokes inpainting (radius 1, as GG-CNN's conversion script does) so every
    pixel holds a plausible depth. GG-CNN's converted Cornell files are already filled;
    the kit's synthetic depth has raw holes.
    """
    depth = _read_image(path, cv2.IMREAD_UNCHANGED)
    if depth.ndim != 2 or depth.dtype.kind != "f":
        raise InputError(
            f"'{path}': expected a single-channel float32 depth TIFF, got {depth.dtype} with shape {depth.shape}"
        )
    depth = depth.astype(np.float32)
    holes = ~np.isfinite(depth) | (depth <= 0)
    if holes.all():
        raise InputError(f"'{path}': the depth image holds no valid (finite, positive) pixel")
    if holes.any():
        scale = float(np.abs(depth[~holes]).max())  # inpaint works on a normalised image
        filled = np.where(holes, 0, depth / scale).astype(np.float32)
        depth = cv2.inpaint(filled, holes.astype(np.uint8), 1, cv2.INPAINT_NS) * scale
    return depth


def load_images(rgb_path=None, depth_path=None) -> tuple[np.ndarray | None, np.ndarray | None]:
    """``(load_rgb(rgb_path), load_depth(depth_path))``, ``None`` for a path not given.

    When both are given they must show the same pixels: images of different sizes raise
    an :class:`~agn_lite.errors.InputError` naming both files.
    """
    rgb = load_rgb(rgb_path) if rgb_path is not None else None
    depth = load_depth(depth_path) if depth_path is not None else None
    if rgb is not None and depth is not None and rgb.shape[:2] != depth.shape:
        raise InputError(
            f"'{depth_path}' is {depth.shape[1]}x{depth.shape[0]} but '{rgb_path}' is "
            f"{rgb.shape[1]}x{rgb.shape[0]}: RGB and depth must have the same size"
        )
    return rgb, depth


@dataclass(frozen=True)
class CornellSample:
    """The files of one Cornell-format image. ``depth`` / ``negatives`` may be ``None``.

    ``object_id`` is known for the synthetic set (from ``objects.csv``) and ``None``
    for the real Cornell download, which publishes no image -> object table.
    """

    id: str
    rgb: Path
    positives: Path
    negatives: Path | None = None
    depth: Path | None = None
    object_id: str | None = None


def _object_table(folder: Path) -> dict[str, str]:
    table = folder / "objects.csv"
    if not table.is_file():
        return {}
    try:
        with table.open(newline="") as f:
            reader = csv.DictReader(f)
            if not {"id", "object"} <= set(reader.fieldnames or ()):
                raise InputError(f"'{table}': expected the header line 'id,object', got {reader.fieldnames}")
            return {row["id"]: row["object"] for row in reader}
    except (OSError, UnicodeDecodeError, csv.Error) as e:
        raise InputError(f"cannot read '{table}': {e}") from None


def find_cornell_samples(root, warn_missing: bool = True) -> list[CornellSample]:
    """Find every ``pcdXXXXcpos.txt`` under ``root`` (any depth), sorted by id.

    Each label file is paired with the ``pcdXXXXr.png`` beside it (and ``d.tiff`` /
    ``cneg.txt`` when present); one without its RGB image is skipped with a warning.
    Hidden folders are not searched. A missing folder, one without samples, or an id
    found twice is an :class:`~agn_lite.errors.InputError`.
    """
    root = Path(root)
    if not root.is_dir():
        problem = f"data folder '{root}' is a file" if root.exists() else f"data folder not found: '{root}'"
        raise InputError(
            f"{problem} (expected a folder of Cornell-format files such as pcd0100r.png and pcd0100cpos.txt)"
        )
    samples, missing, tables, seen = [], [], {}, {}
    for label in sorted(root.rglob("pcd*cpos.txt")):
        match = _LABEL_NAME.match(label.name)
        # hidden folders (.git, .ipynb_checkpoints, a generator's leftover temporary copy) hold no samples
        if not match or any(part.startswith(".") for part in label.relative_to(root).parent.parts):
            continue
        sample_id, folder = match.group(1), label.parent
        if sample_id in seen:  # two copies of an image could land in train and test alike
            raise InputError(
                f"sample id {sample_id} appears twice under '{root}': '{seen[sample_id]}' and '{label}' "
                f"(expected each pcdXXXX once: remove the copy)"
            )
        seen[sample_id] = label
        rgb = folder / f"pcd{sample_id}r.png"
        if not rgb.is_file():
            missing.append(label)
            continue
        depth, negatives = folder / f"pcd{sample_id}d.tiff", folder / f"pcd{sample_id}cneg.txt"
        if folder not in tables:
            tables[folder] = _object_table(folder)
        samples.append(
            CornellSample(
                id=sample_id,
                rgb=rgb,
                positives=label,
                negatives=negatives if negatives.is_file() else None,
                depth=depth if depth.is_file() else None,
                object_id=tables[folder].get(sample_id),
            )
        )
    if missing and warn_missing:
        warnings.warn(
            f"skipped {len(missing)} label file(s) without their RGB image, e.g. '{missing[0]}'", stacklevel=2
        )
    if not samples:
        raise InputError(
            f"no Cornell-format samples under '{root}': expected files named "
            f"pcdXXXXcpos.txt with a pcdXXXXr.png beside them"
        )
    return sorted(samples, key=lambda s: (s.id, str(s.rgb)))
