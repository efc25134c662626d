"""Cornell's rig, without the object: a light board, a white panel at the back, carpet and clutter.

The rig stays put for :data:`SESSION_LENGTH` consecutive images, as in Cornell's
recording sessions, then moves a little: each session has its own random stream, and
its empty scene is drawn once (:func:`rig`) for all its images.
"""

from __future__ import annotations

import functools

import cv2
import numpy as np

from .colours import colour, hsv
from .geometry import ellipse, fill, rect
from .scale import IMAGE_HEIGHT, IMAGE_WIDTH
from .streams import RIG_STREAM, stream

#: Images per "session": the rig (board, panel, lights, table plane) stays put for this
#: many consecutive images, as in Cornell's recording sessions, then moves a little.
SESSION_LENGTH = 25

_GRID_Y, _GRID_X = np.mgrid[0:IMAGE_HEIGHT, 0:IMAGE_WIDTH].astype(np.float32)


def _smooth_noise(rng, cell, amp) -> np.ndarray:
    """Low-frequency blotches: coarse Gaussian noise (one value per ``cell`` px) blown up."""
    coarse = rng.standard_normal((IMAGE_HEIGHT // cell + 2, IMAGE_WIDTH // cell + 2), dtype=np.float32)
    return cv2.resize(coarse * np.float32(amp), (IMAGE_WIDTH, IMAGE_HEIGHT), interpolation=cv2.INTER_CUBIC)


@functools.lru_cache(maxsize=2)
def rig(seed: int, session: int):
    """The empty scene of one session (cached: consecutive images share it), read-only:
    ``(rgb, depth, table)`` as :func:`_background` returns them."""
    arrays = _background(stream(seed, RIG_STREAM, session))
    for a in arrays:
        a.setflags(write=False)
    return arrays


def _background(rng):
    """Cornell's rig: a light board, a white panel at the back, carpet and clutter at the borders.

    Returns the RGB float32 image (0..1) and the depth (m) of the empty scene, and the
    table's depth (the board's plane, also where there is no board).
    """
    H, W = IMAGE_HEIGHT, IMAGE_WIDTH
    yy, xx = _GRID_Y, _GRID_X

    def j():  # the rig moves a little between sessions
        return rng.normal(0, 4)

    board = np.array([[70 + j(), 108 + j()], [538 + j(), 96 + j()], [588 + j(), 480], [0, 480], [0, 192 + j()]])
    panel = np.array([[18 + j(), -2], [446 + j(), -2], [436 + j(), 124 + j()], [66 + j(), 120 + j()]])
    origin = np.zeros(2)
    grain = rng.standard_normal((H, W), dtype=np.float32)  # one noise field, reused at two scales
    fibres = cv2.GaussianBlur(grain, (0, 0), 0.8)

    carpet = hsv(rng.uniform(5, 25), rng.uniform(0.25, 0.38), rng.uniform(0.19, 0.26)).astype(np.float32)
    img = carpet * (1 + _smooth_noise(rng, 5, 0.1) + 0.3 * fibres)[..., None]
    if rng.uniform() < 0.7:  # clutter behind the board: a cardboard box ...
        box = np.array([[446, -2], [522, -2], [520, 42], [472, 86], [440, 80]]) + rng.normal(0, 5, (5, 2))
        a = fill((H, W), box, origin)[..., None]
        img += (colour(rng, "cardboard").astype(np.float32) - img) * a
        a = fill((H, W), rect(478, 14, 506, 30) + rng.normal(0, 3, 2), origin)[..., None]
        img += (np.float32(0.85) - img) * a
    if rng.uniform() < 0.6:  # ... and a dark chair leg
        a = fill((H, W), ellipse(22, 40, 620 + j(), 15 + j()), origin)[..., None]
        img += (np.float32(0.07) - img) * a

    tint = (1 + rng.normal(0, 0.008, 3)).astype(np.float32)
    cx, cy = rng.uniform(150, 350), rng.uniform(150, 300)
    # the board is lit from the camera's side: brighter towards the bottom of the image
    light = (
        1.0
        - rng.uniform(0.04, 0.08) * (1 - yy / H) ** 1.5
        - 0.05 * ((xx - cx) / 400) ** 2
        - 0.02 * ((yy - cy) / 300) ** 2
        + _smooth_noise(rng, 60, 0.006)
        + 0.006 * grain
    )
    marks = np.zeros((H, W), np.float32)  # faint pencil marks and scuffs on the board
    for _ in range(int(rng.integers(2, 8))):
        p = np.array([rng.uniform(20, 560), rng.uniform(130, 470)])
        pts = p + np.cumsum(rng.normal(0, 2.5, (int(rng.integers(3, 9)), 2)), axis=0)
        strength = float(rng.uniform(0.05, 0.2))
        cv2.polylines(marks, [np.round(pts * 16).astype(np.int32)], False, strength, 1, cv2.LINE_AA, 4)
    light *= 1 - cv2.GaussianBlur(marks, (0, 0), 0.7)
    board_a = fill((H, W), board, origin)
    white = np.array([0.915, 0.88, 0.88], np.float32) * tint
    img += (white * light[..., None] - img) * board_a[..., None]
    # the panel stands upright, so the ceiling lights leave it greyer than the board
    panel_a = fill((H, W), panel, origin)
    panel_col = np.array([0.71, 0.64, 0.62], np.float32) * tint * np.float32(rng.uniform(0.95, 1.05))
    panel_light = 1 + 0.03 * (yy / 120) + 0.006 * fibres
    img += (panel_col * panel_light[..., None] - img) * panel_a[..., None]
    edge = np.zeros((H, W), np.float32)  # the panel's contact shadow on the board
    cv2.polylines(edge, [np.round(panel[2:4] * 16).astype(np.int32)], False, 1.0, 3, cv2.LINE_AA, 4)
    img *= (1 - 0.12 * cv2.GaussianBlur(edge, (0, 0), 3) * (1 - panel_a))[..., None]

    # depth: a tilted plane (the camera looks down at an angle); floor further, panel upright
    d0, gy, gx = rng.uniform(1.08, 1.2), rng.uniform(0.0011, 0.0019), rng.uniform(-1e-4, 1e-4)
    curv = rng.uniform(0.8e-6, 1.4e-6)
    table = d0 + gy * (240 - yy) + gx * (xx - 320) + curv * ((xx - 320) ** 2 + 0.3 * (yy - 240) ** 2)
    panel_depth = d0 + gy * (240 - 122) + gx * (xx - 320) + curv * (xx - 320) ** 2 + 0.04 + 0.0002 * (122 - yy)
    depth = np.where(board_a > 0.5, table, table + np.float32(rng.uniform(0.15, 0.2)))
    depth = np.where(panel_a > 0.5, panel_depth, depth)
    return img, depth.astype(np.float32), table.astype(np.float32)
