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


# What the check then prints for the shipped weights: mean alpha inside the labels and elsewhere, per
# gate and model, on the test images (section 4's table measures the same on the whole split, and
# findings.alpha_findings gives it over the seeds of reproduce). The right function does not make the
# gates favour the grasps: it measures whether they do (for the paper's AGN: the ratio's side of 1).

# Exercise 2 (predict, then check): gate 2, GATE_THAT_COSTS_MORE = 2; the check reads the rows
# "gate 1 off" and "gate 2 off" of section 5's table, measured on the checkpoint you loaded.
# Why gate 2 weighs more: it sits deeper. In AGN.forward its gated features go through dec3,
# and dec3's output, upsampled, is g2, the gating signal of gate 1: switching gate 2 off changes
# alpha1 as well (the explorer shows it), so it changes both skips, while gate 1 changes only the last one.
# And the explorer's "changed by up to": on many test images gate 1 off changes the quality map MORE
# than gate 2 off. Both are true because they measure different things: "changed by up to" is the
# largest change at any one pixel of the quality map, wherever it is; accuracy asks only whether the
# best grasp still lands on a label. A large change away from the peak costs nothing; a smaller one
# that moves the peak off the object costs the image. One image's largest pixel change does not tell
# which gate the network needs more: the whole test split does.

# Exercise 3 (think): the weights are the AGN's, trained with its gates on. A trained alpha
# averages well below 1 (section 1 prints image 0's means), so alpha := 1 multiplies the skip
# features by 1 / (mean alpha): inputs of a scale the decoder never saw. The FCN's decoder was
# trained on ungated skips. Hence the AGN with both gates off can score far below the FCN (section
# 5's table); alpha := its mean, which keeps the scale, tells whether the AGN's decoder also relies
# on alpha's pattern. One AGN above one FCN proves nothing: seeds of the same recipe move a model by
# several test images (section 5's seeds table). The experiment: train several seeds of each
# (reproduce trains 3), and compare them by the kit's rule, every seed of one above every seed of
# the other. Run this file to print what the shipped reproduce run measured (findings.ablation_findings).

GATE_THAT_COSTS_MORE = 2  # exercise 2: the notebook checks it against section 5's table

if __name__ == "__main__" and "--real" not in sys.argv:
    from agn_lite.checkpoint import shipped_results
    from agn_lite.lessons import findings

    exercises.check_alpha_inside_outside(alpha_inside_outside)
    print("Exercise 3, over the seeds of the shipped reproduce run:")
    print(findings.ablation_findings(shipped_results()))
elif __name__ == "__main__":
    from agn_lite import checkpoint
    from agn_lite.lessons import examples

    agn, config = checkpoint.load_model(checkpoint.pretrained_path("agn", "rgb"), model="agn")
    supervised = checkpoint.load_model(checkpoint.pretrained_path("agn_att", "rgb"), model="agn")[0]
    data = examples.collect({"AGN": agn}, examples.held_out_dataset(config), indices=range(12))
    exercises.check_alpha_inside_outside(alpha_inside_outside, {"AGN": agn, "AGN + att. loss": supervised}, data)
