"""What an object is made of: drawable parts, and the sections a gripper can close across.

A :class:`Shape` is one object as it lies in one image: its :class:`Part` polygons
(drawn in order) and its graspable sections (:class:`Bar`, :class:`Disc`,
:class:`Wall`), from which the labeller samples grasps. Everything is in object-local
pixel coordinates (x right, y down); heights are in metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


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
        """Whether the camera sees this part's side (see ``skirt``)."""
        if self.skirt is not None:
            return self.skirt
        return self.kind == "solid" and self.profile == "flat" and self.height >= 0.012


def rod(polygon, colour, height, radius, gloss, texture=()) -> Part:
    """A solid with a ``round`` profile: a lying cylinder of half-width ``radius`` px, ``height`` m tall."""
    return Part(polygon, colour=colour, height=height, profile="round", radius=radius, gloss=gloss, texture=texture)


def slab(polygon, colour, height, radius, gloss, texture=()) -> Part:
    """A solid with a ``flat`` top ``height`` m high and a bevel of ``radius`` px."""
    return Part(polygon, colour=colour, height=height, profile="flat", radius=radius, gloss=gloss, texture=texture)


def hole(polygon, colour, height) -> Part:
    """An opening in the solid before it, with a floor of ``colour`` at ``height`` m."""
    return Part(polygon, kind="hole", colour=colour, height=height)


def decal(polygon, colour) -> Part:
    """Print on the object: colour only, no height."""
    return Part(polygon, kind="decal", colour=colour)


def cut(polygon, skirt=None) -> Part:
    """A hole right through the solid before it (``skirt=False``: without an inner wall)."""
    return Part(polygon, kind="cut", skirt=skirt)


@dataclass
class Bar:
    """A straight graspable section: centre, unit axis, usable length, width across."""

    centre: tuple
    axis: tuple
    length: float
    width: float
    graspable: bool = True  # False: only for "too wide for the gripper" negatives

    @property
    def span(self) -> float:
        """How much room it gives the labeller's grasps (px): its length."""
        return self.length


@dataclass
class Disc:
    """A round section grasped across its diameter."""

    centre: tuple
    diameter: float
    graspable = True  # (a class constant, not a field: every disc is)

    @property
    def span(self) -> float:
        """How much room it gives the labeller's grasps (px): half its circumference."""
        return math.pi * self.diameter / 2


@dataclass
class Wall:
    """A ring wall (tape roll, mug rim) grasped radially, one jaw in the hole."""

    centre: tuple
    r_in: float
    r_out: float
    graspable = True  # (a class constant, not a field: every wall is)

    @property
    def span(self) -> float:
        """How much room it gives the labeller's grasps (px): a quarter of its outer circumference."""
        return math.pi * self.r_out / 2


@dataclass
class Shape:
    """One object as it lies in one image: its parts, graspable sections and top height (m)."""

    parts: list
    affordances: list
    max_height: float
