"""Household-object colours: each material a range of hue, saturation and value."""

from __future__ import annotations

import cv2
import numpy as np

#: material -> ranges of hue (degrees), saturation and value (0..1), drawn in that order.
MATERIALS = {
    "plastic": ((0, 360), (0.55, 0.95), (0.35, 0.9)),  # saturated
    "pastel": ((0, 360), (0.25, 0.5), (0.7, 0.9)),
    "dark": ((0, 360), (0, 0.3), (0.08, 0.22)),
    "white": ((0, 360), (0, 0.08), (0.8, 0.9)),
    "metal": ((190, 230), (0, 0.08), (0.5, 0.75)),  # a cool grey
    "wood": ((22, 36), (0.45, 0.7), (0.55, 0.8)),
    "cardboard": ((26, 36), (0.35, 0.55), (0.5, 0.7)),
}
#: What ``colour(rng)`` picks from: plastic three times as often as each other material.
ANY = ("plastic", "plastic", "plastic", "dark", "white", "pastel")


def hsv(h, s, v) -> np.ndarray:
    """HSV (h in degrees, s and v in 0..1) to an RGB float array."""
    # through 8-bit HSV, OpenCV's format (hue in 2-degree steps)
    px = np.array([[[h / 2 % 180, s * 255, v * 255]]], dtype=np.float32)
    return cv2.cvtColor(px.astype(np.uint8), cv2.COLOR_HSV2RGB)[0, 0].astype(float) / 255


def colour(rng, *materials) -> np.ndarray:
    """An RGB colour of one of ``materials`` (each as likely; default :data:`ANY`)."""
    materials = materials or ANY
    # one material draws nothing from rng; several draw which one first
    material = materials[0] if len(materials) == 1 else rng.choice(materials)
    (h0, h1), (s0, s1), (v0, v1) = MATERIALS[material]
    return hsv(rng.uniform(h0, h1), rng.uniform(s0, s1), rng.uniform(v0, v1))
