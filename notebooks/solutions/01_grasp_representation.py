"""Solutions to the exercises of notebook 01 (grasp representation).

Run it from the repository root:  python notebooks/solutions/01_grasp_representation.py
"""

import math

import numpy as np

from agn_lite.grasp import wrap_angle
from agn_lite.lessons import exercises


# Exercise 1: the grasp angle from a rectangle's 4 corners.
def angle_from_corners(corners):
    dx, dy = np.asarray(corners[1]) - np.asarray(corners[0])  # the opening edge p0 -> p1
    return float(wrap_angle(math.atan2(-dy, dx)))  # minus: image y points down


# Exercise 2: the pinhole back-projection t_CI of Eq. 1.
def my_pixel_to_camera(u, v, depth, K):
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    return np.array([(u - cx) * depth / fx, (v - cy) * depth / fy, depth])


# Exercise 3 (discussion): the vector and the corners are identical at 30 and -150 degrees,
# because a Grasp wraps its angle into [-90, 90) deg when it is made (-150 becomes 30, as the
# explorer's note says) and to_rectangle() builds the corners from the wrapped angle. Without
# the wrap, -150 deg would give the same four points listed from p2 (p0<->p2, p1<->p3): what
# section 2 did by hand. That turned the edge p0 -> p1 around (raw angle +180 deg), but the
# rectangle (IoU 1), the contact points and so the grasp stayed the same; the robot's yaw is
# kept modulo 180 deg too, so it gets the same command. A network predicting theta~ in degrees
# would be punished for answering -89 when the label says 89, although the two grasps are 2 deg
# apart, and averaging them would give 0: the grasp turned by 90 deg. Notebook 02 encodes the
# angle as cos 2theta, sin 2theta, which is the same for theta and theta + 180 deg.

if __name__ == "__main__":
    exercises.check_angle_from_corners(angle_from_corners)
    exercises.check_pixel_to_camera(my_pixel_to_camera)
