"""Solutions to the exercises of notebook 03 (FCN vs attention).

Run it from the repository root:  python notebooks/solutions/03_fcn_vs_attention.py
"""

import torch

from agn_lite import checkpoint
from agn_lite.analysis import over_seeds
from agn_lite.lessons import exercises
from agn_lite.metrics import STANDARD_KEY
from agn_lite.models import AGN, count_parameters

# Exercise 1: the parts of gate2 (f: 24 channels, g: 32 channels, 8 intermediate channels).
#   W_x: 1x1 conv 24 -> 8, no bias       24 * 8     = 192
#   W_g: 1x1 conv 32 -> 8, with bias     32 * 8 + 8 = 264
#   psi: 1x1 conv 8 -> 1, with bias      8 * 1 + 1  =   9
GATE2_PARTS = (192, 264, 9)  # together the 465 that section 1 prints for gate2


# Exercise 2: the attention coefficients, Eq. 2-3.
def attention_coefficients(f, g, gate):
    return torch.sigmoid(gate.psi(torch.relu(gate.W_g(g) + gate.W_x(f))))


# Exercise 3: a 4-point gap between one AGN run and one FCN run is not evidence. 4 points is 2 of
# the 50 test images, and the same recipe moves a model by as much with nothing changed but the
# seed: the check below prints the shipped reproduce run's seeds, and whether AGN and FCN overlap.
GAP_IS_EVIDENCE = False


# Exercise 4 (discussion, training path): TRAIN = True, SEED = 0, then SEED = 1. Only `seed`
# changes (initial weights, augmentation, batch order); the test split depends on split_seed only,
# so the four runs are scored on the same 50 test images. Compare each network's move between your
# two seeds with the gap between your FCN and your AGN: when a network moves by as much as the
# gap with the seed alone, one run per model is not evidence either way.
# To claim that attention helps you need several seeds of each network at the full budget
# (`python -m agn_lite reproduce` trains three) and a gap beyond the spread: every AGN seed above
# every FCN seed (over_seeds.compare_runs). Run this file to see where the shipped reproduce run has it.
def thresholds_where_agn_wins() -> tuple[list, list]:
    """(the Jaccard thresholds, those where every AGN seed beats every FCN seed) in the shipped results."""
    summary = checkpoint.shipped_results()["summary"]
    agn, fcn = summary["agn"]["gt_centre"], summary["fcn"]["gt_centre"]
    return list(agn), [j for j in agn if over_seeds.beyond_spread(agn[j], fcn[j]) == 1]


if __name__ == "__main__":
    exercises.check_gate_parameters(GATE2_PARTS)
    gate = AGN().gate2
    assert [count_parameters(part) for part in (gate.W_x, gate.W_g, gate.psi)] == list(GATE2_PARTS)
    exercises.check_attention_gate(attention_coefficients)
    exercises.check_single_run_gap(GAP_IS_EVIDENCE)
    thresholds, wins = thresholds_where_agn_wins()
    named = ", ".join(f"J {j}" for j in wins) or "none"
    headline = "holds" if STANDARD_KEY in wins else "does not hold"
    print(
        f"Exercise 4 (the shipped reproduce run): every AGN seed beats every FCN seed at {len(wins)} of the "
        f"{len(thresholds)} Jaccard thresholds ({named}); at the headline J > {STANDARD_KEY} it {headline}."
    )
