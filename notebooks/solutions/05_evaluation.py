"""Solutions to the exercises of notebook 05 (evaluation).

Run it from the repository root:  python notebooks/solutions/05_evaluation.py
"""

import math

from agn_lite.lessons import exercises
from agn_lite.metrics import angle_difference, iou

# Exercise 1: IoU of two 60 x 30 px boxes, the second shifted 20 px to the right.
# overlap 40 x 30 = 1200 px^2; union 1800 + 1800 - 1200 = 2400 px^2; IoU = 0.5.
IOU_ANSWER = 1200 / (1800 + 1800 - 1200)


# Exercise 2: the rectangle metric for one prediction.
def my_is_correct(pred, truths, jaccard=0.25, angle_tol_deg=30.0):
    for gt in truths:  # both tests must hold for the SAME ground truth
        close_angle = math.degrees(angle_difference(pred.angle, gt.angle)) <= angle_tol_deg
        if close_angle and iou(pred, gt) > jaccard:  # strictly greater
            return True
    return False


# Exercise 3 (discussion): with crop="gt_centre" the crop is centred on the labels, so the
# object is always in the middle of the network's input -- at test time too. A network can
# score well by predicting "a grasp in the middle". With crop="image_centre" it must find the
# object; the gap between the two numbers is how much the standard protocol flatters it.

if __name__ == "__main__":
    exercises.check_iou(IOU_ANSWER)
    exercises.check_is_correct(my_is_correct)
