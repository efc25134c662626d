"""Solutions to the exercises of notebook 04 (attention maps).

Run it from the repository root:  python notebooks/solutions/04_attention_maps.py
"""

import numpy as np

from agn_lite import exercises
from agn_lite.grasp import polygon_mask


# Exercise 1: mean attention inside the ground-truth rectangles and outside them.
def alpha_inside_outside(alpha, rectangles):
    mask = np.zeros(alpha.shape, bool)
    for r in rectangles:
        mask |= polygon_mask(r.corners, alpha.shape)
    return float(alpha[mask].mean()), float(alpha[~mask].mean())


# Exercise 2 (discussion): switching off gate1 (the fine one) usually changes the quality map
# more than gate2, because its features feed the last decoder layer directly; with both gates
# off the AGN becomes an FCN it was never trained as, so its maps get worse than the real FCN's.
# Exercise 3 (discussion): in the explorer, alpha is low on the board's marks and the clutter
# at the border and high on the object's edges -- where the grasps are.

if __name__ == "__main__":
    exercises.check_alpha_inside_outside(alpha_inside_outside)
