"""Grasps and grasp rectangles: the two faces of one idea (introduced in notebook 01).

A parallel-jaw grasp seen from above is a point, an angle and an opening. The
image-space grasp of the paper is g~ = {(u, v), theta~, w~, q~}; here:

* :class:`Grasp` -- centre ``(x, y)`` in pixels, ``angle`` in radians, ``width``
  (the gripper opening, in pixels), ``length`` (the jaw size, in pixels) and an
  optional ``quality``.
* :class:`GraspRectangle` -- the same grasp as the 4 corners that the Cornell
  Grasping Dataset stores.

Conventions (the ones students get wrong):

* Pixel coordinates are ``(x, y)`` with x to the right and **y down**.
* Corners are ordered p0, p1, p2, p3. The edge **p0 -> p1 is the gripper opening
  direction**: ``|p0 p1| = width`` and ``|p1 p2| = length`` (the jaw). The real files
  list p0 top-left, p1 top-right, p2 bottom-right for a horizontal grasp: clockwise
  on screen, i.e. counter-clockwise in a y-up frame, which is what Cornell's readme
  calls "counter-clockwise".
* ``angle = atan2(-dy, dx)`` of the edge p0 -> p1: counter-clockwise **as seen on
  screen** (the minus undoes y pointing down), as in GG-CNN. It is wrapped into
  [-pi/2, pi/2) because a parallel gripper turned by pi is the same grasp.

The file readers/writers for Cornell (``pcdXXXXcpos.txt``) and Jacquard
(``*_grasps.txt``) label files live here too, because they are nothing but these
two classes written as text.
"""

from __future__ import annotations

import math
import warnings
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import shapely.geometry

from .checks import input_file
from .errors import InputError

#: No camera image is a million pixels wide: larger coordinates are corrupt labels (and
#: overflow the geometry: the area of a 1e308-pixel rectangle is infinite).
MAX_COORDINATE = 1e6


def wrap_angle(angle):
    """Wrap an angle (radians, scalar or array) into [-pi/2, pi/2): theta and theta + pi are one grasp."""
    return (np.asarray(angle, dtype=float) + np.pi / 2) % np.pi - np.pi / 2


@dataclass
class Grasp:
    """A grasp in image space: centre, angle, opening width, jaw length, quality.

    ``angle`` is normalised to [-pi/2, pi/2) on construction. ``length`` is the jaw
    size; a network predicts no jaw size, so :func:`agn_lite.maps.detect_grasps`
    sets it to ``width / 2`` by default, as the GG-CNN evaluation does.
    Introduced in notebook 01.
    """

    x: float
    y: float
    angle: float
    width: float
    length: float
    quality: float | None = None

    def __post_init__(self):
        # Checked here, so a NaN or a negative width fails where it is made, not later inside shapely.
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
        """The centre as an ``(x, y)`` array."""
        return np.array([self.x, self.y], dtype=float)

    def to_rectangle(self) -> GraspRectangle:
        """The 4 corners of this grasp, ordered as in the Cornell files (p0 -> p1 = opening)."""
        c, s = math.cos(self.angle), math.sin(self.angle)
        opening = np.array([c, -s]) * self.width / 2  # screen y points down, hence -sin
        jaw = np.array([s, c]) * self.length / 2  # opening turned by 90 deg (clockwise on screen)
        centre = self.center
        corners = [centre - opening - jaw, centre + opening - jaw, centre + opening + jaw, centre - opening + jaw]
        return GraspRectangle(np.array(corners), _in_order=True)


_NEXT = [1, 2, 3, 0]  # the corner after each corner


def _area(corners: np.ndarray) -> float:
    """Area of the quadrilateral ``corners`` (the shoelace formula)."""
    x, y = corners[:, 0], corners[:, 1]
    return float(abs(np.dot(x, y[_NEXT]) - np.dot(y, x[_NEXT])) / 2)


def _corner_problem(corners: np.ndarray, check_order: bool = True) -> str | None:
    """Why (4, 2) ``corners`` cannot be a grasp rectangle, or None. A zero area is allowed here."""
    if not np.isfinite(corners).all():
        return "non-finite corners"
    if np.abs(corners).max() > MAX_COORDINATE:
        return f"corners beyond {MAX_COORDINATE:g} px"
    if not check_order:
        return None
    # Going around a convex quadrilateral, every corner turns the same way: the cross
    # products of consecutive edges share one sign. Crossing edges (corners listed out
    # of order) mix the signs.
    edges = corners[_NEXT] - corners  # (indexing, not np.roll: this runs for every rectangle of every crop)
    following = edges[_NEXT]
    turns = edges[:, 0] * following[:, 1] - edges[:, 1] * following[:, 0]
    if (turns > 0).any() and (turns < 0).any():
        return "corners out of order"
    return None


def describe_dropped(dropped: Counter) -> str:
    """``"2 with non-finite corners, 1 with zero area"`` for a Counter of drop reasons."""
    return ", ".join(f"{n} with {reason}" for reason, n in dropped.most_common())


class GraspRectangle:
    """A grasp as 4 corners, a (4, 2) float array of ``(x, y)`` pixel coordinates.

    The edge p0 -> p1 is the gripper opening (see the module docstring). Corners are
    kept exactly as given (hand-labelled Cornell rectangles are not perfectly
    rectangular); ``center`` is their mean. They must be finite and go around a convex
    quadrilateral, in either direction; otherwise :class:`~agn_lite.errors.InputError`.
    Introduced in notebook 01.
    """

    def __init__(self, corners, _in_order: bool = False):
        # _in_order: the corners come from a valid rectangle or grasp by a map that keeps their order
        # (an affine transform), so only finiteness needs checking (this runs for every label of every crop).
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
        return _area(self.corners)

    def to_grasp(self, quality: float | None = None) -> Grasp:
        x, y = self.center
        return Grasp(float(x), float(y), self.angle, self.width, self.length, quality)

    def polygon(self) -> shapely.geometry.Polygon:
        return shapely.geometry.Polygon(self.corners)

    def transformed(self, matrix) -> GraspRectangle:
        """This rectangle under a 2x3 affine pixel transform (as used by ``cv2.warpAffine``)."""
        matrix = np.asarray(matrix, dtype=float)
        return GraspRectangle(self.corners @ matrix[:, :2].T + matrix[:, 2], _in_order=True)

    def scaled_width(self, factor: float) -> GraspRectangle:
        """The same rectangle with its opening scaled by ``factor`` about the centre, jaw unchanged."""
        g = self.to_grasp()
        g.width *= factor
        return g.to_rectangle()


# --- label files ----------------------------------------------------------------------


def as_rectangle(item) -> GraspRectangle:
    """``item`` as a :class:`GraspRectangle`: a :class:`Grasp` is converted, a rectangle returned as it is."""
    return item.to_rectangle() if isinstance(item, Grasp) else item


def polygon_mask(corners, shape) -> np.ndarray:
    """Boolean mask of the pixels of ``shape`` whose centre lies inside a convex polygon.

    Pixel ``(row, col)`` has its centre at ``(x, y) = (col, row)``. A centre is inside
    when it is on the inner side of every edge (cross products of one sign), so either
    corner orientation works; centres exactly on an edge count as inside.
    """
    corners = np.asarray(corners, dtype=float)
    mask = np.zeros(shape[:2], bool)
    x0, y0 = np.maximum(np.floor(corners.min(axis=0)).astype(int), 0)
    x1, y1 = np.minimum(np.ceil(corners.max(axis=0)).astype(int) + 1, (shape[1], shape[0]))
    if x0 >= x1 or y0 >= y1:
        return mask
    ys, xs = np.arange(y0, y1)[:, None], np.arange(x0, x1)[None, :]  # broadcast to the box's grid
    edges = corners[[1, 2, 3, 0]] - corners
    cross = edges[:, 0, None, None] * (ys - corners[:, 1, None, None]) - edges[:, 1, None, None] * (
        xs - corners[:, 0, None, None]
    )
    mask[y0:y1, x0:x1] = (cross >= 0).all(axis=0) | (cross <= 0).all(axis=0)
    return mask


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

    Unusable rectangles are dropped: non-finite corners (the real files contain
    ``NaN NaN`` lines), corners beyond ``MAX_COORDINATE``, corners out of order and a
    zero area. By default a warning names the file and the counts; with
    ``return_dropped=True`` the function returns ``(rectangles, dropped)`` instead,
    ``dropped`` a Counter of the reasons, and does not warn. An empty file is an image
    without such rectangles.
    A line count that is not a multiple of 4 or non-numeric text raises
    :class:`~agn_lite.errors.InputError` naming the file and line. Introduced in notebook 01.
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
        problem = _corner_problem(corners) or ("zero area" if _area(corners) == 0 else None)
        if problem:
            dropped[problem] += 1
        else:
            rectangles.append(GraspRectangle(corners))
    if return_dropped:
        return rectangles, dropped
    if dropped:
        warnings.warn(f"{path}: dropped {dropped.total()} rectangle(s): {describe_dropped(dropped)}", stacklevel=2)
    return rectangles


def save_cornell_rectangles(path, rectangles) -> None:
    """Write rectangles in the Cornell format (CRLF line endings, like the real files)."""
    lines = [f"{x:.3f} {y:.3f}" for r in rectangles for x, y in r.corners]
    Path(path).write_bytes("".join(line + "\r\n" for line in lines).encode("ascii"))


def load_jacquard_grasps(path) -> list[GraspRectangle]:
    """Read a Jacquard ``*_grasps.txt`` file: lines ``x;y;theta(deg);opening;jaw``.

    Jacquard measures theta clockwise on screen, the opposite of our convention, so
    it is negated here: one convention inside the kit, whatever the dataset.
    """
    path = Path(path)
    rectangles = []
    for number, (x, y, theta, width, length) in _parse_number_lines(path, ";", 5):
        try:
            rectangles.append(Grasp(x, y, -math.radians(theta), width, length).to_rectangle())
        except InputError as e:
            raise InputError(f"{path}, line {number}: {e}") from None
    return rectangles
