"""How each subtype of object is built for one image: its parts and graspable sections.

One small builder per subtype (:data:`BUILDERS`), all ``(spec, rng) -> Shape``.
Everything about the object's looks comes from ``spec`` (:func:`.objects.make_object`);
``rng`` (the image's) only picks how it lies, e.g. which face of a box is on the table.
Coordinates are object-local pixels around the object's centre, its long axis along x;
parts are listed in drawing order (see :class:`.parts.Part`).
"""

from __future__ import annotations

import math

import numpy as np

from .geometry import capsule, circle, ellipse, rect, rotate, rounded_rect, turn
from .parts import Bar, Disc, Shape, Wall, cut, decal, hole, rod, slab
from .scale import MAX_OPENING, metres

_SPECKLE = ("speckle", 0.03)  # the default texture: faint speckle
_METAL = np.array([0.72, 0.73, 0.76])


def _pen_or_marker(spec, rng) -> Shape:
    """Tip, barrel and cap (a clip, a marker's label); grasped across it at points along it."""
    L, w = spec["length"], spec["width"]
    lc = spec["cap"] * L
    body, capc = spec["body"], spec["cap_colour"] if spec["cap_colour"] is not None else spec["body"] * 0.8
    marker = spec["subtype"] == "marker"
    tip = 5 if marker else 8
    tip_colour = spec["tip_colour"] if marker else np.array([0.75, 0.73, 0.7])
    nib = np.array(
        [[-L / 2 + 1, -w * 0.35], [-L / 2 - tip, -w * 0.12], [-L / 2 - tip, w * 0.12], [-L / 2 + 1, w * 0.35]]
    )
    barrel, cap = capsule(-L / 2, L / 2 - lc + 2, w), capsule(L / 2 - lc, L / 2, w + 2)
    parts = [
        rod(nib, colour=tip_colour, height=metres(w * 0.8), radius=w * 0.3, gloss=0.5),
        rod(barrel, colour=body, height=metres(w), radius=w / 2, gloss=0.45, texture=_SPECKLE),
        rod(cap, colour=capc, height=metres(w + 2), radius=w / 2 + 1, gloss=0.45, texture=_SPECKLE),
    ]
    if spec["clip"]:
        clip_colour = capc * 0.7 if marker else np.array([0.8, 0.8, 0.82])
        parts.append(decal(rounded_rect(L / 2 - lc + 3, -1.4, L / 2 - 4, 1.4, 1.2), clip_colour))
    if marker:
        parts.append(decal(rect(-L * 0.2, -w * 0.3, L * 0.15, w * 0.3), capc * 0.9 + 0.05))
    return Shape(parts, [Bar((0, 0), (1, 0), L - 14, w + 2)], metres(w + 2))


def _screwdriver(spec, rng) -> Shape:
    """Handle (with grip stripes), collar, shaft and tip; grasped across the handle or the shaft."""
    lh, wh, ls, ws = spec["handle"], spec["handle_width"], spec["shaft"], spec["shaft_width"]
    x0 = -(lh + ls) / 2
    end = x0 + lh + ls
    shaft = rect(x0 + lh - 4, -ws / 2, end, ws / 2)
    tip = np.array([[end, -ws / 2], [end + 6, -ws * 0.25], [end + 6, ws * 0.25], [end, ws / 2]])
    collar = rounded_rect(x0 + lh - 10, -wh * 0.42, x0 + lh + 2, wh * 0.42, 3)
    parts = [
        rod(shaft, colour=_METAL, height=metres(ws), radius=ws / 2, gloss=0.8, texture=("brushed", 0.08)),
        rod(tip, colour=_METAL * 0.9, height=metres(ws * 0.6), radius=ws / 3, gloss=0.8),
        rod(
            capsule(x0, x0 + lh, wh),
            colour=spec["body"],
            height=metres(wh),
            radius=wh / 2,
            gloss=0.55,
            texture=_SPECKLE,
        ),
        rod(collar, colour=spec["body"] * 0.85, height=metres(wh * 0.85), radius=wh * 0.42, gloss=0.5),
    ]
    for k in range(3):  # rubber grip stripes along the handle
        y = (k - 1) * wh * 0.28
        parts.append(decal(rounded_rect(x0 + lh * 0.15, y - 1.6, x0 + lh * 0.85, y + 1.6, 1.5), spec["stripe"]))
    sections = [Bar((x0 + lh / 2, 0), (1, 0), lh - 16, wh), Bar((x0 + lh + ls / 2 + 4, 0), (1, 0), max(ls - 20, 4), ws)]
    return Shape(parts, sections, metres(wh))


def _remote(spec, rng) -> Shape:
    """A rounded slab with rows of buttons and a red one; grasped across it."""
    L, w = spec["length"], spec["width"]
    case = rounded_rect(-L / 2, -w / 2, L / 2, w / 2, w * 0.3)
    parts = [rod(case, colour=spec["body"], height=metres(18), radius=w * 0.3, gloss=0.3, texture=_SPECKLE)]
    rows, pitch = spec["rows"], (L * 0.75) / spec["rows"]
    for r in range(rows):
        x = -L * 0.36 + r * pitch
        for c in range(3):
            y = (c - 1) * w * 0.28
            button = spec["buttons"][(r * 3 + c) % 3] if r % 2 else spec["buttons"][0]
            parts.append(decal(rounded_rect(x, y - w * 0.09, x + pitch * 0.6, y + w * 0.09, 2), button))
    parts.append(decal(circle(w * 0.14, L * 0.42, 0), np.array([0.7, 0.1, 0.1])))
    return Shape(parts, [Bar((0, 0), (1, 0), L - 20, w)], metres(18))


def _box(spec, rng) -> Shape:
    """A printed box on one of its faces; across the short side, and across the long one if it fits."""
    a, b, c = spec["dims"]
    # which face is on the table (drawn here: the image's pose); long boxes never stand on end
    face = int(rng.choice(3, p=[0.6, 0.28, 0.12] if c <= 130 else [0.68, 0.32, 0.0]))
    short, long_, height = [(b, c, a), (a, c, b), (a, b, c)][face]
    top = rect(-long_ / 2, -short / 2, long_ / 2, short / 2)
    parts = [slab(top, colour=spec["base"], height=metres(height), radius=2.5, gloss=0.3, texture=("speckle", 0.02))]
    for kind, u0, v0, u1, v1, col in spec["designs"][face]:
        u0, u1 = np.clip([u0, u1], -0.47, 0.47) * long_
        v0, v1 = np.clip([v0, v1], -0.47, 0.47) * short
        if kind == "rect":
            parts.append(decal(rect(u0, v0, u1, v1), col))
        else:
            parts.append(decal(ellipse((u1 - u0) / 2, (v1 - v0) / 2, (u0 + u1) / 2, (v0 + v1) / 2), col))
    across_long = Bar((0, 0), (0, 1), short - 16, long_, graspable=long_ + 12 <= MAX_OPENING)
    return Shape(parts, [Bar((0, 0), (1, 0), long_ - 16, short), across_long], metres(height))


def _can(spec, rng) -> Shape:
    """A can seen from above: rim, lid, ring pull (a printed rim ring); across the diameter."""
    d, h, col = spec["diameter"], spec["height"], spec["colour"]
    r = d / 2
    parts = [
        slab(circle(r), colour=col * 1.05, height=h, radius=2.5, gloss=0.7, texture=("rings", 3.0, 0.04)),
        slab(circle(r - 3.5), colour=col * 0.85, height=h - 0.004, radius=1.5, gloss=0.6, texture=("brushed", 0.05)),
        decal(ellipse(r * 0.22, r * 0.12, r * 0.35, 0), np.array([0.15, 0.15, 0.17])),
        decal(rounded_rect(-r * 0.2, -r * 0.12, r * 0.3, r * 0.12, r * 0.1), col * 1.1),
    ]
    if spec["ring"] is not None:  # a printed ring on the rim, as on many cans
        parts.insert(1, decal(circle(r - 1.2), spec["ring"]))
    return Shape(parts, [Disc((0, 0), d)], h)


def _jar(spec, rng) -> Shape:
    """A jar seen from above: a ridged lid with a label; across the diameter."""
    d, col = spec["diameter"], spec["colour"]
    r = d / 2
    parts = [slab(circle(r), colour=col, height=spec["height"], radius=3.0, gloss=0.35, texture=("speckle", 0.025))]
    for k in range(int(r * 1.2)):  # ridges on the rim
        a = 2 * np.pi * k / int(r * 1.2)
        p = np.array([[r - 3.2, -0.7], [r - 0.3, -0.7], [r - 0.3, 0.7], [r - 3.2, 0.7]])
        parts.append(decal(rotate(p, math.degrees(a)), col * 0.7))
    parts.append(decal(circle(r * 0.62), spec["label"]))
    parts.append(decal(rect(-r * 0.4, -r * 0.08, r * 0.4, r * 0.08), col * 0.6))
    return Shape(parts, [Disc((0, 0), d)], spec["height"])


def _ball(spec, rng) -> Shape:
    """A ball with a seam; across the diameter."""
    d = spec["diameter"]
    seam = ellipse(d * 0.52, d * 0.22, 0, d * 0.12, n=64)
    seam = np.concatenate([seam, ellipse(d * 0.52, d * 0.16, 0, d * 0.12, n=64)[::-1]])  # a crescent
    ball = rod(
        circle(d / 2), colour=spec["colour"], height=metres(d), radius=d / 2, gloss=0.25, texture=("speckle", 0.05)
    )
    return Shape([ball, decal(seam, spec["seam"])], [Disc((0, 0), d)], metres(d))


def _tape(spec, rng) -> Shape:
    """A tape roll: across its wall (one jaw in the hole), and across the roll when it fits the gripper."""
    ro, t, h = spec["r_out"], spec["wall"], spec["height"]
    ri = ro - t
    roll = slab(circle(ro), colour=spec["colour"], height=h, radius=2.0, gloss=0.4, texture=("rings", 2.2, 0.05))
    parts = [roll, decal(circle(ri + 3), spec["core"]), cut(circle(ri))]
    sections = [Wall((0, 0), ri, ro)]
    if 2 * ro + 10 <= MAX_OPENING:
        sections.append(Disc((0, 0), 2 * ro))
    return Shape(parts, sections, h)


def _mug(spec, rng) -> Shape:
    """A mug seen from above, its handle along +x: across the rim wall, or across the handle's bar."""
    ro, t, h = spec["r_out"], spec["wall"], spec["height"]
    hl, hw, bar = spec["handle_len"], spec["handle_w"], spec["bar"]
    col = spec["colour"]
    parts = [
        rod(rounded_rect(ro - 8, -hw / 2, ro + hl, hw / 2, bar), colour=col, height=h * 0.8, radius=bar / 2, gloss=0.5),
        cut(rounded_rect(ro - 2, -hw / 2 + bar, ro + hl - bar, hw / 2 - bar, bar * 0.4), skirt=False),
        slab(circle(ro), colour=col, height=h, radius=2.0, gloss=0.5),
        hole(circle(ro - t), colour=col * 0.6, height=0.012),
    ]
    sections = [Wall((0, 0), ro - t, ro), Bar((ro + hl - bar / 2, 0), (0, 1), max(hw - 2 * bar - 6, 2), bar)]
    return Shape(parts, sections, h)


def _allen_key(spec, rng) -> Shape:
    """Two round arms at a right angle; across each arm."""
    w, a1, a2 = spec["width"], spec["arm1"], spec["arm2"]
    cx, cy = a1 * 0.35, a2 * 0.3
    long_arm = capsule(-cx, a1 - cx, w, -cy)
    short_arm = capsule(-cy, a2 - cy, w) @ np.array([[0, 1], [1, 0]]) + [-cx, 0]  # x and y swapped: along y
    parts = [
        rod(arm, colour=spec["colour"], height=metres(w), radius=w / 2, gloss=0.7, texture=("brushed", 0.05))
        for arm in (long_arm, short_arm)
    ]
    sections = [Bar((a1 / 2 - cx, -cy), (1, 0), a1 - 8, w), Bar((-cx, a2 / 2 - cy), (0, 1), a2 - 8, w)]
    return Shape(parts, sections, metres(w))


def _bracket(spec, rng) -> Shape:
    """Two flat arms at about a right angle (wood or metal, maybe a ruler's ticks); across each arm."""
    w, a1, a2, ang = spec["width"], spec["arm1"], spec["arm2"], spec["angle"]
    col = spec["colour"]
    texture = ("grain", 5.0, 0.06) if col[0] > col[2] * 1.4 else ("brushed", 0.05)  # reddish: wood
    d2 = turn((1, 0), ang)  # the second arm's direction
    shift = -np.array([a1 * 0.3, a2 * 0.25])
    arms = (rect(-w / 2, -w / 2, a1, w / 2), rotate(rect(-w / 2, -w / 2, a2, w / 2), ang))
    parts = [
        slab(arm + shift, colour=col, height=metres(w * 0.5), radius=2.0, gloss=0.4, texture=texture) for arm in arms
    ]
    if spec["ticks"]:
        for k in range(int(a1 / 8)):
            x = w / 2 + k * 8
            parts.append(decal(rect(x, -w / 2, x + 1.0, -w / 2 + (6 if k % 5 else 10)) + shift, col * 0.3))
    sections = [
        Bar(tuple(np.array([a1 / 2, 0]) + shift), (1, 0), a1 - 8, w),
        Bar(tuple(d2 * a2 / 2 + shift), tuple(d2), a2 - 8, w),
    ]
    return Shape(parts, sections, metres(w * 0.5))


def _hammer(spec, rng) -> Shape:
    """A handle and a head across its end; across the handle, or across the head on either side of it."""
    lh, wh, hl, hw = spec["handle"], spec["handle_width"], spec["head"], spec["head_width"]
    x0 = -lh * 0.45
    xh = x0 + lh  # head centre
    outline = [
        (-0.5, -0.42),
        (-0.35, -0.5),
        (0.35, -0.5),
        (0.5, -0.42),
        (0.5, 0.2),
        (0.15, 0.5),
        (-0.15, 0.5),
        (-0.5, 0.2),
    ]
    head = np.array([[xh + hw * u, hl * v] for u, v in outline])
    hcol = spec["handle_colour"]
    texture = ("grain", 6.0, 0.08) if hcol[0] > hcol[2] * 1.4 and hcol[0] > 0.3 else _SPECKLE  # wood
    parts = [
        rod(capsule(x0, xh, wh), colour=hcol, height=metres(wh), radius=wh / 2, gloss=0.3, texture=texture),
        slab(head, colour=spec["head_colour"], height=metres(hw), radius=3.0, gloss=0.7, texture=("brushed", 0.06)),
    ]
    arm = hl / 2 - wh / 2  # the head beside the handle, on each side
    sections = [
        Bar(((x0 + xh - hw / 2) / 2, 0), (1, 0), lh - hw / 2 - 16, wh),
        Bar((xh, -(wh / 2 + arm / 2)), (0, 1), arm - 6, hw),
        Bar((xh, wh / 2 + arm / 2), (0, 1), arm - 6, hw),
    ]
    return Shape(parts, sections, metres(hw))


def _spatula(spec, rng) -> Shape:
    """A handle and a slotted blade; across the handle, and across the blade when it fits the gripper."""
    lh, wh, lb, wb = spec["handle"], spec["handle_width"], spec["blade"], spec["blade_width"]
    x0 = -(lh + lb) / 2
    handle, blade = capsule(x0, x0 + lh + 6, wh), rounded_rect(x0 + lh, -wb / 2, x0 + lh + lb, wb / 2, 8)
    parts = [
        rod(handle, colour=spec["handle_colour"], height=metres(wh), radius=wh / 2, gloss=0.35, texture=_SPECKLE),
        slab(blade, colour=spec["blade_colour"], height=metres(5), radius=1.5, gloss=0.4, texture=_SPECKLE),
    ]
    for k in range(3):  # slots in the blade
        y = (k - 1) * wb * 0.25
        parts.append(cut(rounded_rect(x0 + lh + lb * 0.2, y - 2, x0 + lh + lb * 0.8, y + 2, 2)))
    across_blade = Bar((x0 + lh + lb / 2, 0), (1, 0), lb - 20, wb, graspable=wb + 12 <= MAX_OPENING)
    return Shape(parts, [Bar((x0 + lh / 2, 0), (1, 0), lh - 14, wh), across_blade], metres(wh))


#: subtype -> its builder (the subtypes of :data:`.objects.SUBTYPES`).
BUILDERS = {
    "pen": _pen_or_marker,
    "marker": _pen_or_marker,
    "screwdriver": _screwdriver,
    "remote": _remote,
    "box": _box,
    "can": _can,
    "jar": _jar,
    "ball": _ball,
    "tape": _tape,
    "mug": _mug,
    "allen-key": _allen_key,
    "bracket": _bracket,
    "hammer": _hammer,
    "spatula": _spatula,
}


def build_shape(spec: dict, rng) -> Shape:
    """The parts and graspable sections of object ``spec`` as it lies in one image (``rng``: the image's)."""
    return BUILDERS[spec["subtype"]](spec, rng)
