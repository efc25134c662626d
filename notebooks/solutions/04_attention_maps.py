"""Solutions to the exercises of notebook 04 (attention maps).

Run it from the repository root:  python notebooks/solutions/04_attention_maps.py
(add --real to run exercise 1 on the real alpha of both shipped AGNs too, as the notebook does).
"""

import sys

import numpy as np

from agn_lite import exercises
from agn_lite.grasp import polygon_mask


# Exercise 1: mean attention inside the ground-truth rectangles and outside them.
def alpha_inside_outside(alpha, rectangles):
    mask = np.zeros(alpha.shape, bool)
    for r in rectangles:
        mask |= polygon_mask(r.corners, alpha.shape)
    return float(alpha[mask].mean()), float(alpha[~mask].mean())


# What the check then prints for the shipped weights on the synthetic set's first 12 test
# images (normal mode): the AGN trained as the paper says has ratios below 1 (gate 1: 0.16
# inside vs 0.34 elsewhere, 0.46; gate 2: 0.23 vs 0.49, 0.48), the AGN with the attention
# loss far above 1 (gate 1: 0.67 vs 0.08, 8.61; gate 2: 0.75 vs 0.10, 7.67). The right
# function does not make the gates favour the grasps: it measures that the paper's AGN does not.

# Exercise 2 (predict, then check): gate 2. Measured on the shipped AGN: switched off, gate 2
# changes the quality map by up to 0.75, 1.82 and 2.90 on test images 0, 1 and 2, gate 1 by
# 0.78, 1.68 and 1.54 (about the same on image 0, more for gate 2 on the other two); on the 50
# test images gate 2 off leaves 22% of the grasps correct, gate 1 off 46% (trained: 82%); with
# alpha := its mean the same order, 42% vs 64%. Why gate 2 weighs more: it sits deeper. In
# AGN.forward its gated features go through dec3, and dec3's output, upsampled, is g2, the
# gating signal of gate 1: switching gate 2 off changes alpha1 as well (the explorer shows it),
# so it changes both skips, while gate 1 changes only the last one.

# Exercise 3 (think): the weights are the AGN's, trained with its gates on. A trained alpha
# averages well below 1 (shipped AGN, image 0: alpha1 0.37, alpha2 0.51), so alpha := 1
# multiplies the skip features by about 2 to 3: inputs of a scale the decoder never saw. The
# FCN's decoder was trained on ungated skips. Hence 8% for the AGN with both gates off against
# 74% for the FCN; alpha := its mean, which keeps the scale, still gives only 36%, so the
# AGN's decoder also relies on alpha's pattern. One AGN above one FCN proves nothing: seeds of
# the same recipe give an AGN of 64, 68 or 82% (section 5's seeds table). The experiment:
# train several seeds of each (reproduce trains 3), and compare the means against the spread.
# Measured: AGN 71.3 +- 9.5, AGN + attention loss 72.7 +- 3.1, FCN 73.3 +- 1.2% at J > 0.25:
# no evidence that the gates help.

if __name__ == "__main__" and "--real" not in sys.argv:
    exercises.check_alpha_inside_outside(alpha_inside_outside)
elif __name__ == "__main__":
    from agn_lite import checkpoint, lesson_data

    agn, config = checkpoint.load_model(checkpoint.pretrained_path("agn", "rgb"), model="agn")
    supervised = checkpoint.load_model(checkpoint.pretrained_path("agn_att", "rgb"), model="agn")[0]
    data = lesson_data.collect({"AGN": agn}, lesson_data.held_out_dataset(config), indices=range(12))
    exercises.check_alpha_inside_outside(alpha_inside_outside, {"AGN": agn, "AGN + att. loss": supervised}, data)
