"""Solutions to the exercises of notebook 03 (FCN vs attention).

Run it from the repository root:  python notebooks/solutions/03_fcn_vs_attention.py
"""

import torch

from agn_lite import exercises
from agn_lite.models import AGN, count_parameters

# Exercise 1: parameters of gate2 (f: 24 channels, g: 32 channels, 8 intermediate channels).
#   W_x: 1x1 conv 24 -> 8, no bias       24 * 8     = 192
#   W_g: 1x1 conv 32 -> 8, with bias     32 * 8 + 8 = 264
#   psi: 1x1 conv 8 -> 1, with bias      8 * 1 + 1  =   9
GATE2_PARAMETERS = 192 + 264 + 9  # = 465


# Exercise 2: the attention coefficients, Eq. 2-3.
def attention_coefficients(f, g, gate):
    return torch.sigmoid(gate.psi(torch.relu(gate.W_g(g) + gate.W_x(f))))


# Exercise 3 (discussion): train both models again with another seed (TrainConfig(seed=1)); the
# test split stays the same (it depends on split_seed only). On 50 test images the accuracy of
# one model moves by several points from seed to seed, about as much as the FCN-AGN gap:
# one run per model is not evidence that attention helps. `python -m agn_lite reproduce`
# trains three seeds of each and says whether the gap is beyond that spread.

if __name__ == "__main__":
    exercises.check_gate_parameters(GATE2_PARAMETERS)
    assert count_parameters(AGN().gate2) == GATE2_PARAMETERS
    exercises.check_attention_gate(attention_coefficients)
