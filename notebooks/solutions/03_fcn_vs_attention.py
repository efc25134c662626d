"""Solutions to the exercises of notebook 03 (FCN vs attention).

Run it from the repository root:  python notebooks/solutions/03_fcn_vs_attention.py
"""

import torch

from agn_lite import exercises
from agn_lite.models import AGN, count_parameters

# Exercise 1: parameters of gate2 (f: 8 channels, g: 16 channels, 4 intermediate channels).
#   W_x: 1x1 conv 8 -> 4, no bias        8 * 4     = 32
#   W_g: 1x1 conv 16 -> 4, with bias     16 * 4 + 4 = 68
#   psi: 1x1 conv 4 -> 1, with bias      4 * 1 + 1  =  5
GATE2_PARAMETERS = 32 + 68 + 5  # = 105


# Exercise 2: the attention coefficients, Eq. 2-3.
def attention_coefficients(f, g, gate):
    return torch.sigmoid(gate.psi(torch.relu(gate.W_g(g) + gate.W_x(f))))


# Exercise 3 (discussion): train both models again with another seed (TrainConfig(seed=1)).
# On ~200 images the gap between FCN and AGN moves by several points from seed to seed:
# one run per model is not evidence that attention helps. Compare several seeds (or k folds).

if __name__ == "__main__":
    exercises.check_gate_parameters(GATE2_PARAMETERS)
    assert count_parameters(AGN().gate2) == GATE2_PARAMETERS
    exercises.check_attention_gate(attention_coefficients)
