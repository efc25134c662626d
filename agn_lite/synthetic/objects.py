"""The objects: each one's fixed identity (family, subtype, sizes, colours, decoration).

An object is generated once, from its own random stream, and keeps its identity in every
image that shows it; how it lies in one image is :mod:`.shapes`'s business. Object
families (see the package docstring) and their subtypes are a table; each subtype has a
small builder that draws its sizes (px, heights in m) and colours.
"""

from __future__ import annotations

from .colours import colour
from .streams import OBJECT_STREAM, stream


def _pen(rng) -> dict:
    """A pen: length and width (px), the cap's share of the length, colours, a clip or not."""
    u = rng.uniform
    return {
        "length": u(100, 170),
        "width": u(8, 13),
        "cap": u(0.22, 0.35),  # share of the length
        "body": colour(rng),
        "cap_colour": colour(rng) if u() < 0.6 else None,  # None: a darker body colour
        "clip": u() < 0.7,
    }


def _marker(rng) -> dict:
    """A marker: thicker and shorter than a pen, a coloured cap and a dark tip."""
    u = rng.uniform
    return {
        "length": u(95, 145),
        "width": u(14, 22),
        "cap": u(0.25, 0.4),
        "body": colour(rng, "white") if u() < 0.5 else colour(rng),
        "cap_colour": colour(rng, "plastic"),
        "clip": u() < 0.3,
        "tip_colour": colour(rng, "dark"),
    }


def _screwdriver(rng) -> dict:
    """A screwdriver: handle and shaft lengths and widths (px), the handle's colour and stripes."""
    u = rng.uniform
    return {
        "handle": u(55, 90),
        "handle_width": u(18, 28),
        "shaft": u(45, 100),
        "shaft_width": u(4, 7),
        "body": colour(rng, "plastic"),
        "stripe": colour(rng, "dark", "plastic"),
    }


def _remote(rng) -> dict:
    """A remote control: length and width (px), a dark or metal case, buttons in rows."""
    u = rng.uniform
    return {
        "length": u(120, 190),
        "width": u(34, 50),
        "body": colour(rng, "dark", "dark", "metal"),
        "buttons": [colour(rng) for _ in range(3)],
        "rows": int(rng.integers(4, 9)),
    }


def _box(rng) -> dict:
    """A printed box: its three edges (px), a base colour, and a design for each pair of faces."""
    u = rng.uniform
    a = u(22, 55)  # the three edges, shortest first
    b = u(max(a, 35), 85)
    c = u(max(b + 15, 80), 200)
    base = colour(rng, "plastic", "plastic", "white", "cardboard", "pastel")
    return {"dims": (a, b, c), "base": base, "designs": [_box_design(rng) for _ in range(3)]}


def _box_design(rng) -> list:
    """The print on one face of a box, in face coordinates u, v in [-0.5, 0.5]."""
    items = []
    if rng.uniform() < 0.8:  # a broad colour band
        v0 = rng.uniform(-0.5, 0.2)
        items.append(("rect", -0.5, v0, 0.5, v0 + rng.uniform(0.15, 0.5), colour(rng)))
    for _ in range(int(rng.integers(1, 4))):  # picture / logo blocks
        u0, v0 = rng.uniform(-0.45, 0.2), rng.uniform(-0.45, 0.2)
        shape = "ellipse" if rng.uniform() < 0.35 else "rect"
        items.append((shape, u0, v0, u0 + rng.uniform(0.1, 0.35), v0 + rng.uniform(0.1, 0.3), colour(rng)))
    text = colour(rng, "dark", "white", "plastic")
    for _ in range(int(rng.integers(2, 9))):  # lines of text
        u0, v0 = rng.uniform(-0.45, 0.25), rng.uniform(-0.45, 0.4)
        items.append(("rect", u0, v0, u0 + rng.uniform(0.1, 0.4), v0 + rng.uniform(0.025, 0.06), text))
    return items


def _can(rng) -> dict:
    """A can seen from above: diameter (px), height (m), metal, maybe a printed rim ring."""
    u = rng.uniform
    return {
        "diameter": u(40, 72),
        "height": u(0.08, 0.14),
        "colour": colour(rng, "metal"),
        "ring": colour(rng, "plastic") if u() < 0.5 else None,
    }


def _jar(rng) -> dict:
    """A jar seen from above: diameter (px), height (m), the lid's colour and its label's."""
    u = rng.uniform
    return {
        "diameter": u(45, 85),
        "height": u(0.05, 0.13),
        "colour": colour(rng),
        "label": colour(rng, "white", "plastic"),
    }


def _ball(rng) -> dict:
    """A ball: diameter (px), colour, seam colour."""
    return {"diameter": rng.uniform(34, 68), "colour": colour(rng, "plastic", "pastel"), "seam": colour(rng, "white")}


def _tape(rng) -> dict:
    """A tape roll: outer radius and wall (px), height (m), colours of the tape and its core."""
    u = rng.uniform
    t = u(8, 18)
    return {
        "r_out": u(t + 20, 48),
        "wall": t,
        "height": u(0.02, 0.05),
        "colour": colour(rng, "cardboard", "metal", "pastel", "plastic"),
        "core": colour(rng, "cardboard"),
    }


def _mug(rng) -> dict:
    """A mug: outer radius and wall (px), height (m), colour, the handle's length, width and bar (px)."""
    u = rng.uniform
    return {
        "r_out": u(28, 42),
        "wall": u(4, 7),
        "height": u(0.08, 0.11),
        "colour": colour(rng),
        "handle_len": u(20, 30),
        "handle_w": u(30, 42),
        "bar": u(6, 9),
    }


def _allen_key(rng) -> dict:
    """An Allen key: bar width and both arms' lengths (px), dark or metal."""
    u = rng.uniform
    return {"width": u(6, 11), "arm1": u(70, 130), "arm2": u(28, 50), "colour": colour(rng, "dark", "metal")}


def _bracket(rng) -> dict:
    """A flat bracket: width and arms (px), the angle between them, material, a ruler's ticks or not."""
    u = rng.uniform
    return {
        "width": u(14, 26),
        "arm1": u(80, 160),
        "arm2": u(50, 110),
        "angle": u(86, 94),  # between the arms, degrees
        "colour": colour(rng, "metal", "plastic", "wood"),
        "ticks": u() < 0.5,  # a ruler's scale
    }


def _hammer(rng) -> dict:
    """A hammer: handle and head lengths and widths (px), their colours."""
    u = rng.uniform
    return {
        "handle": u(110, 175),
        "handle_width": u(14, 22),
        "head": u(60, 100),
        "head_width": u(18, 28),
        "handle_colour": colour(rng, "wood", "dark", "plastic"),
        "head_colour": colour(rng, "metal", "dark"),
    }


def _spatula(rng) -> dict:
    """A spatula: handle and blade lengths and widths (px), their colours."""
    u = rng.uniform
    return {
        "handle": u(80, 130),
        "handle_width": u(10, 16),
        "blade": u(50, 80),
        "blade_width": u(40, 72),
        "handle_colour": colour(rng, "dark", "wood", "plastic"),
        "blade_colour": colour(rng, "plastic", "metal", "dark"),
    }


#: family -> (its share of the objects, {subtype: its builder}, the subtypes' shares or None: all alike).
#: The order of everything here is part of the random streams: reordering changes the set.
_FAMILY_TABLE = {
    "long": (
        0.28,
        {"pen": _pen, "marker": _marker, "screwdriver": _screwdriver, "remote": _remote},
        [0.3, 0.25, 0.25, 0.2],
    ),
    "box": (0.2, {"box": _box}, None),
    "round": (0.16, {"can": _can, "jar": _jar, "ball": _ball}, None),
    "ring": (0.16, {"tape": _tape, "mug": _mug}, None),
    "angled": (0.2, {"allen-key": _allen_key, "bracket": _bracket, "hammer": _hammer, "spatula": _spatula}, None),
}
#: The object families (see the package docstring); object ids are ``<subtype>-<number>``.
FAMILIES = tuple(_FAMILY_TABLE)
#: family -> its subtypes, in table order.
SUBTYPES = {family: tuple(builders) for family, (_, builders, _) in _FAMILY_TABLE.items()}


def make_object(seed: int, j: int) -> dict:
    """The fixed identity of object j: family, subtype, name, sizes, colours, decoration."""
    rng = stream(seed, OBJECT_STREAM, j, 1)
    family = str(rng.choice(FAMILIES, p=[share for share, _, _ in _FAMILY_TABLE.values()]))
    tex_seed = int(rng.integers(2**31))
    _, builders, shares = _FAMILY_TABLE[family]
    subtypes = SUBTYPES[family]
    # a family of one subtype draws no choice
    subtype = subtypes[0] if len(subtypes) == 1 else str(rng.choice(subtypes, p=shares))
    spec = {"family": family, "subtype": subtype, "tex_seed": tex_seed, "name": f"{subtype}-{j:03d}"}
    spec.update(builders[subtype](rng))
    return spec
