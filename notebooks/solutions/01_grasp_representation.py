"""Solutions to the exercises of notebook 01 (grasp representation).

Run it from the repository root:  python notebooks/solutions/01_grasp_representation.py
"""

import math

import numpy as np

from agn_lite import exercises
from agn_lite.grasp import wrap_angle


# Exercise 1: the grasp angle from a rectangle's 4 corners.
def angle_from_corners(corners):
    dx, dy = np.asarray(corners[1]) - np.asarray(corners[0])  # the opening edge p0 -> p1
    return float(wrap_angle(math.atan2(-dy, dx)))  # minus: image y points down


# Exercise 2: the pinhole back-projection t_CI of Eq. 1.
def my_pixel_to_camera(u, v, depth, K):
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    return np.array([(u - cx) * depth / fx, (v - cy) * depth / fy, depth])


# Exercise 3 (discussion): turning a grasp by 180 degrees swaps p0<->p2 and p1<->p3. The
# rectangle covers the same pixels and the gripper closes on the same two contact points,
# so it is the same grasp; only the angle changes by pi, which wrap_angle undoes. That is why
# the kit keeps angles in [-pi/2, pi/2).

if __name__ == "__main__":
    exercises.check_angle_from_corners(angle_from_corners)
    exercises.check_pixel_to_camera(my_pixel_to_camera)
