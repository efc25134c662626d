"""Drawing one object: its parts rasterised into a layer (colour, height, gloss), then shaded.

Everything is drawn with OpenCV polygons (anti-aliased) and blurs: no 3D engine. The
camera looks at the board obliquely from its near side, so a part ``h`` m tall also
shows its front face, ``parallax * h / METRES_PER_PIXEL`` px below its top.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from .geometry import fill, transform
from .parts import Part, Shape
from .scale import IMAGE_HEIGHT, IMAGE_WIDTH, METRES_PER_PIXEL

# --- textures: multiplicative albedo in object coordinates (so they turn with the object) ---


def _speckle(local_x, local_y, rng, tex_seed, amp):
    """Fresh pixel noise, from the image's stream."""
    return 1 + amp * rng.standard_normal(local_x.shape, dtype=np.float32)


def _brushed(local_x, local_y, rng, tex_seed, amp):
    """Streaks along the object's x axis."""
    streaks = np.random.default_rng(tex_seed).standard_normal(512).astype(np.float32)
    streaks = np.convolve(streaks, np.ones(3) / 3, mode="same")
    return 1 + amp * np.interp(local_y, np.arange(-256, 256), streaks)


def _grain(local_x, local_y, rng, tex_seed, period, amp):
    """Wood grain along x."""
    wobble = 2.5 * np.sin(local_x / 37.0 + tex_seed % 7) + 1.5 * np.sin(local_x / 11.0 + tex_seed % 5)
    return 1 + amp * np.sin(2 * np.pi * (local_y + wobble) / period) * np.sin(local_y / 17.0 + 1)


def _rings(local_x, local_y, rng, tex_seed, period, amp):
    """Concentric layers (tape, can rims)."""
    radius = np.hypot(local_x, local_y)
    return 1 + amp * np.sin(2 * np.pi * radius / period + tex_seed % 11)


#: A part's ``texture`` is ``(name, *parameters)``, e.g. ``("grain", period, amplitude)``; ``()``: none.
TEXTURES = {"speckle": _speckle, "brushed": _brushed, "grain": _grain, "rings": _rings}

#: A solid's height across it, as a share of its top height, from its edge (0) to ``radius`` px in (1).
PROFILES = {
    "round": lambda s: 0.45 + 0.55 * np.sqrt(1 - (1 - s) ** 2),  # a lying cylinder
    "flat": lambda s: 0.88 + 0.12 * s,  # a bevelled edge
}


@dataclass
class ObjectLayer:
    """An object rendered in a crop of the image, top-left pixel ``(x0, y0)``.

    ``alpha`` / ``albedo`` / ``gloss`` / ``visible`` (height in m of what the camera
    sees, side faces included) make the picture and the depth image; ``height`` is the
    plan view (tops only) that the labeller's physics uses. ``side`` marks side faces.
    """

    x0: int
    y0: int
    alpha: np.ndarray
    albedo: np.ndarray
    height: np.ndarray
    visible: np.ndarray
    gloss: np.ndarray
    side: np.ndarray

    @classmethod
    def empty(cls, x0, y0, size) -> ObjectLayer:
        """A layer of ``size`` = (h, w) pixels with nothing drawn yet."""
        alpha, height, visible, gloss, side = (np.zeros(size, np.float32) for _ in range(5))
        return cls(x0, y0, alpha, np.zeros(size + (3,), np.float32), height, visible, gloss, side)

    @property
    def window(self) -> tuple[slice, slice]:
        """The crop's rows and columns in the image."""
        h, w = self.alpha.shape
        return slice(self.y0, self.y0 + h), slice(self.x0, self.x0 + w)

    def height_at(self, points) -> np.ndarray:
        """Plan-view object height (m) at image points (nearest pixel); 0 outside the crop."""
        pts = np.round(np.asarray(points, float)).astype(int) - [self.x0, self.y0]
        h, w = self.height.shape
        inside = (pts[:, 0] >= 0) & (pts[:, 0] < w) & (pts[:, 1] >= 0) & (pts[:, 1] < h)
        out = np.zeros(len(pts))
        out[inside] = self.height[pts[inside, 1], pts[inside, 0]]
        return out


def _sweep_down(a, length):
    """The region a vertical face of ``length`` px below ``a`` covers, and each pixel's drop
    below the top edge (px): what the oblique camera sees of a part's side."""
    length = round(length)
    kernel = np.ones((length + 1, 1), np.uint8)
    swept = cv2.dilate(a, kernel, anchor=(0, length))
    rows = np.arange(a.shape[0], dtype=np.float32)[:, None]
    last = np.maximum.accumulate(np.where(a > 0.5, rows, -1e6), axis=0)
    return swept, rows - last


class _Painter:
    """Paints parts into an empty layer, one method per kind of part (see :class:`.parts.Part`)."""

    def __init__(self, layer: ObjectLayer, matrix, rng, tex_seed, parallax):
        self.layer, self.rng, self.tex_seed, self.parallax = layer, rng, tex_seed, parallax
        self.size = layer.alpha.shape
        self.origin = np.array([layer.x0, layer.y0], float)
        # object-local coordinates of every crop pixel, for textures
        inv = cv2.invertAffineTransform(matrix)
        rows, cols = self.layer.window
        gy, gx = np.mgrid[rows, cols].astype(np.float32)
        self.local_x = inv[0, 0] * gx + inv[0, 1] * gy + inv[0, 2]
        self.local_y = inv[1, 0] * gx + inv[1, 1] * gy + inv[1, 2]
        self.host = None  # the last solid: what a cut or hole goes into
        self.paint_top = {"solid": self.solid, "decal": self.decal, "cut": self.opening, "hole": self.opening}

    def coverage(self, polygon) -> np.ndarray:
        """The anti-aliased coverage of an image-coordinate polygon in the crop."""
        return fill(self.size, polygon, self.origin)

    def paint(self, a, colour):
        """Blend ``colour`` (an RGB or an RGB image) over the albedo with coverage ``a``."""
        self.layer.albedo[...] += (colour - self.layer.albedo) * a[..., None]

    def colour_of(self, part: Part, factor=1.0):
        """The part's colour (times ``factor``, e.g. darker for a side) with its texture, per crop pixel."""
        if part.texture:
            name, *params = part.texture
            tex = TEXTURES[name](self.local_x, self.local_y, self.rng, self.tex_seed, *params)
        else:
            tex = 1.0
        tex = np.asarray(tex, np.float32)
        return np.clip(part.colour * factor, 0, 1).astype(np.float32) * tex[..., None]

    def side_face(self, part: Part, poly):
        """The part's front face, darker towards the table."""
        layer = self.layer
        length = self.parallax * part.height / METRES_PER_PIXEL
        swept, below = _sweep_down(self.coverage(poly), length)
        below = np.clip(below / max(length, 1), 0, 1)
        self.paint(swept, self.colour_of(part, 0.62) * (1 - 0.25 * below)[..., None])
        layer.alpha = np.maximum(layer.alpha, swept)
        layer.visible = np.maximum(layer.visible, np.where(swept > 0.5, part.height * (1 - below), 0))
        layer.side = np.maximum(layer.side, swept)

    def solid(self, part: Part, poly):
        """A top: colour, and a height that rises from the edge by the part's profile."""
        layer = self.layer
        a = self.coverage(poly)
        solid = a > 0.5
        self.host = part
        self.paint(a, self.colour_of(part))
        layer.alpha = np.maximum(layer.alpha, a)
        layer.side *= 1 - a
        dist = cv2.distanceTransform(solid.astype(np.uint8), cv2.DIST_L2, 5) - 0.5
        h = part.height * PROFILES[part.profile](np.clip(dist / part.radius, 0, 1))
        layer.height[solid] = h[solid]
        layer.visible[solid] = h[solid]
        layer.gloss[solid] = part.gloss

    def decal(self, part: Part, poly):
        """Print: colour on the object only."""
        self.paint(self.coverage(poly) * (self.layer.alpha > 0.5), self.colour_of(part))

    def opening(self, part: Part, poly):
        """A cut or a hole in the host: its far inner wall shows through, as the camera looks in obliquely."""
        layer, host = self.layer, self.host
        a = self.coverage(poly)
        floor = part.height if part.kind == "hole" else 0.0
        layer.height[a > 0.5] = floor
        length = self.parallax * (host.height - floor) / METRES_PER_PIXEL if part.skirt is not False else 0.0
        shifted = self.coverage(poly + [0, length])
        through, wall = a * shifted, a * (1 - shifted)
        if part.kind == "cut":
            layer.alpha *= 1 - through
        else:
            self.paint(through, self.colour_of(part))
        self.paint(wall, self.colour_of(host, 0.5))
        layer.visible[through > 0.5] = floor
        layer.visible[wall > 0.5] = (host.height + floor) / 2
        layer.side = np.maximum(layer.side * (1 - a), wall)


def render_object(shape: Shape, matrix, rng, tex_seed, parallax=0.4, pad=48) -> ObjectLayer:
    """Rasterise an object's parts (painter's order): sides first, then tops, decals, holes.

    ``parallax``: image px a point moves down per px it is lower (the camera looks at the
    board from its near side, so tall objects show their front face).
    """
    polys = [transform(matrix, p.polygon) for p in shape.parts]
    allpts = np.concatenate(polys)
    drop = parallax * shape.max_height / METRES_PER_PIXEL
    x0, y0 = np.floor(allpts.min(0)).astype(int) - pad
    x1, y1 = np.ceil(allpts.max(0) + [0, drop]).astype(int) + pad
    x0, y0 = max(x0, 0), max(y0, 0)
    x1, y1 = min(x1, IMAGE_WIDTH), min(y1, IMAGE_HEIGHT)
    size = (y1 - y0, x1 - x0)
    layer = ObjectLayer.empty(x0, y0, size)
    painter = _Painter(layer, matrix, rng, tex_seed, parallax)
    for part, poly in zip(shape.parts, polys):  # the sides, behind every top
        if part.has_skirt():
            painter.side_face(part, poly)
    for part, poly in zip(shape.parts, polys):
        painter.paint_top[part.kind](part, poly)
    return layer


def shade(layer: ObjectLayer, light) -> np.ndarray:
    """Lambert shading plus a specular highlight from the tops' normals; sides keep their colour."""
    h = cv2.GaussianBlur(layer.visible, (0, 0), 1.2) / METRES_PER_PIXEL
    dx = np.clip(cv2.Sobel(h, cv2.CV_32F, 1, 0, ksize=3) / 8, -2.5, 2.5)
    dy = np.clip(cv2.Sobel(h, cv2.CV_32F, 0, 1, ksize=3) / 8, -2.5, 2.5)
    norm = np.sqrt(dx * dx + dy * dy + 1)
    ndotl = (-dx * light[0] - dy * light[1] + light[2]) / norm
    shading = 0.35 + 0.65 * np.clip(ndotl, 0, None) / light[2]
    shading = np.clip(shading, 0, 1.35) * (1 - layer.side) + layer.side
    half = np.array(light) + [0, 0, 1]
    half /= np.linalg.norm(half)
    ndoth = np.clip((-dx * half[0] - dy * half[1] + half[2]) / norm, 0, 1)
    spec = layer.gloss * 0.55 * ndoth**60 * (1 - layer.side)
    return layer.albedo * shading[..., None] + spec[..., None]
