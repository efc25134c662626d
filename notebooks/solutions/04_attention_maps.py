"""Solutions to the exercises of notebook 04 (attention maps).

Run it from the repository root:  python notebooks/solutions/04_attention_maps.py
(add --real to run exercise 1 on the real alpha of both shipped AGNs too, as the notebook does).
"""

import sys

import numpy as np

from agn_lite.grasp import polygon_mask
from agn_lite.lessons import exercises


# Exercise 1: mean attention inside the ground-truth rectangles and outside them.
def alpha_inside_outside(alpha, rectangles):
    mask = np.zeros(alpha.shape, bool)
    for r in rectangles:
        mask |= polygon_mask(r.corners, alpha.shape)
    return float(alpha[mask].mean()), float(alpha[~mask].mean())


# What the check then prints for the shipped weights: the AGN trained as the paper says has
# ratios below 1, the AGN with the attention loss far above 1 (on all 50 test images, the model
# card's numbers: gate 1 0.09 inside vs 0.25 elsewhere and 0.91 vs 0.08; gate 2 0.23 vs 0.45
# and 0.92 vs 0.09). The right
# function does not make the gates favour the grasps: it measures that the paper's AGN does not.

# Exercise 2 (predict, then check): gate 2, GATE_THAT_COSTS_MORE = 2. Measured on the shipped AGN
# over the 50 test images (section 5's table): gate 2 off leaves 32% of the grasps correct, gate 1
# off 52% (as trained: 96%); with alpha := its mean the same order, 82% vs 86%.
# Why gate 2 weighs more: it sits deeper. In AGN.forward its gated features go through dec3,
# and dec3's output, upsampled, is g2, the gating signal of gate 1: switching gate 2 off changes
# alpha1 as well (the explorer shows it), so it changes both skips, while gate 1 changes only the last one.
# And the explorer's "changed by up to": on 39 of the 50 test images (8 of the explorer's first 12,
# image 0 included: 0.95 vs 0.59) gate 1 off changes the quality map MORE than gate 2 off (mean
# largest change 2.2 vs 1.3). Both are true because they measure different things: "changed by up
# to" is the largest change at any one pixel of the quality map, wherever it is; accuracy asks only
# whether the best grasp still lands on a label. A large change away from the peak costs nothing; a
# smaller one that moves the peak off the object costs the image. One image's largest pixel change
# does not tell which gate the network needs more: the whole test split does.

# Exercise 3 (think): the weights are the AGN's, trained with its gates on. A trained alpha
# averages well below 1 (shipped AGN, image 0: alpha1 0.22, alpha2 0.43), so alpha := 1
# multiplies the skip features by about 2 to 5: inputs of a scale the decoder never saw. The
# FCN's decoder was trained on ungated skips. Hence 42% for the AGN with both gates off against
# 96% for the FCN; alpha := its mean, which keeps the scale, gives 76%, so the AGN's decoder
# also relies on alpha's pattern. One AGN above one FCN proves nothing: seeds of the same recipe
# give an AGN of 90 or 92% (section 5's seeds table; 64 to 82% on the kit's previous labels).
# The experiment: train several seeds of each (reproduce trains 3), and compare the means
# against the spread. Measured: AGN 90.7 +- 1.2, AGN + attention loss 88.7 +- 1.2, FCN
# 88.7 +- 2.3% at J > 0.25: the ranges overlap, no evidence that the gates help.

GATE_THAT_COSTS_MORE = 2  # exercise 2: the notebook checks it against section 5's table

if __name__ == "__main__" and "--real" not in sys.argv:
    exercises.check_alpha_inside_outside(alpha_inside_outside)
elif __name__ == "__main__":
    from agn_lite import checkpoint
    from agn_lite.lessons import examples

    agn, config = checkpoint.load_model(checkpoint.pretrained_path("agn", "rgb"), model="agn")
    supervised = checkpoint.load_model(checkpoint.pretrained_path("agn_att", "rgb"), model="agn")[0]
    data = examples.collect({"AGN": agn}, examples.held_out_dataset(config), indices=range(12))
    exercises.check_alpha_inside_outside(alpha_inside_outside, {"AGN": agn, "AGN + att. loss": supervised}, data)
