"""The labeller: every feasible grasp as a positive, and the classic mistakes as negatives.

A positive closes the gripper across a graspable section narrower than the maximum
opening (:data:`.scale.MAX_OPENING` px), centred on it, with the opening
:data:`MARGIN` px wider than the part, so both jaws land on free space; this is checked
against the rendered height map (:func:`grasp_is_feasible`). Positives are dense and
deterministic (Jacquard labels every feasible grasp too): along each bar every
:data:`BAR_STEP` px, across each disc and around each wall at fixed angles. Negatives (0-4 per image) are the
classic mistakes: jaws closing along the long axis or diagonally onto the object, an
opening narrower than the part, a rectangle off the object, an opening too wide for the
gripper.
"""

from __future__ import annotations

import math

import numpy as np

from ..grasp import Grasp, GraspRectangle
from .geometry import perp, transform, turn, unit
from .parts import Bar, Disc, Wall
from .render import ObjectLayer
from .scale import IMAGE_HEIGHT, IMAGE_WIDTH, MAX_OPENING


def _image_grasp(matrix, centre, direction, opening, jaw) -> Grasp:
    """A grasp given in object-local coordinates (centre, opening direction), placed in the image."""
    c = transform(matrix, [centre])[0]
    d = matrix[:, :2] @ np.asarray(direction, float)
    return Grasp(float(c[0]), float(c[1]), math.atan2(-d[1], d[0]), float(opening), float(jaw))


def _rectangle(matrix, centre, direction, opening, jaw) -> GraspRectangle:
    """:func:`_image_grasp` as its rectangle."""
    return _image_grasp(matrix, centre, direction, opening, jaw).to_rectangle()


def _in_image(rect: GraspRectangle, margin=1.0) -> bool:
    """Whether all four corners lie at least ``margin`` px inside the image."""
    x, y = rect.corners[:, 0], rect.corners[:, 1]
    inside_x = (x >= margin).all() and (x <= IMAGE_WIDTH - 1 - margin).all()
    return bool(inside_x and (y >= margin).all() and (y <= IMAGE_HEIGHT - 1 - margin).all())


_JAW_T = np.repeat(np.linspace(0, 1, 7), 3)[:, None]
_JAW_OFF = np.tile([0.0, 3.0, 6.0], 7)[:, None]


def _jaw_points(rect: GraspRectangle) -> np.ndarray:
    """Points covering both jaws: the rectangle's two short edges and up to 6 px beyond."""
    p0, p1, p2, p3 = rect.corners
    opening = (p1 - p0) / max(np.linalg.norm(p1 - p0), 1e-9)
    right = p1 + (p2 - p1) * _JAW_T + opening * _JAW_OFF
    left = p0 + (p3 - p0) * _JAW_T - opening * _JAW_OFF
    return np.concatenate([right, left])


def grasp_is_feasible(rect: GraspRectangle, layer: ObjectLayer) -> bool:
    """A labeller's physics: centre on the object, both jaws on free space (below half its height)."""
    centre = rect.center
    h_centre = float(layer.height_at([centre])[0])
    if h_centre < 0.004 or rect.width > MAX_OPENING:
        return False
    return bool((layer.height_at(_jaw_points(rect)) < 0.5 * h_centre).all())


# --- positives: every feasible grasp across each section, at fixed spacing -----------------
# The labels are a function of the object's geometry alone (no random sample), dense
# enough that a grasp placed anywhere across a section matches one of them: a network
# can learn them, and a perfect one scores 100% (``evaluate.label_ceiling`` measures it).
#: Spacing (px) of the grasps along a bar, and the jaw size (px) of every positive.
BAR_STEP, JAW = 10.0, 20.0
#: Angular spacing (degrees) of the grasps across a disc (all through its centre) and around a wall.
DISC_STEP, WALL_STEP = 15, 20
#: How much wider than the part the gripper opens (px), so that both jaws land on free space.
MARGIN = 14.0


def _bar_positives(bar: Bar, matrix) -> list[Grasp]:
    """Across the bar, every ``BAR_STEP`` px along it."""
    axis = unit(bar.axis)
    reach = max(bar.length / 2 - 0.3 * JAW, 0)
    count = int(2 * reach // BAR_STEP) + 1
    offsets = (np.arange(count) - (count - 1) / 2) * BAR_STEP
    opening = min(bar.width + MARGIN, MAX_OPENING)
    return [_image_grasp(matrix, np.array(bar.centre) + axis * t, perp(axis), opening, JAW) for t in offsets]


def _disc_positives(disc: Disc, matrix) -> list[Grasp]:
    """Across the diameter, every ``DISC_STEP`` degrees (a half turn: theta and theta + 180 are one grasp)."""
    opening = min(disc.diameter + MARGIN, MAX_OPENING)
    jaw = min(JAW, 0.75 * disc.diameter)
    return [_image_grasp(matrix, disc.centre, turn((1, 0), phi), opening, jaw) for phi in range(0, 180, DISC_STEP)]


def _wall_positives(wall: Wall, matrix) -> list[Grasp]:
    """Across the wall, radially (one jaw in the hole), every ``WALL_STEP`` degrees around it."""
    middle = (wall.r_in + wall.r_out) / 2
    opening = wall.r_out - wall.r_in + MARGIN
    jaw = min(JAW, 0.9 * wall.r_in)
    grasps = []
    for phi in range(0, 360, WALL_STEP):
        radial = turn((1, 0), phi)
        grasps.append(_image_grasp(matrix, np.array(wall.centre) + radial * middle, radial, opening, jaw))
    return grasps


_POSITIVES = {Bar: _bar_positives, Disc: _disc_positives, Wall: _wall_positives}


def label_positives(shape, matrix, layer) -> list[GraspRectangle]:
    """Every feasible grasp across the object's graspable sections, at fixed spacing (no randomness)."""
    candidates = [g for a in shape.affordances if a.graspable for g in _POSITIVES[type(a)](a, matrix)]
    rects = [g.to_rectangle() for g in candidates]
    return [r for r in rects if _in_image(r) and grasp_is_feasible(r, layer)]


# --- negatives: one classic mistake on a section, or None when it would not be one ------


def _mistake(rect: GraspRectangle, layer: ObjectLayer) -> GraspRectangle | None:
    """``rect`` if it is centred on the object, in the image, and would fail there."""
    if layer.height_at([rect.center])[0] < 0.004:
        return None
    return rect if _in_image(rect) and not grasp_is_feasible(rect, layer) else None


def _off_object(matrix, layer, shape, base, outward, edge, facing, spread, jaw, rng) -> GraspRectangle | None:
    """A rectangle beside the object: from ``base``, past the ``edge`` (px) along ``outward``,
    its opening turned from ``facing`` by a random angle (normal, ``spread`` degrees sd)."""
    opening = rng.uniform(20, 50)
    centre = base + outward * (edge + opening * 0.2 + rng.uniform(3, 15))
    rect = _rectangle(matrix, centre, turn(facing, rng.normal(0, spread)), opening, jaw)
    return rect if _on_free_space(rect, layer, shape) and _in_image(rect) else None


def _on_free_space(rect: GraspRectangle, layer: ObjectLayer, shape) -> bool:
    """Whether the rectangle's centre is off the object (below a quarter of its height)."""
    return bool(layer.height_at([rect.center])[0] < 0.25 * shape.max_height)


def _bar_negative(bar: Bar, matrix, layer, shape, jaw, rng) -> GraspRectangle | None:
    """Off the bar, diagonal, along its axis, too narrow, or (rarely) too wide for the gripper."""
    axis = unit(bar.axis)
    across = perp(axis)
    t = rng.uniform(-bar.length / 2, bar.length / 2)
    on = np.array(bar.centre) + axis * t
    kinds = ["off", "diag"]
    kinds += (["axis"] if bar.length > 1.6 * bar.width + 20 else []) + (["narrow"] if bar.width >= 12 else [])
    if not bar.graspable and rng.uniform() < 0.2:  # labellers rarely bother with these
        kinds = ["wide"]
    kind = str(rng.choice(kinds))
    if kind == "wide":  # too wide for the gripper
        opening, jaw = bar.width + rng.uniform(10, 25), rng.uniform(24, 40)
        if not MAX_OPENING < opening <= 130:
            return None
        rect = _rectangle(matrix, on, across, opening, jaw)
        return rect if _in_image(rect) else None
    if kind == "off":
        return _off_object(matrix, layer, shape, on, across * rng.choice([-1, 1]), bar.width / 2, across, 30, jaw, rng)
    if kind == "axis":  # jaws closing along the bar
        opening = min(rng.uniform(0.8, 1.4) * (bar.width + 15), bar.length * 0.8, 90)
        jaw = max(jaw, 0.35 * opening)  # labellers draw these about as square as the positives
        direction = turn(axis, rng.normal(0, 6))
    elif kind == "diag":
        opening = bar.width + rng.uniform(6, 20)
        direction = turn(across, rng.choice([-1, 1]) * rng.uniform(35, 60))
    else:  # narrow: an opening smaller than the part
        opening = rng.uniform(0.3, 0.7) * bar.width
        direction = turn(across, rng.normal(0, 5))
    return _mistake(_rectangle(matrix, on, direction, opening, jaw), layer)


def _round_negative(section: Disc | Wall, matrix, layer, shape, jaw, rng) -> GraspRectangle | None:
    """Off the disc or ring, too narrow; on a ring also along the wall or in the hole."""
    ring = isinstance(section, Wall)
    r = section.r_out if ring else section.diameter / 2
    kind = str(rng.choice(["off", "narrow"] + (["tangent", "hole"] if ring else [])))
    radial = turn((1, 0), rng.uniform(0, 360))
    centre = np.array(section.centre)
    if kind == "off":
        return _off_object(matrix, layer, shape, centre, radial, r, radial, 40, jaw, rng)
    if kind == "hole":  # in the middle of a ring: nothing to grasp
        opening = rng.uniform(0.4, 0.8) * 2 * section.r_in
        rect = _rectangle(matrix, section.centre, radial, opening, min(jaw, section.r_in))
        return rect if _on_free_space(rect, layer, shape) else None
    if kind == "tangent":  # along the wall: both jaws on the rim
        centre = centre + radial * (section.r_in + section.r_out) / 2
        opening = section.r_out - section.r_in + rng.uniform(8, 16)
        direction = perp(radial)
    else:  # narrow: an opening smaller than the diameter / wall
        if ring:
            centre = centre + radial * (section.r_in + section.r_out) / 2
            opening = rng.uniform(0.3, 0.6) * (section.r_out - section.r_in)
        else:
            opening = rng.uniform(0.35, 0.7) * section.diameter
        direction = radial
        jaw = min(jaw, 0.8 * r)
    return _mistake(_rectangle(matrix, centre, direction, opening, jaw), layer)


_NEGATIVE = {Bar: _bar_negative, Disc: _round_negative, Wall: _round_negative}


def label_negatives(shape, matrix, layer, rng) -> list[GraspRectangle]:
    """0-4 negatives (mostly 3), each a classic mistake on a random section."""
    want = int(rng.choice(5, p=[0.05, 0.1, 0.12, 0.6, 0.13]))
    out = []
    for _ in range(30 * want):
        if len(out) >= want:
            break
        section = shape.affordances[int(rng.integers(len(shape.affordances)))]
        jaw = rng.uniform(15, 36)
        rect = _NEGATIVE[type(section)](section, matrix, layer, shape, jaw, rng)
        if rect is not None:
            out.append(rect)
    return out
