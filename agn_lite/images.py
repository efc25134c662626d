"""The one policy for every image the kit reads from a user: ``predict``, ``--data`` folders and the upload page.

The file size and the width and height in the PNG, JPEG or TIFF header are checked
*before* anything is decoded: a 875 KB PNG of one colour can declare 30000 x 30000 px,
and decoding it would allocate 2.7 GB (a 17 KB TIFF, 7 GB). Other formats are refused
unread, and so is a file whose content is not what its name says (a TIFF named
``.png`` would escape the PNG check). Every refusal is an
:class:`~agn_lite.errors.InputError` of one line naming the file and what was expected.
Images larger than the networks' scale are shrunk (:func:`shrink_for_network`), never
the labelled images of a dataset (their labels are in pixels).
"""

from __future__ import annotations

import struct
from pathlib import Path

import cv2
import numpy as np

from .errors import InputError

#: Limits on an image. Size and pixel count are checked before decoding.
MAX_BYTES = 20_000_000
MAX_PIXELS = 50_000_000  # a 48-megapixel phone photo (8000 x 6000) is read, then shrunk
MIN_SIDE = 32  # below this the networks' feature maps are a few pixels: no grasp means anything
#: Images are shrunk to this longest side before the networks see them: a 12-megapixel
#: phone photo would take seconds on a laptop CPU, and the nets were trained on 640 x 480.
NETWORK_SIDE = 640
#: The largest crop the lessons make (``augmented_crop``, ``maps_explorer``): beyond a Cornell image's size a
#: crop only adds replicated edges, and a typo (size=100000) would ask for tens of gigabytes.
MAX_CROP_SIDE = 1024
#: The most elongated image accepted: one that keeps MIN_SIDE px a side once shrunk to
#: NETWORK_SIDE (a 1 x 5000 strip would become 1 x 640: nothing to find a grasp in).
MAX_ASPECT = NETWORK_SIDE / MIN_SIDE

#: Enough of a file's first bytes to hold its header, in the files the kit writes and Cornell's (JPEG metadata
#: can push a JPEG's size further: :func:`image_size` then finds none).
HEADER_BYTES = 65536
#: The most bytes an image may take once decoded: a 50-megapixel 8-bit RGBA image, or a float32 depth image.
MAX_DECODED_BYTES = 4 * MAX_PIXELS

_SIGNATURES = {
    b"\x89PNG\r\n\x1a\n": "PNG",
    b"\xff\xd8\xff": "JPEG",
    b"II*\x00": "TIFF",  # little-endian ("Intel") TIFF, version 42
    b"MM\x00*": "TIFF",  # big-endian ("Motorola")
    b"II+\x00": "TIFF",  # BigTIFF (version 43: 8-byte offsets)
    b"MM\x00+": "TIFF",
}
#: The format each file name ending promises.
SUFFIX_FORMATS = {".png": "PNG", ".jpg": "JPEG", ".jpeg": "JPEG", ".tif": "TIFF", ".tiff": "TIFF"}


def image_format(content: bytes) -> str | None:
    """``"PNG"``, ``"JPEG"`` or ``"TIFF"`` from a file's first bytes (its signature), whatever its name says."""
    return next((fmt for signature, fmt in _SIGNATURES.items() if content.startswith(signature)), None)


def image_size(content: bytes) -> tuple[int, int] | None:
    """``(width, height)`` from a PNG, JPEG or TIFF header, without decoding the pixels; None if no header is found."""
    fmt = image_format(content)
    if fmt == "PNG":  # signature, then the IHDR chunk: length, "IHDR", width, height (big-endian)
        if len(content) >= 24 and content[12:16] == b"IHDR":
            return struct.unpack(">II", content[16:24])
        return None
    if fmt == "JPEG":
        return _jpeg_size(content)
    if fmt == "TIFF":
        header = tiff_header(content)
        return None if header is None else header[:2]
    return None


# TIFF field types of the size tags: SHORT, LONG, LONG8 (BigTIFF)
_TIFF_TYPES = {3: "H", 4: "I", 16: "Q"}
_TIFF_WIDTH, _TIFF_HEIGHT, _TIFF_BITS, _TIFF_SAMPLES = 256, 257, 258, 277


def tiff_header(content: bytes) -> tuple[int, int, int, int] | None:
    """``(width, height, samples per pixel, bits per sample)`` of a TIFF's first image, from its header.

    A TIFF starts with its byte order ("II" or "MM"), a version (42, or 43 for BigTIFF)
    and the offset of its first directory: a count, then one entry per tag (tag, type,
    count, value or offset of the values). None when the directory cannot be read.
    """
    try:
        order = "<" if content[:2] == b"II" else ">"
        big = struct.unpack(order + "H", content[2:4])[0] == 43
        offset_format, count_format, entry_size, inline = ("Q", "Q", 20, 8) if big else ("I", "H", 12, 4)
        offset = struct.unpack_from(order + offset_format, content, 8 if big else 4)[0]
        n_entries = struct.unpack_from(order + count_format, content, offset)[0]
        start = offset + struct.calcsize(order + count_format)
        tags = {}
        for i in range(n_entries):
            entry = start + i * entry_size
            tag, kind = struct.unpack_from(order + "HH", content, entry)
            count = struct.unpack_from(order + offset_format, content, entry + 4)[0]
            if kind not in _TIFF_TYPES or count == 0:
                continue
            item = _TIFF_TYPES[kind]
            values_at = entry + 4 + struct.calcsize(offset_format)
            if count * struct.calcsize(item) > inline:  # the values are elsewhere: this field holds their offset
                values_at = struct.unpack_from(order + offset_format, content, values_at)[0]
            tags[tag] = struct.unpack_from(f"{order}{min(count, 16)}{item}", content, values_at)
    except struct.error:  # the header points outside the file
        return None
    if _TIFF_WIDTH not in tags or _TIFF_HEIGHT not in tags:
        return None
    samples = tags.get(_TIFF_SAMPLES, (1,))[0]
    bits = max(tags.get(_TIFF_BITS, (1,)))
    return tags[_TIFF_WIDTH][0], tags[_TIFF_HEIGHT][0], samples, bits


def _jpeg_size(content: bytes) -> tuple[int, int] | None:
    """The size in a JPEG's start-of-frame segment, found by walking the segments.

    Each segment is a marker (0xFF, a type byte) then a 2-byte length; the frame
    header (types 0xC0-0xCF, except 0xC4, 0xC8 and 0xCC, which are other tables) holds
    precision, height and width.
    """
    i = 2  # after the start-of-image marker
    while i + 9 <= len(content):
        if content[i] != 0xFF:
            return None  # not at a marker: the file is damaged
        kind = content[i + 1]
        if kind == 0xFF:  # fill byte before a marker
            i += 1
        elif 0xC0 <= kind <= 0xCF and kind not in (0xC4, 0xC8, 0xCC):
            height, width = struct.unpack(">HH", content[i + 5 : i + 9])
            return width, height
        else:
            i += 2 + struct.unpack(">H", content[i + 2 : i + 4])[0]
    return None


def check_bytes(name: str, n_bytes: int) -> None:
    """Refuse a file of more than :data:`MAX_BYTES` (checked on the file's size, before reading it)."""
    if n_bytes > MAX_BYTES:
        raise InputError(
            f"'{name}' is {n_bytes / 1e6:.1f} MB: too large, expected a PNG or JPEG of at most "
            f"{MAX_BYTES / 1e6:.0f} MB (save the image smaller, e.g. as JPEG)"
        )


def check_size(name: str, width: int, height: int) -> None:
    """Refuse an image of more than :data:`MAX_PIXELS`, under :data:`MIN_SIDE` px a side, or more elongated
    than :data:`MAX_ASPECT` to 1."""
    if width * height > MAX_PIXELS:
        raise InputError(
            f"'{name}' is {width} x {height} px ({width * height / 1e6:.0f} megapixels): too large, "
            f"expected at most {MAX_PIXELS / 1e6:.0f} megapixels"
        )
    if min(width, height) < MIN_SIDE:
        raise InputError(f"'{name}' is {width} x {height} px: too small, expected at least {MIN_SIDE} px on each side")
    if max(width, height) > MAX_ASPECT * min(width, height):
        raise InputError(
            f"'{name}' is {width} x {height} px: too elongated, expected at most {MAX_ASPECT:g} times "
            f"longer than wide (shrunk to {NETWORK_SIDE} px it would be under {MIN_SIDE} px across)"
        )


def check_image(name: str, content: bytes, photo: bool = False) -> str:
    """The checks made before decoding ``content``; returns its format (``"PNG"``, ``"JPEG"`` or ``"TIFF"``).

    The header's width and height are checked (:func:`check_size`), and a TIFF's decoded
    size (:data:`MAX_DECODED_BYTES`). ``photo=True`` (an upload) accepts only PNG and
    JPEG, whatever the file is named (phones name JPEGs .png; both are checked alike).
    Files of a dataset or ``predict`` may also be TIFFs (depth images), and their content
    must be what their name says.
    """
    expected = "a PNG or JPEG photo" if photo else "a PNG, JPEG or TIFF image"
    if not content:
        raise InputError(f"'{name}' is empty (0 bytes): expected {expected}")
    check_bytes(name, len(content))
    fmt = image_format(content)
    if photo and fmt not in ("PNG", "JPEG"):
        raise InputError(f"'{name}' is not a PNG or JPEG image: expected a photo saved as .png or .jpg")
    if fmt is None:
        raise InputError(f"'{name}' is not a valid image file: expected {expected} (corrupt or wrong format)")
    promised = SUFFIX_FORMATS.get(Path(name).suffix.lower())
    if not photo and promised is not None and promised != fmt:
        raise InputError(f"'{name}' holds a {fmt} image, not the {promised} its name says: rename it, or convert it")
    size = image_size(content)
    if size is None:
        complete = "PNG or JPEG" if photo else fmt
        raise InputError(f"'{name}' is a damaged {fmt} file (no readable header): expected a complete {complete}")
    check_size(name, *size)
    if fmt == "TIFF":
        width, height, samples, bits = tiff_header(content)
        decoded = width * height * samples * bits / 8
        if decoded > MAX_DECODED_BYTES:
            raise InputError(
                f"'{name}' is {width} x {height} px of {samples} x {bits}-bit values ({decoded / 1e6:.0f} MB "
                f"decoded): too large, expected at most {MAX_DECODED_BYTES / 1e6:.0f} MB decoded"
            )
    return fmt


def shrink_for_network(rgb: np.ndarray, longest: int = NETWORK_SIDE) -> np.ndarray:
    """``rgb`` shrunk so its longest side is at most ``longest`` px (aspect kept); smaller images as they are."""
    height, width = rgb.shape[:2]
    scale = longest / max(height, width)
    if scale >= 1:
        return rgb
    size = (max(1, round(width * scale)), max(1, round(height * scale)))
    return cv2.resize(rgb, size, interpolation=cv2.INTER_AREA)  # INTER_AREA: averages, no aliasing
