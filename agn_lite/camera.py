"""From an image grasp to a robot grasp: the paper's Eq. 1 (notebook 01).

The network works in pixels: g~ = {(u, v), theta~, w~, q~}. A robot needs metres in its
own frame: g = {p, theta, w, q}. The paper writes the conversion as

    g = t_RC( t_CI( g~, z ) )

* ``t_CI`` -- image -> camera: the pinhole model. With the camera intrinsics ``K``
  (focal lengths fx, fy and principal point cx, cy, in pixels) and the depth ``z`` of
  the pixel (metres along the optical axis)::

      X = (u - cx) * z / fx,   Y = (v - cy) * z / fy,   Z = z

* ``t_RC`` -- camera -> robot: a rigid transform ``T`` (4x4, rotation and translation)
  found once by *hand-eye calibration*: ``p_robot = R @ p_camera + t``.

Angle and opening are converted by moving the two ends of the opening (the centre
plus/minus half the width along the grasp direction) through the same two steps:
the opening in metres is their distance, the yaw the direction between them.

The Cornell dataset publishes no intrinsics and no hand-eye transform, so the values
here are stand-ins: :data:`KINECT_K` holds the usual Kinect v1 intrinsics for 640x480
images, and :func:`look_down_transform` builds the transform of a camera looking
straight down at the table. Replace both with your own calibration on a real robot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import InputError
from .grasp import Grasp, GraspRectangle, wrap_angle


def intrinsics(fx: float, fy: float, cx: float, cy: float) -> np.ndarray:
    """The 3x3 pinhole intrinsic matrix ``K = [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]`` (pixels)."""
    return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])


#: Typical Kinect v1 intrinsics for 640x480 images (fx = fy = 525 px, centre 319.5, 239.5).
#: Cornell's images come from a Kinect, but the dataset does not publish its calibration.
KINECT_K = intrinsics(525.0, 525.0, 319.5, 239.5)


def transform(rotation, translation) -> np.ndarray:
    """The 4x4 homogeneous transform ``[[R, t], [0, 0, 0, 1]]``."""
    T = np.eye(4)
    T[:3, :3] = np.asarray(rotation, dtype=float)
    T[:3, 3] = np.asarray(translation, dtype=float)
    return T


def look_down_transform(position=(0.6, 0.0, 1.1)) -> np.ndarray:
    """Camera-to-robot transform of a camera at ``position`` (robot frame, m) looking straight down.

    Robot frame: x forward (away from the robot base), y to the left, z up; the table is
    the plane z = 0. Camera frame (the usual optical one): x to the image's right, y
    down the image, z along the viewing direction. Here the camera's z points down
    (-z robot), image right is the robot's right (-y) and image down points back
    towards the robot (-x). The columns of R are the camera axes in robot coordinates.

    So the image is a top view with the robot's front (+x) at the top: counter-clockwise on
    screen is counter-clockwise about the robot's z (no sign flips), but image angle 0
    (pointing right) is yaw -90 deg, hence yaw = image angle - 90 deg (modulo 180 deg).
    """
    rotation = np.array([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    return transform(rotation, position)


def pixel_to_camera(u, v, depth, K) -> np.ndarray:
    """Back-project pixel ``(u, v)`` at ``depth`` metres into the camera frame: ``[X, Y, Z]`` (m).

    ``u`` is the column (x, to the right), ``v`` the row (y, down). Scalars give a
    3-vector; arrays of equal shape give an array of shape ``(..., 3)``.
    """
    K = np.asarray(K, dtype=float)
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    z = np.asarray(depth, dtype=float)
    x = (np.asarray(u, dtype=float) - cx) * z / fx
    y = (np.asarray(v, dtype=float) - cy) * z / fy
    return np.stack(np.broadcast_arrays(x, y, z), axis=-1)


def camera_to_robot(point, T) -> np.ndarray:
    """Move camera-frame point(s) ``(..., 3)`` into the robot frame: ``R @ p + t`` with ``T = [[R, t], [0, 1]]``."""
    T = np.asarray(T, dtype=float)
    if T.shape != (4, 4):
        raise InputError(f"T must be a 4x4 homogeneous transform, got shape {T.shape}")
    p = np.asarray(point, dtype=float)
    return p @ T[:3, :3].T + T[:3, 3]


def depth_at(depth_image, x: float, y: float, radius: int = 2) -> float:
    """The depth (m) under pixel ``(x, y)``: the median of the ``(2 radius + 1)``-square around it.

    The median ignores a stray noisy pixel; non-finite or non-positive pixels (sensor
    holes) are left out, and a window without any valid pixel raises
    :class:`~agn_lite.errors.InputError`.
    """
    depth_image = np.asarray(depth_image, dtype=float)
    row, col = int(round(y)), int(round(x))
    height, width = depth_image.shape[:2]
    if not (0 <= row < height and 0 <= col < width):
        raise InputError(f"pixel ({x:.1f}, {y:.1f}) is outside the {width}x{height} depth image")
    window = depth_image[max(row - radius, 0) : row + radius + 1, max(col - radius, 0) : col + radius + 1]
    valid = window[np.isfinite(window) & (window > 0)]
    if valid.size == 0:
        raise InputError(f"no valid depth around pixel ({x:.1f}, {y:.1f})")
    return float(np.median(valid))


@dataclass
class RobotGrasp:
    """A grasp in the robot frame: ``position`` (m, x y z), ``yaw`` (rad, about the robot's z
    axis, in [-pi/2, pi/2)), ``opening`` (m, the gripper width) and ``quality``."""

    position: np.ndarray
    yaw: float
    opening: float
    quality: float | None = None

    def __repr__(self) -> str:
        x, y, z = self.position
        q = "" if self.quality is None else f", quality={self.quality:.2f}"
        return (
            f"RobotGrasp(position=({x:.3f}, {y:.3f}, {z:.3f}) m, yaw={math.degrees(self.yaw):.1f} deg, "
            f"opening={100 * self.opening:.1f} cm{q})"
        )


def grasp_to_robot(grasp, depth_image, K=KINECT_K, T=None, radius: int = 2) -> RobotGrasp:
    """Eq. 1: an image grasp (:class:`Grasp` or :class:`GraspRectangle`) to a :class:`RobotGrasp`.

    The depth ``z`` is read under the grasp centre (:func:`depth_at`). The centre and
    the two ends of the opening are back-projected at that depth (``t_CI``) and moved
    into the robot frame with ``T`` (``t_RC``; default :func:`look_down_transform`).
    The position is the centre, the opening the distance between the two ends, the
    yaw the angle of the line between them in the robot's x-y plane.
    """
    if isinstance(grasp, GraspRectangle):
        grasp = grasp.to_grasp()
    if not isinstance(grasp, Grasp):
        raise TypeError(f"expected a Grasp or a GraspRectangle, got {type(grasp).__name__}")
    T = look_down_transform() if T is None else T
    z = depth_at(depth_image, grasp.x, grasp.y, radius)
    half = 0.5 * grasp.width * np.array([math.cos(grasp.angle), -math.sin(grasp.angle)])  # y points down
    pixels = np.array([grasp.center, grasp.center - half, grasp.center + half])
    points = camera_to_robot(pixel_to_camera(pixels[:, 0], pixels[:, 1], z, K), T)
    direction = points[2] - points[1]
    yaw = float(wrap_angle(math.atan2(direction[1], direction[0])))
    return RobotGrasp(points[0], yaw, float(np.linalg.norm(direction)), grasp.quality)
