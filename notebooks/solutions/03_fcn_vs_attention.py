"""Solutions to the exercises of notebook 03 (FCN vs attention).

Run it from the repository root:  python notebooks/solutions/03_fcn_vs_attention.py
"""

import torch

from agn_lite.lessons import exercises
from agn_lite.models import AGN, count_parameters

# Exercise 1: parameters of gate2 (f: 24 channels, g: 32 channels, 8 intermediate channels).
#   W_x: 1x1 conv 24 -> 8, no bias       24 * 8     = 192
#   W_g: 1x1 conv 32 -> 8, with bias     32 * 8 + 8 = 264
#   psi: 1x1 conv 8 -> 1, with bias      8 * 1 + 1  =   9
GATE2_PARAMETERS = 192 + 264 + 9  # = 465


# Exercise 2: the attention coefficients, Eq. 2-3.
def attention_coefficients(f, g, gate):
    return torch.sigmoid(gate.psi(torch.relu(gate.W_g(g) + gate.W_x(f))))


# Exercise 3: a 4-point gap between one AGN run and one FCN run is not evidence.
#   4 points is 2 of the 50 test images (one image = 100 / 50 = 2 points). In the shipped
#   reproduce run the same FCN recipe scored 86, 90 and 90% with seeds 0, 1, 2: seeds 0 and 1
#   are 4 points apart with nothing changed but the seed (on the kit's previous labels the AGN's
#   seeds spanned 64-82%). The kit's rule (over_seeds.compare_runs) calls a gap beyond the spread
#   only when every run of one model beats every run of the other; at J > 0.25 AGN (90-92) and
#   FCN (86-90) overlap.
GAP_IS_EVIDENCE = False

# Exercise 4 (discussion, training path): TRAIN = True, SEED = 1. Only `seed` changes (initial
# weights, augmentation, batch order); the test split depends on split_seed only, so the runs are
# scored on the same 50 test images. On the kit's previous synthetic labels (a 2-core CPU, one
# thread per run, J > 0.25) seed 0 gave FCN 44%, AGN 30% and seed 1 FCN 52%, AGN 52%: the AGN
# moved 22 points and the FCN 8 with the seed alone, more than the gap between them. Compare
# your two tables the same way: one run per model is not evidence either way.
# To claim that attention helps you need several seeds of each network at the full budget
# (`python -m agn_lite reproduce` trains three) and a gap beyond the spread: every AGN seed above
# every FCN seed (over_seeds.compare_runs). On this set it holds at no threshold.

if __name__ == "__main__":
    exercises.check_gate_parameters(GATE2_PARAMETERS)
    assert count_parameters(AGN().gate2) == GATE2_PARAMETERS
    exercises.check_attention_gate(attention_coefficients)
    exercises.check_single_run_gap(GAP_IS_EVIDENCE)
