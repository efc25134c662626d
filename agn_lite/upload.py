"""Reading an uploaded photo (the instructor page, ``python -m agn_lite demo``): checks first, then decoding.

The size, the PNG/JPEG signature and the pixel count from the header are checked before
anything is decoded, so a bad upload costs nothing and gets one clear line naming the
file and what was expected (an :class:`~agn_lite.errors.InputError`).
"""

from __future__ import annotations

import struct

import cv2
import numpy as np

from .cornell import decode_image
from .errors import InputError

#: Limits on an uploaded photo. Size and pixel count are checked before decoding: a
#: small PNG of one colour can hold a gigapixel, which would fill the memory.
MAX_BYTES = 20_000_000
MAX_PIXELS = 40_000_000
MIN_SIDE = 32
#: Photos are shrunk to this longest side before the networks see them: a 12-megapixel
#: phone photo would take seconds on a laptop CPU, and the nets were trained on 640 x 480.
NETWORK_SIDE = 640
ACCEPT = ".png,.jpg,.jpeg,image/png,image/jpeg"  # what the upload control offers

_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_JPEG_SIGNATURE = b"\xff\xd8\xff"


# --- reading an upload -------------------------------------------------------------------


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


def decode_upload(name: str, content: bytes) -> np.ndarray:
    """An uploaded file as an RGB uint8 image, or an :class:`InputError` naming ``name`` and what was expected.

    Checked in this order, before decoding: not empty, at most :data:`MAX_BYTES`, a PNG
    or JPEG signature, a readable header, at most :data:`MAX_PIXELS`, at least
    :data:`MIN_SIDE` px a side. OpenCV then decodes it: grayscale, 16-bit and transparent
    images become 8-bit RGB, and a JPEG's EXIF rotation is applied.
    """
    if not content:
        raise InputError(f"'{name}' is empty (0 bytes): expected a PNG or JPEG photo")
    if len(content) > MAX_BYTES:
        raise InputError(
            f"'{name}' is {len(content) / 1e6:.1f} MB: too large, expected a PNG or JPEG of at most "
            f"{MAX_BYTES / 1e6:.0f} MB (save the photo smaller, e.g. as JPEG)"
        )
    fmt = image_format(content)
    if fmt is None:
        raise InputError(f"'{name}' is not a PNG or JPEG image: expected a photo saved as .png or .jpg")
    size = image_size(content)
    if size is None:
        raise InputError(f"'{name}' is a damaged {fmt} file (no readable header): expected a complete PNG or JPEG")
    width, height = size
    if width * height > MAX_PIXELS:
        raise InputError(
            f"'{name}' is {width} x {height} px ({width * height / 1e6:.0f} megapixels): too large, "
            f"expected at most {MAX_PIXELS / 1e6:.0f} megapixels"
        )
    if min(width, height) < MIN_SIDE:
        raise InputError(f"'{name}' is {width} x {height} px: too small, expected at least {MIN_SIDE} px on each side")
    bgr = decode_image(np.frombuffer(content, np.uint8), cv2.IMREAD_COLOR)
    if bgr is None:
        raise InputError(f"'{name}' is a damaged {fmt} file (OpenCV cannot decode it): expected a complete PNG or JPEG")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def shrink_for_network(rgb: np.ndarray, longest: int = NETWORK_SIDE) -> np.ndarray:
    """``rgb`` shrunk so its longest side is at most ``longest`` px (aspect kept); smaller images as they are."""
    height, width = rgb.shape[:2]
    scale = longest / max(height, width)
    if scale >= 1:
        return rgb
    size = (max(1, round(width * scale)), max(1, round(height * scale)))
    return cv2.resize(rgb, size, interpolation=cv2.INTER_AREA)  # INTER_AREA: averages, no aliasing
