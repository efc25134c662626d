"""Grasps and grasp rectangles: one grasp, as a centre-angle-opening or as 4 corners (notebook 01).

:class:`Grasp` is the paper's image-space grasp: centre ``(x, y)`` and opening ``width``
and jaw ``length`` in pixels, ``angle`` in radians, optional ``quality``.
:class:`GraspRectangle` is the same grasp as the 4 corners the Cornell files store.

Conventions: x right, **y down**; the edge p0 -> p1 is the gripper opening
(``|p0 p1| = width``, ``|p1 p2| = length``); ``angle = atan2(-dy, dx)`` of that edge,
counter-clockwise on screen as in GG-CNN, wrapped into [-pi/2, pi/2) because a grasp
turned by pi is the same grasp. The Cornell and Jacquard label readers live here too.
"""

from __future__ import annotations

import math
import warnings
from collections import Counter
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import shapely.geometry

from .checks import input_file
from .errors import InputError

#: Larger coordinates are corrupt labels (no camera image is a million pixels wide).
MAX_COORDINATE = 1e6


def wrap_angle(angle):
    """Wrap an angle (radians, scalar or array) into [-pi/2, pi/2): theta and theta + pi are one grasp."""
    return (np.asarray(angle, dtype=float) + np.pi / 2) % np.pi - np.pi / 2


@dataclass
class Grasp:
    """A grasp in image space; ``angle`` is wrapped into [-pi/2, pi/2) on construction.

    A network predicts no jaw size: :func:`agn_lite.maps.detect_grasps` sets
    ``length = width / 2``, as the GG-CNN evaluation does.
    """

    x: float
    y: float
    angle: float
    width: float
    length: float
    quality: float | None = None

    def __post_init__(self):
        # A NaN or a negative width fails here, where it is made, not later inside shapely.
        for name in ("x", "y", "angle", "width", "length", "quality"):
            value = getattr(self, name)
            if name == "quality" and value is None:
                continue
            try:
                value = float(value)
            except (TypeError, ValueError):
                raise InputError(f"Grasp {name}: expected a number, got {value!r}") from None
            if not math.isfinite(value):
                raise InputError(f"Grasp {name}: expected a finite number, got {value}")
            setattr(self, name, value)
        for name in ("width", "length"):
            if getattr(self, name) <= 0:
                raise InputError(f"Grasp {name}: expected a number of pixels above 0, got {getattr(self, name):g}")
        self.angle = float(wrap_angle(self.angle))

    @property
    def center(self) -> np.ndarray:
        return np.array([self.x, self.y], dtype=float)

    def to_rectangle(self) -> GraspRectangle:
        """The 4 corners, in the Cornell order (p0 -> p1 = opening)."""
        c, s = math.cos(self.angle), math.sin(self.angle)
        opening = np.array([c, -s]) * self.width / 2  # screen y points down, hence -sin
        jaw = np.array([s, c]) * self.length / 2  # the opening turned by 90 deg
        centre = self.center
        corners = [centre - opening - jaw, centre + opening - jaw, centre + opening + jaw, centre - opening + jaw]
        return GraspRectangle(np.array(corners), _in_order=True)


def _corner_problem(corners: np.ndarray, check_order: bool = True) -> str | None:
    """Why (4, 2) ``corners`` cannot be a grasp rectangle, or None. A zero area is allowed here."""
    if not np.isfinite(corners).all():
        return "non-finite corners"
    if np.abs(corners).max() > MAX_COORDINATE:
        return f"corners beyond {MAX_COORDINATE:g} px"
    if check_order:
        # In order around a convex quadrilateral exactly when the polygon fills its convex hull
        # (crossing edges or a dent leave part of the hull out); the tolerance absorbs rounding.
        polygon = shapely.geometry.Polygon(corners)
        hull = polygon.convex_hull.area
        if hull - polygon.area > 1e-9 * hull:
            return "corners out of order"
    return None


def describe_dropped(dropped: Counter) -> str:
    """``"2 with non-finite corners, 1 with zero area"`` for a Counter of drop reasons."""
    return ", ".join(f"{n} with {reason}" for reason, n in dropped.most_common())


class GraspRectangle:
    """A grasp as 4 corners: a (4, 2) float array of ``(x, y)`` pixels, p0 -> p1 the opening.

    Corners are kept as given (hand-labelled rectangles are not quite rectangular);
    ``center`` is their mean. They must be finite and go around a convex quadrilateral
    in either direction, otherwise :class:`~agn_lite.errors.InputError`.
    """

    def __init__(self, corners, _in_order: bool = False):
        # _in_order: made by a map that keeps the order (an affine transform), so only finiteness is checked.
        try:
            corners = np.asarray(corners, dtype=float)
        except (TypeError, ValueError):
            raise InputError(f"a grasp rectangle needs 4 corners of (x, y) numbers, got {corners!r}") from None
        if corners.shape != (4, 2):
            raise InputError(f"a grasp rectangle needs 4 corners of (x, y), got an array of shape {corners.shape}")
        problem = _corner_problem(corners, check_order=not _in_order)
        if problem:
            raise InputError(
                f"a grasp rectangle needs 4 finite corners in order around it; got {problem}: {corners.tolist()}"
            )
        self.corners = corners

    def __repr__(self) -> str:
        x, y = self.center
        return (
            f"GraspRectangle(center=({x:.1f}, {y:.1f}), angle={math.degrees(self.angle):.1f} deg, "
            f"width={self.width:.1f}, length={self.length:.1f})"
        )

    @property
    def center(self) -> np.ndarray:
        return self.corners.mean(axis=0)

    @property
    def angle(self) -> float:
        dx, dy = self.corners[1] - self.corners[0]
        return float(wrap_angle(math.atan2(-dy, dx)))

    @property
    def width(self) -> float:
        return float(np.linalg.norm(self.corners[1] - self.corners[0]))

    @property
    def length(self) -> float:
        return float(np.linalg.norm(self.corners[2] - self.corners[1]))

    @property
    def area(self) -> float:
        return self.polygon().area

    def to_grasp(self, quality: float | None = None) -> Grasp:
        x, y = self.center
        return Grasp(float(x), float(y), self.angle, self.width, self.length, quality)

    def polygon(self) -> shapely.geometry.Polygon:
        return shapely.geometry.Polygon(self.corners)

    def transformed(self, matrix) -> GraspRectangle:
        """This rectangle under a 2x3 affine pixel transform (as used by ``cv2.warpAffine``)."""
        return GraspRectangle(transform_points(self.corners, matrix), _in_order=True)

    def scaled_width(self, factor: float) -> GraspRectangle:
        """The same grasp with its opening scaled by ``factor`` about the centre, jaw unchanged."""
        grasp = self.to_grasp()
        return replace(grasp, width=grasp.width * factor).to_rectangle()


def transform_points(points, matrix) -> np.ndarray:
    """``points`` (... x 2 array of ``(x, y)``) under a 2x3 affine pixel transform (as used by ``cv2.warpAffine``)."""
    matrix = np.asarray(matrix, dtype=float)
    return np.asarray(points, dtype=float) @ matrix[:, :2].T + matrix[:, 2]


def as_rectangle(item) -> GraspRectangle:
    """``item`` as a :class:`GraspRectangle`: a :class:`Grasp` is converted, a rectangle returned as it is."""
    return item.to_rectangle() if isinstance(item, Grasp) else item


def polygon_mask(corners, shape) -> np.ndarray:
    """Boolean mask of the pixels of ``shape`` whose centre ``(x, y) = (col, row)`` lies in a convex polygon.

    A centre on an edge counts as inside; either corner orientation works. (``cv2.fillPoly``
    also fills pixels the edges only graze: ~5% more pixels on Cornell rectangles.)
    """
    return last_inside(np.asarray(corners, dtype=float)[None], shape) == 0


def last_inside(polygons, shape, chunk: int = 1 << 20) -> np.ndarray:
    """Per pixel of ``shape``, the index of the last convex polygon (of K x N x 2 corners) holding it, or -1.

    :func:`polygon_mask` for many polygons at once (:func:`~agn_lite.maps.draw_maps`: the last
    rectangle wins), evaluated on their bounding box only; ``chunk`` bounds the pixels x
    polygons computed together (the memory), not the result.
    """
    polygons = np.asarray(polygons, dtype=float)
    last = np.full(shape[:2], -1, np.int64)
    if not len(polygons):
        return last
    x0, y0 = np.maximum(np.floor(polygons.min(axis=(0, 1))).astype(int), 0)
    x1, y1 = np.minimum(np.ceil(polygons.max(axis=(0, 1))).astype(int) + 1, (shape[1], shape[0]))
    if x0 >= x1 or y0 >= y1:
        return last
    ys, xs = np.arange(y0, y1)[:, None], np.arange(x0, x1)[None, :]
    box = last[y0:y1, x0:x1]
    step = max(1, chunk // box.size)
    for start in range(0, len(polygons), step):
        corners = polygons[start : start + step, :, None, None, :]  # K x N x 1 x 1 x 2
        edges = np.roll(corners, -1, axis=1) - corners
        cross = edges[..., 0] * (ys - corners[..., 1]) - edges[..., 1] * (xs - corners[..., 0])
        inside = (cross >= 0).all(axis=1) | (cross <= 0).all(axis=1)  # K x h x w
        hit = inside.any(axis=0)
        box[hit] = start + len(inside) - 1 - np.argmax(inside[::-1], axis=0)[hit]
    return last


# --- label files ----------------------------------------------------------------------


def _parse_number_lines(path: Path, separator: str | None, n_fields: int) -> list[tuple[int, list[float]]]:
    """Read a text file of numeric rows; return ``(line_number, values)`` for non-blank lines."""
    input_file(path, "label file")
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as e:
        raise InputError(f"cannot read label file '{path}': {e}") from None
    rows = []
    for number, line in enumerate(text.splitlines(), start=1):  # splitlines handles CRLF
        if not line.strip():
            continue
        fields = line.split(separator)
        try:
            if len(fields) != n_fields:
                raise ValueError
            values = [float(f) for f in fields]
        except ValueError:
            shown = line.strip() if len(line.strip()) <= 60 else line.strip()[:60] + "..."
            raise InputError(f"{path}, line {number}: expected {n_fields} numbers, got {shown!r}") from None
        rows.append((number, values))
    return rows


def load_cornell_rectangles(path, return_dropped: bool = False):
    """Read a Cornell ``pcdXXXXcpos.txt`` / ``cneg.txt`` file: 4 lines of ``x y`` per rectangle.

    Unusable rectangles (non-finite corners, as in the real files' ``NaN NaN`` lines; corners
    beyond ``MAX_COORDINATE`` or out of order; zero area) are dropped with a warning, or
    returned as ``(rectangles, Counter of reasons)`` with ``return_dropped=True``. An empty
    file has no rectangles; a line count not a multiple of 4 or a non-number is an InputError.
    """
    path = Path(path)
    rows = _parse_number_lines(path, None, 2)
    if len(rows) % 4:
        raise InputError(
            f"{path}: {len(rows)} coordinate lines, but a rectangle takes 4 lines of 'x y' "
            f"(the last rectangle starts at line {rows[len(rows) // 4 * 4][0]})"
        )
    rectangles, dropped = [], Counter()
    for corners in np.array([values for _, values in rows], dtype=float).reshape(-1, 4, 2):
        problem = _corner_problem(corners) or ("zero area" if shapely.geometry.Polygon(corners).area == 0 else None)
        if problem:
            dropped[problem] += 1
        else:
            rectangles.append(GraspRectangle(corners, _in_order=True))  # checked just above
    if return_dropped:
        return rectangles, dropped
    if dropped:
        warnings.warn(f"{path}: dropped {dropped.total()} rectangle(s): {describe_dropped(dropped)}", stacklevel=2)
    return rectangles


def cornell_rectangles_bytes(rectangles) -> bytes:
    """Rectangles as a Cornell label file's bytes: one ``x y`` corner per line, CRLF like the real files."""
    return "".join(f"{x:.3f} {y:.3f}\r\n" for r in rectangles for x, y in r.corners).encode("ascii")


def save_cornell_rectangles(path, rectangles) -> None:
    """Write rectangles in the Cornell format (:func:`cornell_rectangles_bytes`)."""
    Path(path).write_bytes(cornell_rectangles_bytes(rectangles))


def load_jacquard_grasps(path) -> list[GraspRectangle]:
    """Read a Jacquard ``*_grasps.txt`` file: lines ``x;y;theta(deg);opening;jaw``.

    Jacquard's theta is clockwise on screen: negated here, so the kit keeps one convention.
    """
    path = Path(path)
    rectangles = []
    for number, (x, y, theta, width, length) in _parse_number_lines(path, ";", 5):
        try:
            rectangles.append(Grasp(x, y, -math.radians(theta), width, length).to_rectangle())
        except InputError as e:
            raise InputError(f"{path}, line {number}: {e}") from None
    return rectangles
