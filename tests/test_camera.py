"""Eq. 1 (pixel -> camera -> robot) against numbers worked out by hand."""

import math

import numpy as np
import pytest

from agn_lite.camera import (
    KINECT_K,
    RobotGrasp,
    camera_to_robot,
    depth_at,
    grasp_to_robot,
    intrinsics,
    look_down_transform,
    pixel_to_camera,
    transform,
)
from agn_lite.grasp import Grasp


def test_pixel_to_camera_by_hand():
    # Kinect: fx = fy = 525, cx = 319.5, cy = 239.5. Pixel (400, 300) at 1.0 m:
    # X = 80.5 / 525, Y = 60.5 / 525, Z = 1.
    p = pixel_to_camera(400, 300, 1.0, KINECT_K)
    assert p == pytest.approx([0.15333333, 0.11523810, 1.0], abs=1e-7)
    # twice as far: everything doubles
    assert pixel_to_camera(400, 300, 2.0, KINECT_K) == pytest.approx(2 * p)
    # the principal point lies on the optical axis
    assert pixel_to_camera(319.5, 239.5, 0.7, KINECT_K) == pytest.approx([0, 0, 0.7])


def test_pixel_to_camera_other_intrinsics_and_arrays():
    K = intrinsics(600, 500, 300, 200)
    assert pixel_to_camera(360, 150, 1.5, K) == pytest.approx([60 * 1.5 / 600, -50 * 1.5 / 500, 1.5])
    us, vs = np.array([300, 360]), np.array([200, 150])
    assert pixel_to_camera(us, vs, 1.5, K).shape == (2, 3)
    X, Y, Z = pixel_to_camera(us, vs, 1.5, K).T  # projected back by hand: u = fx X / Z + cx, v = fy Y / Z + cy
    assert np.stack([600 * X / Z + 300, 500 * Y / Z + 200], axis=1) == pytest.approx(np.stack([us, vs], axis=1))


def test_camera_to_robot_by_hand():
    T = look_down_transform((0.6, 0.0, 1.1))
    assert np.linalg.det(T[:3, :3]) == pytest.approx(1.0)  # a rotation, not a reflection
    # camera point (X, Y, Z) -> robot (0.6 - Y, -X, 1.1 - Z)
    assert camera_to_robot([0.15333333, 0.11523810, 1.0], T) == pytest.approx([0.4847619, -0.15333333, 0.1])
    # the camera's own origin is its position; a point 1.1 m straight ahead is on the table (z = 0)
    assert camera_to_robot([0, 0, 0], T) == pytest.approx([0.6, 0, 1.1])
    assert camera_to_robot([0, 0, 1.1], T) == pytest.approx([0.6, 0, 0])
    # a general rotation + translation
    c, s = math.cos(0.3), math.sin(0.3)
    T2 = transform([[c, -s, 0], [s, c, 0], [0, 0, 1]], [1, 2, 3])
    assert camera_to_robot([1, 0, 0], T2) == pytest.approx([1 + c, 2 + s, 3])
    with pytest.raises(ValueError, match="4x4"):
        camera_to_robot([0, 0, 0], np.eye(3))


def test_grasp_to_robot_by_hand():
    depth = np.full((480, 640), 1.0, np.float32)
    # horizontal on screen, 105 px wide at 1 m: 105 / 525 = 0.2 m; image x = robot -y, so yaw = -90 deg
    g = grasp_to_robot(Grasp(400, 300, 0.0, 105, 40, quality=0.9), depth, KINECT_K, look_down_transform())
    assert isinstance(g, RobotGrasp)
    assert g.position == pytest.approx([0.4847619, -0.15333333, 0.1], abs=1e-6)
    assert g.opening == pytest.approx(0.2)
    assert g.yaw == pytest.approx(-math.pi / 2)
    assert g.quality == 0.9
    assert "cm" in repr(g)
    # vertical on screen (angle +90 deg points up the image = away from the robot): yaw 0
    g = grasp_to_robot(Grasp(319.5, 239.5, math.pi / 2, 52.5, 20), depth * 2)
    assert g.yaw == pytest.approx(0.0, abs=1e-9)
    assert g.opening == pytest.approx(0.2)  # twice as far, half the pixels
    assert g.position == pytest.approx([0.6, 0.0, -0.9])
    # 30 deg counter-clockwise on screen: yaw = 30 - 90 deg
    g = grasp_to_robot(Grasp(319.5, 239.5, math.radians(30), 105, 20).to_rectangle(), depth)
    assert g.yaw == pytest.approx(math.radians(-60))


def test_depth_at_ignores_holes_and_noise():
    depth = np.full((10, 10), 0.8)
    depth[5, 5] = 3.0  # one noisy pixel
    depth[4, 4] = np.nan
    depth[6, 6] = 0.0
    assert depth_at(depth, 5, 5) == pytest.approx(0.8)
    with pytest.raises(ValueError, match="outside"):
        depth_at(depth, 20, 5)
    with pytest.raises(ValueError, match="no valid depth"):
        depth_at(np.zeros((10, 10)), 5, 5)
