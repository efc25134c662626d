"""A small Cornell-like grasping dataset, generated on the spot (notebooks 02 and 03).

The real Cornell Grasping Dataset cannot ship with the kit, so the kit ships this
deterministic generator of a stand-in set in **exactly the Cornell file format**.
Notebook 02 (``02_grasp_maps.ipynb``) introduces it and turns its rectangles into grasp
maps; notebook 03 trains on it. Everything that reads Cornell reads this set unchanged,
and everything that works on this set works on a real Cornell download (see
``data/README.md``).

What a scene looks like (imitating Cornell's rig, seen obliquely from above):

* a light, slightly textured board with faint marks, a white panel at the back, carpet
  and some clutter at the image borders, soft uneven lighting and a slight camera blur; the rig
  stays put for :data:`SESSION_LENGTH` consecutive images, then moves a little;
* one household object somewhere in the central region, in any rotation, with
  shading from its height profile, a little texture, a soft shadow and, for tall
  objects, the front face that Cornell's oblique camera sees.

Everything is drawn with OpenCV polygons (anti-aliased) and blurs: no 3D engine.

Object families (each object -- shape, colour, size -- is generated once and shown in
2-5 images at different poses, as Cornell shows each object ~3.7 times):

``long``    pens, markers, screwdrivers, remote controls: grasped across the shaft
            (or the shaft of a screwdriver) at several points along it.
``box``     printed boxes lying on one of their faces: across the short side at
            several points, and across the long side too when it fits the gripper.
``round``   cans, jars (seen from above: the lid), balls: across the diameter at
            several angles.
``ring``    tape rolls and mugs: across the rim wall (one jaw in the hole), across a
            mug's handle, across a small roll's diameter.
``angled``  L- and T-shaped tools (Allen keys, brackets, hammers, spatulas): across
            each arm, away from the joint where a jaw would hit the other arm.

Labels follow a human labeller's physics: a positive closes the gripper across a part
narrower than the maximum opening (:data:`MAX_OPENING` px), centred on it, with the
opening a little wider than the part, so both jaws (15-40 px) land on free space; this
is checked against the rendered height map. Negatives (0-4 per image) are the classic
mistakes: jaws closing along the long axis or diagonally onto the object, an opening
narrower than the part, a rectangle off the object, an opening too wide for the gripper.

Depth is a table plane (about 1.1 m away, tilted as in the real files) minus the
object's height, with sensor noise and a few small NaN / 0 holes (``load_depth`` fills
them), stored as float32 metres quantised to 1/512 m (about 2 mm, like a Kinect at 1 m).

File layout of ``generate_dataset(out_dir)`` (ids start at 0100, like Cornell)::

    out_dir/pcd0100r.png      RGB, 640x480
    out_dir/pcd0100d.tiff     float32 depth in metres (deflate-compressed)
    out_dir/pcd0100cpos.txt   positive rectangles (Cornell format, CRLF)
    out_dir/pcd0100cneg.txt   negative rectangles
    ...
    out_dir/objects.csv       id,object  (e.g. 0100,pen-003): for object-wise splits
    out_dir/synthetic.json    what generated the folder (n, seed, generator version)

Everything is a function of ``(seed, image index)`` only: the same seed gives
byte-identical files, and image k is the same whatever ``n`` is. :func:`ensure_dataset`
is the kit's default data folder: it generates :data:`DEFAULT_N` images there on first use.
"""

from __future__ import annotations

import csv
import functools
import io
import json
import math
import os
import shutil
import tempfile
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from . import checks
from .config import DATA_ENV_VAR as ENV_VAR
from .config import default_data_dir
from .errors import InputError
from .grasp import Grasp, GraspRectangle, save_cornell_rectangles
from .metrics import best_iou

#: Images in the default set (about 135 objects), generated in about 50 s on first use
#: (141 MB on disk; measured on 2 CPU cores). Measured: AGN trained on 200 images reached 65% on the test
#: split, on 500 images 82% -- the 7k-parameter net needs the variety.
DEFAULT_N = 500
#: Bump when the generator's output changes, so stale default sets are regenerated.
GENERATOR_VERSION = 2
IMAGE_WIDTH, IMAGE_HEIGHT = 640, 480
FIRST_ID = 100
#: The gripper's maximum opening in pixels: positives' openings never exceed it
#: (the kit scales widths by 150 px, so every positive stays well inside that scale).
MAX_OPENING = 100.0
#: Size of one pixel on the table, in metres (a Kinect at ~1.1 m): turns pixel sizes
#: into object heights for the depth image and the shading.
METRES_PER_PIXEL = 0.0015
MARKER_NAME = "synthetic.json"
#: The object families (see the module docstring); object ids are ``<subtype>-<number>``.
FAMILIES = ("long", "box", "round", "ring", "angled")

_DEPTH_STEP = 1.0 / 512  # depth quantisation (m): exact in float32, compresses well
# Lossless: deflate after TIFF's horizontal-difference predictor (measured 1.4x smaller than deflate alone
# on these quantised depths). OpenCV, tifffile (imageio) and Pillow read it as is; the floating-point
# predictor is smaller still, but tifffile then needs the extra 'imagecodecs' package.
_TIFF_PARAMS = [cv2.IMWRITE_TIFF_COMPRESSION, cv2.IMWRITE_TIFF_COMPRESSION_ADOBE_DEFLATE,
                cv2.IMWRITE_TIFF_PREDICTOR, cv2.IMWRITE_TIFF_PREDICTOR_HORIZONTAL]
_PNG_PARAMS = [cv2.IMWRITE_PNG_COMPRESSION, 6]


# --- random streams ---------------------------------------------------------------------


def _rng(seed: int, *key: int) -> np.random.Generator:
    """An independent random stream for (seed, key): objects and images never share one."""
    return np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=tuple(int(k) for k in key)))


_OBJECT_STREAM, _IMAGE_STREAM, _RIG_STREAM = 1, 2, 3
#: Images per "session": the rig (board, panel, lights, table plane) stays put for this
#: many consecutive images, as in Cornell's recording sessions, then moves a little.
SESSION_LENGTH = 25


def _views_of_object(seed: int, j: int) -> int:
    """How many images show object j (2-5, mean ~3.7 as in Cornell)."""
    return int(_rng(seed, _OBJECT_STREAM, j, 0).choice([2, 3, 4, 5], p=[0.12, 0.26, 0.35, 0.27]))


_OBJECT_STARTS: dict[int, list[int]] = {}  # seed -> first image of objects 0, 1, 2, ... (grown on demand)


def object_of_image(index: int, seed: int = 0) -> tuple[int, int]:
    """``(object number, view number)`` of image ``index``: consecutive images show one object."""
    if index < 0:
        raise ValueError(f"image index must be >= 0, got {index}")
    starts = _OBJECT_STARTS.setdefault(int(seed), [0])
    while starts[-1] <= index:
        starts.append(starts[-1] + _views_of_object(seed, len(starts) - 1))
    j = int(np.searchsorted(starts, index, side="right")) - 1
    return j, index - starts[j]


# --- geometry helpers (object-local pixel coordinates, x right, y down) -----------------


def _circle(r, cx=0.0, cy=0.0, n=None) -> np.ndarray:
    n = n or int(np.clip(r * 2.5, 24, 120))
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.stack([cx + r * np.cos(t), cy + r * np.sin(t)], axis=1)


def _ellipse(rx, ry, cx=0.0, cy=0.0, n=48) -> np.ndarray:
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.stack([cx + rx * np.cos(t), cy + ry * np.sin(t)], axis=1)


def _rect(x0, y0, x1, y1) -> np.ndarray:
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=float)


def _rounded_rect(x0, y0, x1, y1, r) -> np.ndarray:
    r = max(0.5, min(r, (x1 - x0) / 2, (y1 - y0) / 2))
    pts = []
    for cx, cy, a0 in [(x1 - r, y1 - r, 0), (x0 + r, y1 - r, 90), (x0 + r, y0 + r, 180), (x1 - r, y0 + r, 270)]:
        for a in np.radians(np.linspace(a0, a0 + 90, 7)):
            pts.append((cx + r * math.cos(a), cy + r * math.sin(a)))
    return np.array(pts)


def _capsule(x0, x1, w, y=0.0) -> np.ndarray:
    """A bar from x0 to x1 along x, w wide, with round ends."""
    return _rounded_rect(x0, y - w / 2, x1, y + w / 2, w / 2)


def _rotate(points, degrees) -> np.ndarray:
    a = math.radians(degrees)  # clockwise on screen for positive degrees (y down)
    m = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    return np.asarray(points, float) @ m.T


# --- colours ----------------------------------------------------------------------------


def _hsv(h, s, v) -> np.ndarray:
    """HSV (h in degrees, s and v in 0..1) to an RGB float array."""
    px = np.array([[[h / 2 % 180, s * 255, v * 255]]], dtype=np.float32)
    return cv2.cvtColor(px.astype(np.uint8), cv2.COLOR_HSV2RGB)[0, 0].astype(float) / 255


def _colour(rng, kind="any") -> np.ndarray:
    """A household-object colour: saturated plastic, dark, white, metal, wood, cardboard."""
    if kind == "any":
        kind = rng.choice(["plastic", "plastic", "plastic", "dark", "white", "pastel"])
    if kind == "plastic":
        return _hsv(rng.uniform(0, 360), rng.uniform(0.55, 0.95), rng.uniform(0.35, 0.9))
    if kind == "pastel":
        return _hsv(rng.uniform(0, 360), rng.uniform(0.25, 0.5), rng.uniform(0.7, 0.9))
    if kind == "dark":
        return _hsv(rng.uniform(0, 360), rng.uniform(0, 0.3), rng.uniform(0.08, 0.22))
    if kind == "white":
        return _hsv(rng.uniform(0, 360), rng.uniform(0, 0.08), rng.uniform(0.8, 0.9))
    if kind == "metal":
        return _hsv(rng.uniform(190, 230), rng.uniform(0, 0.08), rng.uniform(0.5, 0.75))
    if kind == "wood":
        return _hsv(rng.uniform(22, 36), rng.uniform(0.45, 0.7), rng.uniform(0.55, 0.8))
    if kind == "cardboard":
        return _hsv(rng.uniform(26, 36), rng.uniform(0.35, 0.55), rng.uniform(0.5, 0.7))
    raise ValueError(kind)


# --- objects ----------------------------------------------------------------------------


@dataclass
class Part:
    """One drawable piece of an object, in object-local pixel coordinates.

    ``kind``: ``solid`` (paints colour and height), ``decal`` (paints colour only, on
    the object), ``cut`` (a hole through the solid before it, e.g. a tape roll's) or
    ``hole`` (an opening in the solid before it with a floor of ``colour`` at ``height``,
    e.g. the inside of a mug). ``profile``: ``flat`` (height ``height`` with a bevel of
    ``radius`` px) or ``round`` (a lying cylinder of half-width ``radius`` px).
    ``skirt``: draw the part's side as the oblique camera sees it (default: flat parts
    at least 12 mm tall).
    """

    polygon: np.ndarray
    kind: str = "solid"
    colour: np.ndarray | None = None
    height: float = 0.0
    profile: str = "flat"
    radius: float = 3.0
    gloss: float = 0.0
    texture: tuple = ()
    skirt: bool | None = None

    def has_skirt(self) -> bool:
        if self.skirt is not None:
            return self.skirt
        return self.kind == "solid" and self.profile == "flat" and self.height >= 0.012


@dataclass
class Bar:
    """A straight graspable section: centre, unit axis, usable length, width across."""

    centre: tuple
    axis: tuple
    length: float
    width: float
    graspable: bool = True  # False: only for "too wide for the gripper" negatives


@dataclass
class Disc:
    """A round section grasped across its diameter."""

    centre: tuple
    diameter: float


@dataclass
class Wall:
    """A ring wall (tape roll, mug rim) grasped radially, one jaw in the hole."""

    centre: tuple
    r_in: float
    r_out: float


@dataclass
class Shape:
    parts: list
    affordances: list
    max_height: float


def _mm(px):
    return px * METRES_PER_PIXEL


def _make_object(seed: int, j: int) -> dict:
    """The fixed identity of object j: family, subtype, sizes, colours, decoration."""
    rng = _rng(seed, _OBJECT_STREAM, j, 1)
    family = str(rng.choice(FAMILIES, p=[0.28, 0.2, 0.16, 0.16, 0.2]))
    spec = {"family": family, "tex_seed": int(rng.integers(2**31))}
    u = rng.uniform
    if family == "long":
        sub = str(rng.choice(["pen", "marker", "screwdriver", "remote"], p=[0.3, 0.25, 0.25, 0.2]))
        spec["subtype"] = sub
        if sub == "pen":
            spec.update(length=u(100, 170), width=u(8, 13), cap=u(0.22, 0.35), body=_colour(rng),
                        cap_colour=_colour(rng) if u() < 0.6 else None, clip=u() < 0.7)
        elif sub == "marker":
            spec.update(length=u(95, 145), width=u(14, 22), cap=u(0.25, 0.4), body=_colour(rng, "white")
                        if u() < 0.5 else _colour(rng), cap_colour=_colour(rng, "plastic"), clip=u() < 0.3,
                        tip_colour=_colour(rng, "dark"))
        elif sub == "screwdriver":
            spec.update(handle=u(55, 90), handle_width=u(18, 28), shaft=u(45, 100), shaft_width=u(4, 7),
                        body=_colour(rng, "plastic"), stripe=_colour(rng, rng.choice(["dark", "plastic"])))
        else:
            spec.update(length=u(120, 190), width=u(34, 50), body=_colour(rng, rng.choice(["dark", "dark", "metal"])),
                        buttons=[_colour(rng) for _ in range(3)], rows=int(rng.integers(4, 9)))
    elif family == "box":
        a = u(22, 55)
        b = u(max(a, 35), 85)
        c = u(max(b + 15, 80), 200)
        spec.update(subtype="box", dims=(a, b, c), base=_colour(rng, rng.choice(["plastic", "plastic", "white",
                    "cardboard", "pastel"])), designs=[_box_design(rng) for _ in range(3)])
    elif family == "round":
        sub = str(rng.choice(["can", "jar", "ball"]))
        spec["subtype"] = sub
        if sub == "can":
            spec.update(diameter=u(40, 72), height=u(0.08, 0.14), colour=_colour(rng, "metal"),
                        ring=_colour(rng, "plastic") if u() < 0.5 else None)
        elif sub == "jar":
            spec.update(diameter=u(45, 85), height=u(0.05, 0.13), colour=_colour(rng),
                        label=_colour(rng, rng.choice(["white", "plastic"])))
        else:
            spec.update(diameter=u(34, 68), colour=_colour(rng, rng.choice(["plastic", "pastel"])),
                        seam=_colour(rng, "white"))
    elif family == "ring":
        sub = str(rng.choice(["tape", "mug"]))
        spec["subtype"] = sub
        if sub == "tape":
            t = u(8, 18)
            spec.update(r_out=u(t + 20, 48), wall=t, height=u(0.02, 0.05),
                        colour=(_colour(rng, rng.choice(["cardboard", "metal", "pastel", "plastic"]))),
                        core=_colour(rng, "cardboard"))
        else:
            spec.update(r_out=u(28, 42), wall=u(4, 7), height=u(0.08, 0.11), colour=_colour(rng),
                        handle_len=u(20, 30), handle_w=u(30, 42), bar=u(6, 9))
    else:
        sub = str(rng.choice(["allen-key", "bracket", "hammer", "spatula"]))
        spec["subtype"] = sub
        if sub == "allen-key":
            spec.update(width=u(6, 11), arm1=u(70, 130), arm2=u(28, 50),
                        colour=_colour(rng, rng.choice(["dark", "metal"])))
        elif sub == "bracket":
            spec.update(width=u(14, 26), arm1=u(80, 160), arm2=u(50, 110), angle=u(86, 94),
                        colour=_colour(rng, rng.choice(["metal", "plastic", "wood"])), ticks=u() < 0.5)
        elif sub == "hammer":
            spec.update(handle=u(110, 175), handle_width=u(14, 22), head=u(60, 100), head_width=u(18, 28),
                        handle_colour=_colour(rng, rng.choice(["wood", "dark", "plastic"])),
                        head_colour=_colour(rng, rng.choice(["metal", "dark"])))
        else:
            spec.update(handle=u(80, 130), handle_width=u(10, 16), blade=u(50, 80), blade_width=u(40, 72),
                        handle_colour=_colour(rng, rng.choice(["dark", "wood", "plastic"])),
                        blade_colour=_colour(rng, rng.choice(["plastic", "metal", "dark"])))
    spec["name"] = f"{spec['subtype']}-{j:03d}"
    return spec


def _box_design(rng) -> list:
    """The print on one face of a box, in face coordinates u, v in [-0.5, 0.5]."""
    items = []
    if rng.uniform() < 0.8:  # a broad colour band
        v0 = rng.uniform(-0.5, 0.2)
        items.append(("rect", -0.5, v0, 0.5, v0 + rng.uniform(0.15, 0.5), _colour(rng)))
    for _ in range(int(rng.integers(1, 4))):  # picture / logo blocks
        u0, v0 = rng.uniform(-0.45, 0.2), rng.uniform(-0.45, 0.2)
        shape = "ellipse" if rng.uniform() < 0.35 else "rect"
        items.append((shape, u0, v0, u0 + rng.uniform(0.1, 0.35), v0 + rng.uniform(0.1, 0.3), _colour(rng)))
    text = _colour(rng, rng.choice(["dark", "white", "plastic"]))
    for _ in range(int(rng.integers(2, 9))):  # lines of text
        u0, v0 = rng.uniform(-0.45, 0.25), rng.uniform(-0.45, 0.4)
        items.append(("rect", u0, v0, u0 + rng.uniform(0.1, 0.4), v0 + rng.uniform(0.025, 0.06), text))
    return items


def _build_shape(spec: dict, rng) -> Shape:
    """The parts and graspable sections of an object for one image.

    Everything about the object's looks comes from ``spec``; ``rng`` (the image's) only
    picks how it lies, e.g. which face of a box is on the table.
    """
    sub = spec["subtype"]
    tex = ("speckle", 0.03)
    if sub in ("pen", "marker"):
        L, w = spec["length"], spec["width"]
        lc = spec["cap"] * L
        body, capc = spec["body"], spec["cap_colour"] if spec["cap_colour"] is not None else spec["body"] * 0.8
        tip = 8 if sub == "pen" else 5
        parts = [
            Part(np.array([[-L / 2 + 1, -w * 0.35], [-L / 2 - tip, -w * 0.12], [-L / 2 - tip, w * 0.12],
                           [-L / 2 + 1, w * 0.35]]), colour=spec["tip_colour"] if sub == "marker" else
                 np.array([0.75, 0.73, 0.7]), height=_mm(w * 0.8), profile="round", radius=w * 0.3, gloss=0.5),
            Part(_capsule(-L / 2, L / 2 - lc + 2, w), colour=body, height=_mm(w), profile="round",
                 radius=w / 2, gloss=0.45, texture=tex),
            Part(_capsule(L / 2 - lc, L / 2, w + 2), colour=capc, height=_mm(w + 2), profile="round",
                 radius=w / 2 + 1, gloss=0.45, texture=tex),
        ]
        if spec["clip"]:
            parts.append(Part(_rounded_rect(L / 2 - lc + 3, -1.4, L / 2 - 4, 1.4, 1.2), kind="decal",
                              colour=np.array([0.8, 0.8, 0.82]) if sub == "pen" else capc * 0.7))
        if sub == "marker":
            parts.append(Part(_rect(-L * 0.2, -w * 0.3, L * 0.15, w * 0.3), kind="decal",
                              colour=capc * 0.9 + 0.05, texture=()))
        return Shape(parts, [Bar((0, 0), (1, 0), L - 14, w + 2)], _mm(w + 2))
    if sub == "screwdriver":
        lh, wh, ls, ws = spec["handle"], spec["handle_width"], spec["shaft"], spec["shaft_width"]
        x0 = -(lh + ls) / 2
        metal = np.array([0.72, 0.73, 0.76])
        parts = [
            Part(_rect(x0 + lh - 4, -ws / 2, x0 + lh + ls, ws / 2), colour=metal, height=_mm(ws), profile="round",
                 radius=ws / 2, gloss=0.8, texture=("brushed", 0.08)),
            Part(np.array([[x0 + lh + ls, -ws / 2], [x0 + lh + ls + 6, -ws * 0.25], [x0 + lh + ls + 6, ws * 0.25],
                           [x0 + lh + ls, ws / 2]]), colour=metal * 0.9, height=_mm(ws * 0.6), profile="round",
                 radius=ws / 3, gloss=0.8),
            Part(_capsule(x0, x0 + lh, wh), colour=spec["body"], height=_mm(wh), profile="round", radius=wh / 2,
                 gloss=0.55, texture=tex),
            Part(_rounded_rect(x0 + lh - 10, -wh * 0.42, x0 + lh + 2, wh * 0.42, 3), colour=spec["body"] * 0.85,
                 height=_mm(wh * 0.85), profile="round", radius=wh * 0.42, gloss=0.5),
        ]
        for k in range(3):  # rubber grip stripes along the handle
            y = (k - 1) * wh * 0.28
            parts.append(Part(_rounded_rect(x0 + lh * 0.15, y - 1.6, x0 + lh * 0.85, y + 1.6, 1.5), kind="decal",
                              colour=spec["stripe"]))
        return Shape(parts, [Bar((x0 + lh / 2, 0), (1, 0), lh - 16, wh),
                             Bar((x0 + lh + ls / 2 + 4, 0), (1, 0), max(ls - 20, 4), ws)], _mm(wh))
    if sub == "remote":
        L, w = spec["length"], spec["width"]
        parts = [Part(_rounded_rect(-L / 2, -w / 2, L / 2, w / 2, w * 0.3), colour=spec["body"], height=_mm(18),
                      profile="round", radius=w * 0.3, gloss=0.3, texture=tex)]
        rows, pitch = spec["rows"], (L * 0.75) / spec["rows"]
        for r in range(rows):
            x = -L * 0.36 + r * pitch
            for c in range(3):
                y = (c - 1) * w * 0.28
                colour = spec["buttons"][(r * 3 + c) % 3] if r % 2 else spec["buttons"][0]
                parts.append(Part(_rounded_rect(x, y - w * 0.09, x + pitch * 0.6, y + w * 0.09, 2), kind="decal",
                                  colour=colour))
        parts.append(Part(_circle(w * 0.14, L * 0.42, 0), kind="decal", colour=np.array([0.7, 0.1, 0.1])))
        return Shape(parts, [Bar((0, 0), (1, 0), L - 20, w)], _mm(18))
    if sub == "box":
        a, b, c = spec["dims"]
        face = int(rng.choice(3, p=[0.6, 0.28, 0.12] if c <= 130 else [0.68, 0.32, 0.0]))
        short, long_, height = [(b, c, a), (a, c, b), (a, b, c)][face]
        parts = [Part(_rect(-long_ / 2, -short / 2, long_ / 2, short / 2), colour=spec["base"], height=_mm(height),
                      profile="flat", radius=2.5, gloss=0.3, texture=("speckle", 0.02))]
        for shape, u0, v0, u1, v1, col in spec["designs"][face]:
            u0, u1 = np.clip([u0, u1], -0.47, 0.47) * long_
            v0, v1 = np.clip([v0, v1], -0.47, 0.47) * short
            poly = _rect(u0, v0, u1, v1) if shape == "rect" else _ellipse((u1 - u0) / 2, (v1 - v0) / 2,
                                                                           (u0 + u1) / 2, (v0 + v1) / 2)
            parts.append(Part(poly, kind="decal", colour=col))
        aff = [Bar((0, 0), (1, 0), long_ - 16, short)]
        aff.append(Bar((0, 0), (0, 1), short - 16, long_, graspable=long_ + 12 <= MAX_OPENING))
        return Shape(parts, aff, _mm(height))
    if sub == "can":
        d = spec["diameter"]
        r = d / 2
        parts = [Part(_circle(r), colour=spec["colour"] * 1.05, height=spec["height"], profile="flat", radius=2.5,
                      gloss=0.7, texture=("rings", 3.0, 0.04)),
                 Part(_circle(r - 3.5), colour=spec["colour"] * 0.85, height=spec["height"] - 0.004, profile="flat",
                      radius=1.5, gloss=0.6, texture=("brushed", 0.05)),
                 Part(_ellipse(r * 0.22, r * 0.12, r * 0.35, 0), kind="decal", colour=np.array([0.15, 0.15, 0.17])),
                 Part(_rounded_rect(-r * 0.2, -r * 0.12, r * 0.3, r * 0.12, r * 0.1), kind="decal",
                      colour=spec["colour"] * 1.1)]
        if spec["ring"] is not None:  # a printed ring on the rim, as on many cans
            parts.insert(1, Part(_circle(r - 1.2), kind="decal", colour=spec["ring"]))
        return Shape(parts, [Disc((0, 0), d)], spec["height"])
    if sub == "jar":
        d = spec["diameter"]
        r = d / 2
        parts = [Part(_circle(r), colour=spec["colour"], height=spec["height"], profile="flat", radius=3.0,
                      gloss=0.35, texture=("speckle", 0.025))]
        for k in range(int(r * 1.2)):  # ridges on the rim
            a = 2 * np.pi * k / int(r * 1.2)
            p = np.array([[r - 3.2, -0.7], [r - 0.3, -0.7], [r - 0.3, 0.7], [r - 3.2, 0.7]])
            parts.append(Part(_rotate(p, math.degrees(a)), kind="decal", colour=spec["colour"] * 0.7))
        parts.append(Part(_circle(r * 0.62), kind="decal", colour=spec["label"]))
        parts.append(Part(_rect(-r * 0.4, -r * 0.08, r * 0.4, r * 0.08), kind="decal", colour=spec["colour"] * 0.6))
        return Shape(parts, [Disc((0, 0), d)], spec["height"])
    if sub == "ball":
        d = spec["diameter"]
        seam = _ellipse(d * 0.52, d * 0.22, 0, d * 0.12, n=64)
        parts = [Part(_circle(d / 2), colour=spec["colour"], height=_mm(d), profile="round", radius=d / 2,
                      gloss=0.25, texture=("speckle", 0.05)),
                 Part(np.concatenate([seam, _ellipse(d * 0.52, d * 0.16, 0, d * 0.12, n=64)[::-1]]), kind="decal",
                      colour=spec["seam"])]
        return Shape(parts, [Disc((0, 0), d)], _mm(d))
    if sub == "tape":
        ro, t = spec["r_out"], spec["wall"]
        ri = ro - t
        parts = [Part(_circle(ro), colour=spec["colour"], height=spec["height"], profile="flat", radius=2.0,
                      gloss=0.4, texture=("rings", 2.2, 0.05)),
                 Part(_circle(ri + 3), kind="decal", colour=spec["core"]),
                 Part(_circle(ri), kind="cut")]
        aff = [Wall((0, 0), ri, ro)]
        if 2 * ro + 10 <= MAX_OPENING:
            aff.append(Disc((0, 0), 2 * ro))
        return Shape(parts, aff, spec["height"])
    if sub == "mug":
        ro, t, h = spec["r_out"], spec["wall"], spec["height"]
        hl, hw, bar = spec["handle_len"], spec["handle_w"], spec["bar"]
        col = spec["colour"]
        parts = [Part(_rounded_rect(ro - 8, -hw / 2, ro + hl, hw / 2, bar), colour=col, height=h * 0.8,
                      profile="round", radius=bar / 2, gloss=0.5),
                 Part(_rounded_rect(ro - 2, -hw / 2 + bar, ro + hl - bar, hw / 2 - bar, bar * 0.4), kind="cut",
                      skirt=False),
                 Part(_circle(ro), colour=col, height=h, profile="flat", radius=2.0, gloss=0.5),
                 Part(_circle(ro - t), kind="hole", colour=col * 0.6, height=0.012)]
        aff = [Wall((0, 0), ro - t, ro), Bar((ro + hl - bar / 2, 0), (0, 1), max(hw - 2 * bar - 6, 2), bar)]
        return Shape(parts, aff, h)
    if sub == "allen-key":
        w, a1, a2 = spec["width"], spec["arm1"], spec["arm2"]
        cx, cy = a1 * 0.35, a2 * 0.3
        parts = [Part(_capsule(-cx, a1 - cx, w, -cy), colour=spec["colour"], height=_mm(w), profile="round",
                      radius=w / 2, gloss=0.7, texture=("brushed", 0.05)),
                 Part(_capsule(-cy, a2 - cy, w) @ np.array([[0, 1], [1, 0]]) + [-cx, 0], colour=spec["colour"],
                      height=_mm(w), profile="round", radius=w / 2, gloss=0.7, texture=("brushed", 0.05))]
        aff = [Bar((a1 / 2 - cx, -cy), (1, 0), a1 - 8, w), Bar((-cx, a2 / 2 - cy), (0, 1), a2 - 8, w)]
        return Shape(parts, aff, _mm(w))
    if sub == "bracket":
        w, a1, a2, ang = spec["width"], spec["arm1"], spec["arm2"], spec["angle"]
        col = spec["colour"]
        texture = ("grain", 5.0, 0.06) if col[0] > col[2] * 1.4 else ("brushed", 0.05)
        arm2 = _rotate(_rect(-w / 2, -w / 2, a2, w / 2), ang)
        d2 = np.array([math.cos(math.radians(ang)), math.sin(math.radians(ang))])
        shift = -np.array([a1 * 0.3, a2 * 0.25])
        parts = [Part(_rect(-w / 2, -w / 2, a1, w / 2) + shift, colour=col, height=_mm(w * 0.5), profile="flat",
                      radius=2.0, gloss=0.4, texture=texture),
                 Part(arm2 + shift, colour=col, height=_mm(w * 0.5), profile="flat", radius=2.0, gloss=0.4,
                      texture=texture)]
        if spec["ticks"]:
            for k in range(int(a1 / 8)):
                x = w / 2 + k * 8
                parts.append(Part(_rect(x, -w / 2, x + 1.0, -w / 2 + (6 if k % 5 else 10)) + shift, kind="decal",
                                  colour=col * 0.3))
        aff = [Bar(tuple(np.array([a1 / 2, 0]) + shift), (1, 0), a1 - 8, w),
               Bar(tuple(d2 * a2 / 2 + shift), tuple(d2), a2 - 8, w)]
        return Shape(parts, aff, _mm(w * 0.5))
    if sub == "hammer":
        lh, wh, hl, hw = spec["handle"], spec["handle_width"], spec["head"], spec["head_width"]
        x0 = -lh * 0.45
        xh = x0 + lh  # head centre
        head = np.array([[xh - hw / 2, -hl * 0.42], [xh - hw * 0.35, -hl / 2], [xh + hw * 0.35, -hl / 2],
                         [xh + hw / 2, -hl * 0.42], [xh + hw / 2, hl * 0.2], [xh + hw * 0.15, hl / 2],
                         [xh - hw * 0.15, hl / 2], [xh - hw / 2, hl * 0.2]])
        hcol = spec["handle_colour"]
        texture = ("grain", 6.0, 0.08) if hcol[0] > hcol[2] * 1.4 and hcol[0] > 0.3 else tex
        parts = [Part(_capsule(x0, xh, wh), colour=hcol, height=_mm(wh), profile="round", radius=wh / 2,
                      gloss=0.3, texture=texture),
                 Part(head, colour=spec["head_colour"], height=_mm(hw), profile="flat", radius=3.0, gloss=0.7,
                      texture=("brushed", 0.06))]
        arm = hl / 2 - wh / 2
        aff = [Bar(((x0 + xh - hw / 2) / 2, 0), (1, 0), lh - hw / 2 - 16, wh),
               Bar((xh, -(wh / 2 + arm / 2)), (0, 1), arm - 6, hw), Bar((xh, wh / 2 + arm / 2), (0, 1), arm - 6, hw)]
        return Shape(parts, aff, _mm(hw))
    if sub == "spatula":
        lh, wh, lb, wb = spec["handle"], spec["handle_width"], spec["blade"], spec["blade_width"]
        x0 = -(lh + lb) / 2
        parts = [Part(_capsule(x0, x0 + lh + 6, wh), colour=spec["handle_colour"], height=_mm(wh),
                      profile="round", radius=wh / 2, gloss=0.35, texture=tex),
                 Part(_rounded_rect(x0 + lh, -wb / 2, x0 + lh + lb, wb / 2, 8), colour=spec["blade_colour"],
                      height=_mm(5), profile="flat", radius=1.5, gloss=0.4, texture=tex)]
        for k in range(3):  # slots in the blade
            y = (k - 1) * wb * 0.25
            parts.append(Part(_rounded_rect(x0 + lh + lb * 0.2, y - 2, x0 + lh + lb * 0.8, y + 2, 2), kind="cut"))
        aff = [Bar((x0 + lh / 2, 0), (1, 0), lh - 14, wh),
               Bar((x0 + lh + lb / 2, 0), (1, 0), lb - 20, wb, graspable=wb + 12 <= MAX_OPENING)]
        return Shape(parts, aff, _mm(wh))
    raise ValueError(f"unknown subtype {sub!r}")


# --- rendering --------------------------------------------------------------------------


def _fill(shape, polygon, origin) -> np.ndarray:
    """Anti-aliased coverage (0..1 float32) of a polygon given in image coordinates."""
    mask = np.zeros(shape, np.uint8)
    pts = np.round((np.asarray(polygon) - origin) * 16).astype(np.int32)
    cv2.fillPoly(mask, [pts], 255, cv2.LINE_AA, shift=4)
    return mask.astype(np.float32) / 255


def _texture(texture, local_x, local_y, rng, tex_seed) -> np.ndarray | float:
    """A multiplicative albedo texture in object coordinates (so it turns with the object)."""
    if not texture:
        return 1.0
    kind = texture[0]
    if kind == "speckle":
        return 1 + texture[1] * rng.standard_normal(local_x.shape, dtype=np.float32)
    if kind == "brushed":  # streaks along the object's x axis
        streaks = np.random.default_rng(tex_seed).standard_normal(512).astype(np.float32)
        streaks = np.convolve(streaks, np.ones(3) / 3, mode="same")
        return 1 + texture[1] * np.interp(local_y, np.arange(-256, 256), streaks)
    if kind == "grain":  # wood grain along x
        period, amp = texture[1], texture[2]
        wobble = 2.5 * np.sin(local_x / 37.0 + tex_seed % 7) + 1.5 * np.sin(local_x / 11.0 + tex_seed % 5)
        return 1 + amp * np.sin(2 * np.pi * (local_y + wobble) / period) * np.sin(local_y / 17.0 + 1)
    if kind == "rings":  # concentric layers (tape, can rims)
        radius = np.hypot(local_x, local_y)
        return 1 + texture[2] * np.sin(2 * np.pi * radius / texture[1] + tex_seed % 11)
    raise ValueError(kind)


@dataclass
class _ObjectLayer:
    """An object rendered in a crop of the image.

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

    def height_at(self, points) -> np.ndarray:
        """Plan-view object height (m) at image points (nearest pixel); 0 outside the crop."""
        pts = np.round(np.asarray(points, float)).astype(int) - [self.x0, self.y0]
        h, w = self.height.shape
        inside = (pts[:, 0] >= 0) & (pts[:, 0] < w) & (pts[:, 1] >= 0) & (pts[:, 1] < h)
        out = np.zeros(len(pts))
        out[inside] = self.height[pts[inside, 1], pts[inside, 0]]
        return out


def _transform(matrix, points) -> np.ndarray:
    return np.asarray(points, float) @ matrix[:, :2].T + matrix[:, 2]


def _sweep_down(a, length):
    """The region a vertical face of ``length`` px below ``a`` covers, and each pixel's drop
    below the top edge (px): what the oblique camera sees of a part's side."""
    length = int(round(length))
    kernel = np.ones((length + 1, 1), np.uint8)
    swept = cv2.dilate(a, kernel, anchor=(0, length))
    rows = np.arange(a.shape[0], dtype=np.float32)[:, None]
    last = np.maximum.accumulate(np.where(a > 0.5, rows, -1e6), axis=0)
    return swept, rows - last


def _render_object(shape: Shape, matrix, rng, tex_seed, parallax=0.4, pad=48) -> _ObjectLayer:
    """Rasterise an object's parts (painter's order): sides first, then tops, decals, holes.

    ``parallax``: image px a point moves down per px it is lower (the camera looks at the
    board from its near side, so tall objects show their front face).
    """
    polys = [_transform(matrix, p.polygon) for p in shape.parts]
    allpts = np.concatenate(polys)
    drop = parallax * shape.max_height / METRES_PER_PIXEL
    x0, y0 = np.floor(allpts.min(0)).astype(int) - pad
    x1, y1 = np.ceil(allpts.max(0) + [0, drop]).astype(int) + pad
    x0, y0 = max(x0, 0), max(y0, 0)
    x1, y1 = min(x1, IMAGE_WIDTH), min(y1, IMAGE_HEIGHT)
    size = (y1 - y0, x1 - x0)
    origin = np.array([x0, y0], float)
    # object-local coordinates of every crop pixel, for textures
    inv = cv2.invertAffineTransform(matrix)
    gy, gx = np.mgrid[y0:y1, x0:x1].astype(np.float32)
    local_x = inv[0, 0] * gx + inv[0, 1] * gy + inv[0, 2]
    local_y = inv[1, 0] * gx + inv[1, 1] * gy + inv[1, 2]
    alpha = np.zeros(size, np.float32)
    albedo = np.zeros(size + (3,), np.float32)
    height = np.zeros(size, np.float32)
    visible = np.zeros(size, np.float32)
    gloss = np.zeros(size, np.float32)
    side = np.zeros(size, np.float32)

    def paint(a, colour):
        albedo[...] += (colour - albedo) * a[..., None]

    def colour_of(part, factor=1.0):
        tex = np.asarray(_texture(part.texture, local_x, local_y, rng, tex_seed), np.float32)
        return np.clip(part.colour * factor, 0, 1).astype(np.float32) * tex[..., None]

    for part, poly in zip(shape.parts, polys):  # the sides, behind every top
        if not part.has_skirt():
            continue
        length = parallax * part.height / METRES_PER_PIXEL
        swept, below = _sweep_down(_fill(size, poly, origin), length)
        below = np.clip(below / max(length, 1), 0, 1)
        paint(swept, colour_of(part, 0.62) * (1 - 0.25 * below)[..., None])
        alpha = np.maximum(alpha, swept)
        visible = np.maximum(visible, np.where(swept > 0.5, part.height * (1 - below), 0))
        side = np.maximum(side, swept)
    host = None
    for part, poly in zip(shape.parts, polys):
        a = _fill(size, poly, origin)
        solid = a > 0.5
        if part.kind in ("cut", "hole"):
            floor = part.height if part.kind == "hole" else 0.0
            height[solid] = floor
            length = parallax * (host.height - floor) / METRES_PER_PIXEL if part.skirt is not False else 0.0
            shifted = _fill(size, poly + [0, length], origin)
            through, wall = a * shifted, a * (1 - shifted)
            if part.kind == "cut":
                alpha *= 1 - through
            else:
                paint(through, colour_of(part))
            paint(wall, colour_of(host, 0.5))
            visible[through > 0.5] = floor
            visible[wall > 0.5] = (host.height + floor) / 2
            side = np.maximum(side * (1 - a), wall)
            continue
        if part.kind == "decal":
            paint(a * (alpha > 0.5), colour_of(part))
            continue
        host = part
        paint(a, colour_of(part))
        alpha = np.maximum(alpha, a)
        side *= 1 - a
        dist = cv2.distanceTransform(solid.astype(np.uint8), cv2.DIST_L2, 5) - 0.5
        if part.profile == "round":
            s = np.clip(dist / part.radius, 0, 1)
            h = part.height * (0.45 + 0.55 * np.sqrt(1 - (1 - s) ** 2))
        else:
            h = part.height * (0.88 + 0.12 * np.clip(dist / part.radius, 0, 1))
        height[solid] = h[solid]
        visible[solid] = h[solid]
        gloss[solid] = part.gloss
    return _ObjectLayer(x0, y0, alpha, albedo, height, visible, gloss, side)


def _shade(layer: _ObjectLayer, light) -> np.ndarray:
    """Lambert shading plus a specular highlight from the tops' normals; sides keep their colour."""
    h = cv2.GaussianBlur(layer.visible, (0, 0), 1.2) / METRES_PER_PIXEL
    dx = np.clip(cv2.Sobel(h, cv2.CV_32F, 1, 0, ksize=3) / 8, -2.5, 2.5)
    dy = np.clip(cv2.Sobel(h, cv2.CV_32F, 0, 1, ksize=3) / 8, -2.5, 2.5)
    norm = np.sqrt(dx * dx + dy * dy + 1)
    ndotl = (-dx * light[0] - dy * light[1] + light[2]) / norm
    shade = 0.35 + 0.65 * np.clip(ndotl, 0, None) / light[2]
    shade = np.clip(shade, 0, 1.35) * (1 - layer.side) + layer.side
    half = np.array(light) + [0, 0, 1]
    half /= np.linalg.norm(half)
    ndoth = np.clip((-dx * half[0] - dy * half[1] + half[2]) / norm, 0, 1)
    spec = layer.gloss * 0.55 * ndoth ** 60 * (1 - layer.side)
    return layer.albedo * shade[..., None] + spec[..., None]


_GRID_Y, _GRID_X = np.mgrid[0:IMAGE_HEIGHT, 0:IMAGE_WIDTH].astype(np.float32)


def _smooth_noise(rng, cell, amp) -> np.ndarray:
    """Low-frequency blotches: coarse Gaussian noise (one value per ``cell`` px) blown up."""
    coarse = rng.standard_normal((IMAGE_HEIGHT // cell + 2, IMAGE_WIDTH // cell + 2), dtype=np.float32)
    return cv2.resize(coarse * np.float32(amp), (IMAGE_WIDTH, IMAGE_HEIGHT), interpolation=cv2.INTER_CUBIC)


@functools.lru_cache(maxsize=2)
def _rig(seed: int, session: int):
    """The empty scene of one session (cached: consecutive images share it), read-only."""
    arrays = _background(_rng(seed, _RIG_STREAM, session))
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
    j = lambda: rng.normal(0, 4)  # noqa: E731 - the rig moves a little between sessions
    board = np.array([[70 + j(), 108 + j()], [538 + j(), 96 + j()], [588 + j(), 480], [0, 480], [0, 192 + j()]])
    panel = np.array([[18 + j(), -2], [446 + j(), -2], [436 + j(), 124 + j()], [66 + j(), 120 + j()]])
    origin = np.zeros(2)
    grain = rng.standard_normal((H, W), dtype=np.float32)  # one noise field, reused at two scales
    fibres = cv2.GaussianBlur(grain, (0, 0), 0.8)

    carpet = _hsv(rng.uniform(5, 25), rng.uniform(0.25, 0.38), rng.uniform(0.19, 0.26)).astype(np.float32)
    img = carpet * (1 + _smooth_noise(rng, 5, 0.1) + 0.3 * fibres)[..., None]
    if rng.uniform() < 0.7:  # clutter behind the board: a cardboard box ...
        box = np.array([[446, -2], [522, -2], [520, 42], [472, 86], [440, 80]]) + rng.normal(0, 5, (5, 2))
        a = _fill((H, W), box, origin)[..., None]
        img += (_colour(rng, "cardboard").astype(np.float32) - img) * a
        a = _fill((H, W), _rect(478, 14, 506, 30) + rng.normal(0, 3, 2), origin)[..., None]
        img += (np.float32(0.85) - img) * a
    if rng.uniform() < 0.6:  # ... and a dark chair leg
        a = _fill((H, W), _ellipse(22, 40, 620 + j(), 15 + j()), origin)[..., None]
        img += (np.float32(0.07) - img) * a

    tint = (1 + rng.normal(0, 0.008, 3)).astype(np.float32)
    cx, cy = rng.uniform(150, 350), rng.uniform(150, 300)
    # the board is lit from the camera's side: brighter towards the bottom of the image
    light = 1.0 - rng.uniform(0.04, 0.08) * (1 - yy / H) ** 1.5 - 0.05 * ((xx - cx) / 400) ** 2 \
        - 0.02 * ((yy - cy) / 300) ** 2 + _smooth_noise(rng, 60, 0.006) + 0.006 * grain
    marks = np.zeros((H, W), np.float32)  # faint pencil marks and scuffs on the board
    for _ in range(int(rng.integers(2, 8))):
        p = np.array([rng.uniform(20, 560), rng.uniform(130, 470)])
        pts = p + np.cumsum(rng.normal(0, 2.5, (int(rng.integers(3, 9)), 2)), axis=0)
        cv2.polylines(marks, [np.round(pts * 16).astype(np.int32)], False, float(rng.uniform(0.05, 0.2)),
                      1, cv2.LINE_AA, 4)
    light *= 1 - cv2.GaussianBlur(marks, (0, 0), 0.7)
    board_a = _fill((H, W), board, origin)
    white = np.array([0.915, 0.88, 0.88], np.float32) * tint
    img += (white * light[..., None] - img) * board_a[..., None]
    # the panel stands upright, so the ceiling lights leave it greyer than the board
    panel_a = _fill((H, W), panel, origin)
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


# --- labelling --------------------------------------------------------------------------


def _perp(v):
    return np.array([-v[1], v[0]], float)


def _unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def _turn(v, degrees):
    return _rotate([v], degrees)[0]


def _to_image_grasp(matrix, centre, direction, opening, jaw) -> Grasp:
    c = _transform(matrix, [centre])[0]
    d = matrix[:, :2] @ np.asarray(direction, float)
    return Grasp(float(c[0]), float(c[1]), math.atan2(-d[1], d[0]), float(opening), float(jaw))


def _in_image(rect: GraspRectangle, margin=1.0) -> bool:
    x, y = rect.corners[:, 0], rect.corners[:, 1]
    return bool((x >= margin).all() and (x <= IMAGE_WIDTH - 1 - margin).all()
                and (y >= margin).all() and (y <= IMAGE_HEIGHT - 1 - margin).all())


_JAW_T = np.repeat(np.linspace(0, 1, 7), 3)[:, None]
_JAW_OFF = np.tile([0.0, 3.0, 6.0], 7)[:, None]


def _jaw_points(rect: GraspRectangle) -> np.ndarray:
    """Points covering both jaws: the rectangle's two short edges and up to 6 px beyond."""
    p0, p1, p2, p3 = rect.corners
    opening = (p1 - p0) / max(np.linalg.norm(p1 - p0), 1e-9)
    right = p1 + (p2 - p1) * _JAW_T + opening * _JAW_OFF
    left = p0 + (p3 - p0) * _JAW_T - opening * _JAW_OFF
    return np.concatenate([right, left])


def _grasp_is_feasible(rect: GraspRectangle, layer: _ObjectLayer) -> bool:
    """A labeller's physics: centre on the object, both jaws on free space (below half its height)."""
    centre = rect.center
    h_centre = float(layer.height_at([centre])[0])
    if h_centre < 0.004 or rect.width > MAX_OPENING:
        return False
    return bool((layer.height_at(_jaw_points(rect)) < 0.5 * h_centre).all())


def _positive_candidate(aff, matrix, rng) -> Grasp | None:
    n = rng.normal
    if isinstance(aff, Bar):
        if not aff.graspable:
            return None
        axis = _unit(aff.axis)
        jaw = rng.uniform(14, 36)
        reach = max(aff.length / 2 - jaw * 0.3, 0)
        centre = np.array(aff.centre) + axis * rng.uniform(-reach, reach) + _perp(axis) * n(0, 0.8)
        opening = min(aff.width + rng.uniform(8, 24), MAX_OPENING)
        return _to_image_grasp(matrix, centre, _turn(_perp(axis), n(0, 4)), opening, jaw)
    if isinstance(aff, Disc):
        phi = rng.uniform(0, 360)
        centre = np.array(aff.centre) + n(0, 1.0, 2)
        opening = min(aff.diameter + rng.uniform(8, 20), MAX_OPENING)
        jaw = rng.uniform(14, min(36, 0.75 * aff.diameter))
        return _to_image_grasp(matrix, centre, _turn((1, 0), phi), opening, jaw)
    if isinstance(aff, Wall):
        phi = rng.uniform(0, 360)
        radial = _turn((1, 0), phi)
        wall = aff.r_out - aff.r_in
        centre = np.array(aff.centre) + radial * ((aff.r_in + aff.r_out) / 2 + n(0, 0.6))
        jaw = rng.uniform(12, min(30, aff.r_in * 0.9))
        return _to_image_grasp(matrix, centre, _turn(radial, n(0, 4)), wall + rng.uniform(8, 16), jaw)
    raise TypeError(aff)


def _label_positives(shape, matrix, layer, rng) -> list[GraspRectangle]:
    """2-10 diverse feasible grasps, spread over the graspable sections like a human's."""
    want = int(rng.choice(np.arange(2, 11), p=[0.1, 0.12, 0.2, 0.17, 0.14, 0.1, 0.09, 0.05, 0.03]))
    sections = [a for a in shape.affordances if not (isinstance(a, Bar) and not a.graspable)]
    weights = np.array([a.length if isinstance(a, Bar) else math.pi * (a.diameter if isinstance(a, Disc)
                        else a.r_out) / 2 for a in sections], float) + 20
    weights /= weights.sum()
    accepted: list[Grasp] = []
    for _ in range(40 * want):
        if len(accepted) >= want:
            break
        g = _positive_candidate(sections[int(rng.choice(len(sections), p=weights))], matrix, rng)
        rect = g.to_rectangle()
        if not (_in_image(rect) and _grasp_is_feasible(rect, layer)):
            continue
        similar = any(math.hypot(g.x - o.x, g.y - o.y) < 0.45 * min(g.length, o.length) + 3
                      and abs((g.angle - o.angle + math.pi / 2) % math.pi - math.pi / 2) < math.radians(25)
                      for o in accepted)
        if not similar:
            accepted.append(g)
    return [g.to_rectangle() for g in accepted]


def _negative_candidate(aff, matrix, layer, shape, rng) -> GraspRectangle | None:
    """One classic labelling mistake on a section, or None when it would not be one."""
    jaw = rng.uniform(15, 36)
    if isinstance(aff, Bar):
        axis = _unit(aff.axis)
        across = _perp(axis)
        t = rng.uniform(-aff.length / 2, aff.length / 2)
        on = np.array(aff.centre) + axis * t
        kinds = ["off", "diag"] + (["axis"] if aff.length > 1.6 * aff.width + 20 else []) \
            + (["narrow"] if aff.width >= 12 else [])
        if not aff.graspable and rng.uniform() < 0.2:  # labellers rarely bother with these
            kinds = ["wide"]
        kind = str(rng.choice(kinds))
        if kind == "wide":
            opening, jaw = aff.width + rng.uniform(10, 25), rng.uniform(24, 40)
            if not MAX_OPENING < opening <= 130:
                return None
            rect = _to_image_grasp(matrix, on, across, opening, jaw).to_rectangle()
            return rect if _in_image(rect) else None
        if kind == "off":
            side = rng.choice([-1, 1])
            opening = rng.uniform(20, 50)
            centre = on + across * side * (aff.width / 2 + opening * 0.2 + rng.uniform(3, 15))
            rect = _to_image_grasp(matrix, centre, _turn(across, rng.normal(0, 30)), opening, jaw).to_rectangle()
            ok = layer.height_at([rect.center])[0] < 0.25 * shape.max_height
            return rect if ok and _in_image(rect) else None
        if kind == "axis":
            opening = min(rng.uniform(0.8, 1.4) * (aff.width + 15), aff.length * 0.8, 90)
            jaw = max(jaw, 0.35 * opening)  # labellers draw these about as square as the positives
            direction = _turn(axis, rng.normal(0, 6))
        elif kind == "diag":
            opening = aff.width + rng.uniform(6, 20)
            direction = _turn(across, rng.choice([-1, 1]) * rng.uniform(35, 60))
        else:  # narrow
            opening = rng.uniform(0.3, 0.7) * aff.width
            direction = _turn(across, rng.normal(0, 5))
        rect = _to_image_grasp(matrix, on, direction, opening, jaw).to_rectangle()
        if layer.height_at([rect.center])[0] < 0.004:
            return None
        return rect if _in_image(rect) and not _grasp_is_feasible(rect, layer) else None
    if isinstance(aff, (Disc, Wall)):
        r = aff.diameter / 2 if isinstance(aff, Disc) else aff.r_out
        kind = str(rng.choice(["off", "narrow"] + (["tangent", "hole"] if isinstance(aff, Wall) else [])))
        radial = _turn((1, 0), rng.uniform(0, 360))
        if kind == "off":
            opening = rng.uniform(20, 50)
            centre = np.array(aff.centre) + radial * (r + opening * 0.2 + rng.uniform(3, 15))
            rect = _to_image_grasp(matrix, centre, _turn(radial, rng.normal(0, 40)), opening, jaw).to_rectangle()
            ok = layer.height_at([rect.center])[0] < 0.25 * shape.max_height
            return rect if ok and _in_image(rect) else None
        if kind == "hole":  # in the middle of a ring: nothing to grasp
            opening = rng.uniform(0.4, 0.8) * 2 * aff.r_in
            jaw = min(jaw, aff.r_in)
            rect = _to_image_grasp(matrix, aff.centre, radial, opening, jaw).to_rectangle()
            return rect if layer.height_at([rect.center])[0] < 0.25 * shape.max_height else None
        if kind == "tangent":  # along the wall: both jaws on the rim
            centre = np.array(aff.centre) + radial * (aff.r_in + aff.r_out) / 2
            opening = aff.r_out - aff.r_in + rng.uniform(8, 16)
            direction = _perp(radial)
        else:  # narrow: an opening smaller than the diameter / wall
            if isinstance(aff, Disc):
                centre, opening = np.array(aff.centre), rng.uniform(0.35, 0.7) * aff.diameter
            else:
                centre = np.array(aff.centre) + radial * (aff.r_in + aff.r_out) / 2
                opening = rng.uniform(0.3, 0.6) * (aff.r_out - aff.r_in)
            direction = radial
            jaw = min(jaw, 0.8 * r)
        rect = _to_image_grasp(matrix, centre, direction, opening, jaw).to_rectangle()
        if layer.height_at([rect.center])[0] < 0.004:
            return None
        return rect if _in_image(rect) and not _grasp_is_feasible(rect, layer) else None
    raise TypeError(aff)


def _label_negatives(shape, matrix, layer, rng) -> list[GraspRectangle]:
    want = int(rng.choice(5, p=[0.05, 0.1, 0.12, 0.6, 0.13]))
    out = []
    for _ in range(30 * want):
        if len(out) >= want:
            break
        aff = shape.affordances[int(rng.integers(len(shape.affordances)))]
        rect = _negative_candidate(aff, matrix, layer, shape, rng)
        if rect is not None:
            out.append(rect)
    return out


# --- one scene --------------------------------------------------------------------------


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


def _pose(shape, rng, mirror):
    theta = rng.uniform(0, 360)
    centre = np.array([rng.uniform(210, 400), rng.uniform(190, 330)])
    matrix = cv2.getRotationMatrix2D((0.0, 0.0), theta, 1.0)
    if mirror:
        matrix[:, 1] *= -1
    matrix[:, 2] = centre
    return matrix


def _fits(shape, matrix, parallax) -> bool:
    pts = _transform(matrix, np.concatenate([p.polygon for p in shape.parts]))
    bottom = pts[:, 1].max() + parallax * shape.max_height / METRES_PER_PIXEL
    return bool(pts[:, 0].min() > 40 and pts[:, 0].max() < 525 and pts[:, 1].min() > 138 and bottom < 466)


def _placed_object(index: int, seed: int):
    """Image ``index``'s object, posed and rendered, and its positive labels: ``(spec, shape, matrix, layer,
    positives, rng)``, ``rng`` left where the rest of the scene continues drawing from it."""
    j, _ = object_of_image(index, seed)
    spec = _make_object(seed, j)
    rng = _rng(seed, _IMAGE_STREAM, index)
    shape = _build_shape(spec, rng)
    mirror = spec["family"] == "angled" and rng.uniform() < 0.5
    parallax = rng.uniform(0.3, 0.45)
    for _attempt in range(100):
        matrix = _pose(shape, rng, mirror)
        if not _fits(shape, matrix, parallax):
            continue
        layer = _render_object(shape, matrix, rng, spec["tex_seed"], parallax)
        positives = _label_positives(shape, matrix, layer, rng)
        if len(positives) >= 2:
            return spec, shape, matrix, layer, positives, rng
    raise RuntimeError(f"could not place object {spec['name']} with 2 feasible grasps")  # pragma: no cover


def render_scene(index: int, seed: int = 0) -> Scene:
    """Render image ``index`` of the set ``seed``: a function of ``(seed, index)`` only."""
    spec, shape, matrix, layer, positives, rng = _placed_object(index, seed)
    negatives = _label_negatives(shape, matrix, layer, rng)

    rig_image, depth, table = _rig(seed, index // SESSION_LENGTH)
    gain = (1 + rng.normal(0, 0.005, 3)) * rng.uniform(0.97, 1.03)  # exposure and white balance
    background = rig_image * gain.astype(np.float32)
    # light from above, a little to one side; soft shadows fall away from it
    azimuth, elevation = math.radians(rng.uniform(200, 300)), math.radians(rng.uniform(50, 70))
    light = np.array([math.cos(azimuth) * math.cos(elevation), math.sin(azimuth) * math.cos(elevation),
                      math.sin(elevation)])
    x0, y0 = layer.x0, layer.y0
    hh, ww = layer.alpha.shape
    crop = background[y0:y0 + hh, x0:x0 + ww]
    lift = shape.max_height / METRES_PER_PIXEL
    offset = -light[:2] / light[2] * min(lift, 60) * rng.uniform(0.15, 0.3)
    shifted = cv2.warpAffine(layer.alpha, np.float32([[1, 0, offset[0]], [0, 1, offset[1]]]), (ww, hh))
    shadow = 0.35 * cv2.GaussianBlur(shifted, (0, 0), rng.uniform(5, 10) + lift * 0.05) \
        + 0.25 * cv2.GaussianBlur(layer.alpha, (0, 0), 2.0)
    crop = crop * (1 - np.clip(shadow, 0, 0.6))[..., None]
    colour = _shade(layer, light) * np.float32(rng.uniform(0.95, 1.05))
    a = layer.alpha[..., None]
    background[y0:y0 + hh, x0:x0 + ww] = crop * (1 - a) + colour * a

    # camera: a little blur, 8 bits. No pixel noise: it would double the files' size (measured) and the
    # network does not need it to learn from these scenes.
    image = cv2.GaussianBlur(background, (0, 0), 0.9)
    rgb = cv2.convertScaleAbs(image, alpha=255.0)  # rounds and saturates to 0..255

    height = np.zeros((IMAGE_HEIGHT, IMAGE_WIDTH), np.float32)
    height[y0:y0 + hh, x0:x0 + ww] = layer.height
    visible = np.zeros_like(height)
    visible[y0:y0 + hh, x0:x0 + ww] = layer.visible
    depth = depth - cv2.GaussianBlur(visible, (0, 0), 0.8) + _depth_noise(seed, index // SESSION_LENGTH, rng)
    depth = _sensor_depth(depth, visible, (x0, y0, ww, hh), positives, rng)
    return Scene(rgb, depth, positives, negatives, spec["name"], height, table)


def label_ceiling(indices, seed: int = 0, resamples: int = 20) -> tuple[float, float]:
    """Bounds on the best top-1 accuracy (J > 0.25) that *any* model can expect on images ``indices``.

    The labeller marks a random sample of each object's feasible grasps (2-10 of them),
    so a perfectly placed grasp can still miss every label of an image. For each image
    the labels are drawn again ``2 * resamples`` times, and every grasp of the first
    half (with the predicted length = width / 2 that the metric gives a network's) is
    scored against the first half's label sets. The best one's score there is an upper
    estimate (chosen and scored on the same draws); its score on the second half a lower
    bound. Returns ``(lower, upper)``, each the mean over the images; ``reproduce``
    reports them for the test split (about 1 s per image at ``resamples=20``).
    """
    lower, upper = [], []
    for index in indices:
        _, shape, matrix, layer, _, _ = _placed_object(int(index), seed)
        draws = [_label_positives(shape, matrix, layer, _rng(seed, _IMAGE_STREAM, int(index), 1, k))
                 for k in range(2 * resamples)]
        pick, judge = draws[:resamples], draws[resamples:]
        grasps = [Grasp(g.x, g.y, g.angle, g.width, g.width / 2) for r in sum(pick, []) for g in [r.to_grasp()]]
        hits = [np.mean([best_iou(g, labels) > 0.25 for labels in pick]) for g in grasps]
        best = grasps[int(np.argmax(hits))]
        upper.append(max(hits))
        lower.append(np.mean([best_iou(best, labels) > 0.25 for labels in judge]))
    return float(np.mean(lower)), float(np.mean(upper))


_NOISE_PAD = 64


@functools.lru_cache(maxsize=2)
def _noise_field(seed: int, session: int) -> np.ndarray:
    """Depth sensor noise for a session, a little larger than an image (read-only): each image
    takes a window at a random offset, which is as good as fresh noise and much cheaper."""
    rng = _rng(seed, _RIG_STREAM, session, 1)
    noise = np.float32(0.0004) * rng.standard_normal((IMAGE_HEIGHT + _NOISE_PAD, IMAGE_WIDTH + _NOISE_PAD),
                                                     dtype=np.float32)
    noise.setflags(write=False)
    return noise


def _depth_noise(seed, session, rng) -> np.ndarray:
    oy, ox = (int(v) for v in rng.integers(0, _NOISE_PAD, 2))
    return _noise_field(seed, session)[oy:oy + IMAGE_HEIGHT, ox:ox + IMAGE_WIDTH]


def _sensor_depth(depth, height, box, positives, rng) -> np.ndarray:
    """Quantise the depth like a sensor and punch a few small holes (NaN or 0), some on the
    object's outline where real sensors lose depth. ``box``: the object's crop (x, y, w, h)."""
    holes = np.zeros(depth.shape, np.uint8)
    x0, y0, ww, hh = box
    crop = (height[y0:y0 + hh, x0:x0 + ww] > 0.003).astype(np.uint8)
    edges = np.argwhere(cv2.morphologyEx(crop, cv2.MORPH_GRADIENT, np.ones((3, 3), np.uint8)) > 0) + [y0, x0]
    centres = [p.center for p in positives]
    n_edge, n_any = int(rng.integers(1, 5)), int(rng.integers(1, 5))
    spots = [edges[rng.integers(len(edges))][::-1] for _ in range(n_edge)] if len(edges) else []
    spots += [np.array([rng.uniform(0, IMAGE_WIDTH), rng.uniform(0, IMAGE_HEIGHT)]) for _ in range(n_any)]
    for spot in spots:
        if any(np.hypot(*(spot - c)) < 12 for c in centres):
            continue  # keep the labelled grasp centres measurable
        axes = (int(rng.integers(1, 5)), int(rng.integers(1, 4)))
        cv2.ellipse(holes, (int(spot[0]), int(spot[1])), axes, float(rng.uniform(0, 180)), 0, 360,
                    int(rng.integers(1, 3)), -1)
    depth = (np.round(depth / _DEPTH_STEP) * _DEPTH_STEP).astype(np.float32)
    depth[holes == 1] = np.nan
    depth[holes == 2] = 0
    return depth


# --- files ------------------------------------------------------------------------------


def _encode(ext, image, params) -> bytes:
    ok, buf = cv2.imencode(ext, image, params)
    if not ok:  # pragma: no cover
        raise RuntimeError(f"OpenCV could not encode a {ext} image")
    return buf.tobytes()


def _write_scene(folder: Path, sample_id: str, scene: Scene) -> Path:
    rgb = folder / f"pcd{sample_id}r.png"
    rgb.write_bytes(_encode(".png", cv2.cvtColor(scene.rgb, cv2.COLOR_RGB2BGR), _PNG_PARAMS))
    (folder / f"pcd{sample_id}d.tiff").write_bytes(_encode(".tiff", scene.depth, _TIFF_PARAMS))
    save_cornell_rectangles(folder / f"pcd{sample_id}cpos.txt", scene.positives)
    save_cornell_rectangles(folder / f"pcd{sample_id}cneg.txt", scene.negatives)
    return rgb


def _marker(n: int, seed: int) -> dict:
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
    from tqdm.auto import tqdm

    n = checks.count(n, "--n (the number of synthetic images)")
    seed = checks.count(seed, "--seed", minimum=0, maximum=2**32 - 1)
    out = checks.output_dir(out_dir, "--out")  # before any old file is removed
    out.mkdir(parents=True, exist_ok=True)
    old = sorted(out.glob("pcd*"))
    if old:
        if read_marker(out) is None:
            raise InputError(f"'{out}' already holds Cornell-format files (e.g. '{old[0].name}') that the "
                             f"generator did not write; choose an empty folder for the synthetic set")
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
    writer = csv.writer(text, lineterminator="\n")
    writer.writerow(["id", "object"])
    writer.writerows(rows)
    (out / "objects.csv").write_bytes(text.getvalue().encode("ascii"))
    (out / MARKER_NAME).write_text(json.dumps(_marker(n, seed), sort_keys=True) + "\n")
    return paths


# --- the default data folder ------------------------------------------------------------


def ensure_dataset(path=None, n: int = DEFAULT_N, seed: int = 0, progress: bool = True) -> Path:
    """The data folder, generating the synthetic set there on first use; returns its path.

    * ``path=None`` and ``$AGN_LITE_DATA`` set: that folder is the user's own data (e.g.
      a real Cornell download) and is returned untouched; the loaders complain if it
      holds no sample.
    * Otherwise (``path`` or :func:`~agn_lite.config.default_data_dir`): a folder already generated with
      the same ``n``, ``seed`` and generator version is returned as is; a missing one is
      generated (with a progress bar) into a temporary sibling folder that is renamed
      into place at the end, so an interrupted run never leaves a half set behind. A
      synthetic set made with other settings is replaced; a non-empty folder the
      generator did not make is returned untouched.
    """
    if path is None and os.environ.get(ENV_VAR):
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
