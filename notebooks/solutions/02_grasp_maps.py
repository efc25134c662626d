"""Solutions to the exercises of notebook 02 (grasp maps).

Run it from the repository root:  python notebooks/solutions/02_grasp_maps.py
"""

import numpy as np

from agn_lite import exercises
from agn_lite.maps import WIDTH_SCALE


# Exercise 1: decode the angle from the two encoded channels.
def decode_angle(cos2, sin2):
    return 0.5 * np.arctan2(sin2, cos2)  # arctan2 keeps the quadrant of 2 theta; halving gives [-pi/2, pi/2]


# Exercise 2: the width target.
def width_target(width_px):
    return np.clip(width_px / WIDTH_SCALE, 0.0, 1.0)


# Exercise 3 (discussion): with shrink = 1 the whole rectangle is "good", including pixels
# near the jaws. A grasp centred there would put one jaw on the object: the network learns
# to rate off-centre grasps highly, and the peak of the quality map is less sharp. With the
# centre third only pixels near the middle of the opening are positives.

if __name__ == "__main__":
    exercises.check_angle_decoding(decode_angle)
    exercises.check_width_encoding(width_target)
