"""One synthetic image: its object placed on the rig, photographed, measured by the depth sensor, labelled.

Everything is a function of ``(seed, image index)`` only: the object's identity comes
from its own stream, everything about this image from the image's (drawn in a fixed
order: pose, layer, positives, negatives, light, sensor), the rig from its session's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np

from .geometry import transform
from .labels import label_negatives, label_positives
from .objects import make_object
from .render import render_object, shade
from .rig import SESSION_LENGTH, rig
from .scale import IMAGE_HEIGHT, IMAGE_WIDTH, METRES_PER_PIXEL
from .sensor import depth_noise, sensor_depth
from .shapes import build_shape
from .streams import IMAGE_STREAM, object_of_image, stream


@dataclass
class Scene:
    """One synthetic image and its labels (what :func:`render_scene` returns).

    ``rgb`` uint8 H x W x 3 (RGB order), ``depth`` float32 metres with raw NaN / 0 holes,
    ``positives`` / ``negatives`` lists of :class:`~agn_lite.grasp.GraspRectangle`,
    ``object_id`` e.g. ``"pen-003"``; for checks: ``height`` (object height above the
    table, m) and ``table`` (the table's depth without the object, m).
    """

    rgb: np.ndarray
    depth: np.ndarray
    positives: list
    negatives: list
    object_id: str
    height: np.ndarray = field(repr=False, default=None)
    table: np.ndarray = field(repr=False, default=None)


def _pose(rng, mirror):
    """A random placement (2x3 matrix): any rotation, somewhere in the central region; mirrored on request."""
    theta = rng.uniform(0, 360)
    centre = np.array([rng.uniform(210, 400), rng.uniform(190, 330)])
    matrix = cv2.getRotationMatrix2D((0.0, 0.0), theta, 1.0)
    if mirror:
        matrix[:, 1] *= -1
    matrix[:, 2] = centre
    return matrix


def _fits(shape, matrix, parallax) -> bool:
    """Whether the posed object, front face included, lies on the board clear of its borders."""
    pts = transform(matrix, np.concatenate([p.polygon for p in shape.parts]))
    bottom = pts[:, 1].max() + parallax * shape.max_height / METRES_PER_PIXEL
    return bool(pts[:, 0].min() > 40 and pts[:, 0].max() < 525 and pts[:, 1].min() > 138 and bottom < 466)


def placed_object(index: int, seed: int):
    """Image ``index``'s object, posed and rendered, and its positive labels: ``(spec, shape, matrix, layer,
    positives, rng)``, ``rng`` left where the rest of the scene continues drawing from it."""
    j, _ = object_of_image(index, seed)
    spec = make_object(seed, j)
    rng = stream(seed, IMAGE_STREAM, index)
    shape = build_shape(spec, rng)
    mirror = spec["family"] == "angled" and rng.uniform() < 0.5  # L-shapes come in both hands
    parallax = rng.uniform(0.3, 0.45)
    for _attempt in range(100):
        matrix = _pose(rng, mirror)
        if not _fits(shape, matrix, parallax):
            continue
        layer = render_object(shape, matrix, rng, spec["tex_seed"], parallax)
        positives = label_positives(shape, matrix, layer)
        if len(positives) >= 2:
            return spec, shape, matrix, layer, positives, rng
    raise RuntimeError(f"could not place object {spec['name']} with 2 feasible grasps")  # pragma: no cover


def _photograph(rig_image, layer, shape, rng) -> np.ndarray:
    """The RGB picture (uint8): the rig under this image's exposure, the object shaded over its soft shadow."""
    gain = (1 + rng.normal(0, 0.005, 3)) * rng.uniform(0.97, 1.03)  # exposure and white balance
    background = rig_image * gain.astype(np.float32)
    # light from above, a little to one side; soft shadows fall away from it
    azimuth, elevation = math.radians(rng.uniform(200, 300)), math.radians(rng.uniform(50, 70))
    light = np.array(
        [math.cos(azimuth) * math.cos(elevation), math.sin(azimuth) * math.cos(elevation), math.sin(elevation)]
    )
    window = layer.window
    hh, ww = layer.alpha.shape
    crop = background[window]
    lift = shape.max_height / METRES_PER_PIXEL
    offset = -light[:2] / light[2] * min(lift, 60) * rng.uniform(0.15, 0.3)
    shifted = cv2.warpAffine(layer.alpha, np.float32([[1, 0, offset[0]], [0, 1, offset[1]]]), (ww, hh))
    cast = cv2.GaussianBlur(shifted, (0, 0), rng.uniform(5, 10) + lift * 0.05)
    shadow = 0.35 * cast + 0.25 * cv2.GaussianBlur(layer.alpha, (0, 0), 2.0)  # cast + contact shadow
    crop = crop * (1 - np.clip(shadow, 0, 0.6))[..., None]
    colour = shade(layer, light) * np.float32(rng.uniform(0.95, 1.05))
    a = layer.alpha[..., None]
    background[window] = crop * (1 - a) + colour * a
    # camera: a little blur, 8 bits. No pixel noise: it would double the files' size (measured) and the
    # network does not need it to learn from these scenes.
    image = cv2.GaussianBlur(background, (0, 0), 0.9)
    return cv2.convertScaleAbs(image, alpha=255.0)  # rounds and saturates to 0..255


def _full_image(crop, layer) -> np.ndarray:
    """A float32 image-sized plane, zero but for ``crop`` in the layer's window."""
    plane = np.zeros((IMAGE_HEIGHT, IMAGE_WIDTH), np.float32)
    plane[layer.window] = crop
    return plane


def render_scene(index: int, seed: int = 0) -> Scene:
    """Render image ``index`` of the set ``seed``: a function of ``(seed, index)`` only."""
    spec, shape, matrix, layer, positives, rng = placed_object(index, seed)
    negatives = label_negatives(shape, matrix, layer, rng)
    session = index // SESSION_LENGTH
    rig_image, rig_depth, table = rig(seed, session)
    rgb = _photograph(rig_image, layer, shape, rng)
    height, visible = _full_image(layer.height, layer), _full_image(layer.visible, layer)
    # depth: the table minus what the camera sees of the object, slightly blurred, plus sensor noise
    depth = rig_depth - cv2.GaussianBlur(visible, (0, 0), 0.8) + depth_noise(seed, session, rng)
    hh, ww = layer.alpha.shape
    depth = sensor_depth(depth, visible, (layer.x0, layer.y0, ww, hh), positives, rng)
    return Scene(rgb, depth, positives, negatives, spec["name"], height, table)
