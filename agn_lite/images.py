"""The one policy for every image the kit reads from a user: ``predict``, ``--data`` folders and the upload page.

The file size and the width and height in the PNG/JPEG header are checked *before*
anything is decoded: a 875 KB PNG of one colour can declare 30000 x 30000 px, and
decoding it would allocate 2.7 GB. Every refusal is an
:class:`~agn_lite.errors.InputError` of one line naming the file and what was expected.
Images larger than the networks' scale are shrunk (:func:`shrink_for_network`), never
the labelled images of a dataset (their labels are in pixels).
"""

from __future__ import annotations

import struct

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
#: The most elongated image accepted: one that keeps MIN_SIDE px a side once shrunk to
#: NETWORK_SIDE (a 1 x 5000 strip would become 1 x 640: nothing to find a grasp in).
MAX_ASPECT = NETWORK_SIDE / MIN_SIDE

_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_JPEG_SIGNATURE = b"\xff\xd8\xff"


def image_format(content: bytes) -> str | None:
    """``"PNG"`` or ``"JPEG"`` from a file's first bytes (its signature), whatever its name says; else None."""
    if content.startswith(_PNG_SIGNATURE):
        return "PNG"
    if content.startswith(_JPEG_SIGNATURE):
        return "JPEG"
    return None


def image_size(content: bytes) -> tuple[int, int] | None:
    """``(width, height)`` from a PNG or JPEG header, without decoding the pixels; None if no header is found."""
    fmt = image_format(content)
    if fmt == "PNG":  # signature, then the IHDR chunk: length, "IHDR", width, height (big-endian)
        if len(content) >= 24 and content[12:16] == b"IHDR":
            return struct.unpack(">II", content[16:24])
        return None
    if fmt == "JPEG":
        return _jpeg_size(content)
    return None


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


def check_image(name: str, content: bytes, photo: bool = False) -> str | None:
    """The checks made before decoding ``content``; returns its format (``"PNG"``, ``"JPEG"``, or None).

    PNG and JPEG files have their header's width and height checked (:func:`check_size`).
    ``photo=True`` (an upload) accepts only those two; files of a dataset or ``predict``
    may be other formats OpenCV reads (depth TIFFs), checked by :func:`check_size` once decoded.
    """
    if not content:
        raise InputError(f"'{name}' is empty (0 bytes): expected a PNG or JPEG {'photo' if photo else 'image'}")
    check_bytes(name, len(content))
    fmt = image_format(content)
    if fmt is None:
        if photo:
            raise InputError(f"'{name}' is not a PNG or JPEG image: expected a photo saved as .png or .jpg")
        return None
    size = image_size(content)
    if size is None:
        raise InputError(f"'{name}' is a damaged {fmt} file (no readable header): expected a complete PNG or JPEG")
    check_size(name, *size)
    return fmt


def shrink_for_network(rgb: np.ndarray, longest: int = NETWORK_SIDE) -> np.ndarray:
    """``rgb`` shrunk so its longest side is at most ``longest`` px (aspect kept); smaller images as they are."""
    height, width = rgb.shape[:2]
    scale = longest / max(height, width)
    if scale >= 1:
        return rgb
    size = (max(1, round(width * scale)), max(1, round(height * scale)))
    return cv2.resize(rgb, size, interpolation=cv2.INTER_AREA)  # INTER_AREA: averages, no aliasing
