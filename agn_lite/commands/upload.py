"""Reading an uploaded photo (the instructor page, ``python -m agn_lite demo``): checks first, then decoding.

The size, the PNG/JPEG signature and the pixel count from the header are checked before
anything is decoded, so a bad upload costs nothing and gets one clear line naming the
file and what was expected (an :class:`~agn_lite.errors.InputError`).
"""

from __future__ import annotations

import cv2
import numpy as np

from ..cornell import decode_image
from ..errors import InputError
from ..images import (  # noqa: F401  (the page shows the limits; shrink_for_network is its step too)
    MAX_BYTES,
    MAX_PIXELS,
    MIN_SIDE,
    NETWORK_SIDE,
    check_image,
    image_format,
    image_size,
    shrink_for_network,
)

# The limits and checks are the kit's one image policy (agn_lite/images.py), shared with predict and --data.
ACCEPT = ".png,.jpg,.jpeg,image/png,image/jpeg"  # what the upload control offers


def decode_upload(name: str, content: bytes) -> np.ndarray:
    """An uploaded file as an RGB uint8 image, or an :class:`InputError` naming ``name`` and what was expected.

    Checked before decoding by :func:`agn_lite.images.check_image`, the policy of every
    image the kit reads: not empty, at most ``MAX_BYTES``, a PNG or JPEG signature, a
    readable header, at most ``MAX_PIXELS``, at least ``MIN_SIDE`` px a side, at most
    ``MAX_ASPECT`` times longer than wide. OpenCV then decodes it: grayscale, 16-bit and transparent
    images become 8-bit RGB, and a JPEG's EXIF rotation is applied.
    """
    fmt = check_image(name, content, photo=True)
    bgr = decode_image(np.frombuffer(content, np.uint8), cv2.IMREAD_COLOR)
    if bgr is None:
        raise InputError(f"'{name}' is a damaged {fmt} file (OpenCV cannot decode it): expected a complete PNG or JPEG")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
