"""Self-checks: notebook 03."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from ...analysis.over_seeds import per_seed, spread
from .selfcheck import Case, Exercise, Mistake, Verdict, check

GATE2_PARTS = (192, 264, 9)  #: W_x, W_g, psi of AGN's gate2 (f: 24 channels, g: 32, 8 intermediate)
_NAMES = ("W_x", "W_g", "psi")
_PART_MISTAKES = (  # (part, a known wrong count, why)
    (0, 200, "you gave W_x a bias; in the paper's gate W_x has none (W_g's bias covers both)."),
    (1, 256, "you forgot W_g's biases (8)."),
    (2, 8, "you forgot psi's bias b_psi (1)."),
    (0, 24 * 32, "W_x maps f's 24 channels to the 8 intermediate ones, not to g's 32."),
)


def _part_is(part: int, count: int) -> Callable:
    return lambda v, e, a: v[part] == count


def _wrong_parts(v, e) -> str:
    return ", ".join(name for name, got, want in zip(_NAMES, v, e) if got != want)


GATE_PARAMETERS = Exercise(
    hint=(
        "W_x is a 1x1 conv 24 -> 8 without bias, W_g a 1x1 conv 32 -> 8 with bias, psi a 1x1 conv 8 -> 1 "
        "with bias. A 1x1 conv cin -> cout has cin * cout weights (+ cout biases)."
    ),
    success="W_x 24*8 = 192, W_g 32*8 + 8 = 264, psi 8*1 + 1 = 9: the 465 parameters section 1 printed for gate2.",
    cases=(Case((), GATE2_PARTS),),
    refused="expected three whole numbers, (W_x, W_g, psi), got {got!r}: the three counts, not their total. {hint}",
    right=lambda v, e, a: np.array_equal(v, e),
    mistakes=(
        Mistake(
            lambda v, e, a: not all(float(x).is_integer() for x in v), "a parameter count is a whole number. {hint}"
        ),
        *(Mistake(_part_is(part, count), message) for part, count, message in _PART_MISTAKES),
        Mistake(lambda v, e, a: sorted(v) == sorted(e), "the right counts in the wrong order: give (W_x, W_g, psi)."),
    ),
    otherwise="{wrong} not right: your three add up to {sum:g}, section 1 printed {total} for gate2. {hint}",
    fields=lambda v, e, a: {"wrong": _wrong_parts(v, e), "sum": float(np.sum(v)), "total": int(np.sum(e))},
    function=False,
)


def check_gate_parameters(answer) -> Verdict:
    """Notebook 03: the learnable parameters of each part of AGN's ``gate2``, ``(W_x, W_g, psi)``."""
    return check(answer, GATE_PARAMETERS)


def check_attention_gate(answer) -> Verdict:
    """Notebook 03: ``answer(f, g, gate)`` computes the coefficients alpha (N x 1 x h x w) of ``gate``."""
    import torch  # here, not at the top: notebooks 01-02 use these checkers without torch

    from ...models import AttentionGate  # the same: models loads torch

    torch.manual_seed(0)
    gate = AttentionGate(8, 16, 4).eval()
    f, g = torch.randn(2, 8, 12, 12), torch.randn(2, 16, 12, 12)
    with torch.no_grad():
        expected = gate(f, g)[1]
        pre = gate.psi(torch.relu(gate.W_g(g) + gate.W_x(f)))
        no_relu = torch.sigmoid(gate.psi(gate.W_g(g) + gate.W_x(f)))

    def same(v, t):
        return tuple(v.shape) == tuple(t.shape) and torch.allclose(v, t, atol=1e-5)

    exercise = Exercise(
        hint=(
            "alpha = sigmoid(psi(relu(W_g(g) + W_x(f)))): each of gate.W_x, gate.W_g, gate.psi is a module you "
            "can call on a tensor; torch.relu and torch.sigmoid do the rest."
        ),
        success="that is Eq. 2-3, exactly what AttentionGate.forward does.",
        cases=(Case((f, g, gate), expected),),
        read=lambda got, e: got.detach() if isinstance(got, torch.Tensor) else None,
        refused="expected a torch tensor, got {type}. {hint}",
        right=lambda v, e, a: same(v, e),
        mistakes=(
            Mistake(
                lambda v, e, a: tuple(v.shape) == tuple(f.shape),
                "you returned the gated feature f * alpha (8 channels); return alpha itself, one coefficient per "
                "pixel (N x 1 x h x w).",
            ),
            Mistake(lambda v, e, a: tuple(v.shape) != tuple(e.shape), "alpha should have shape {want}, got {have}."),
            Mistake(lambda v, e, a: same(v, pre), "you forgot the sigmoid: alpha must lie in (0, 1)."),
            Mistake(lambda v, e, a: same(v, no_relu), "you forgot the ReLU between the sum and psi."),
        ),
        otherwise="your alpha differs from the gate's (largest difference {difference:.3g}).",
        fields=lambda v, e, a: {
            "want": tuple(e.shape),
            "have": tuple(v.shape),
            "difference": float((v - e).abs().max()) if v.shape == e.shape else math.nan,
        },
    )
    with torch.no_grad():
        return check(answer, exercise)


def _seed_evidence() -> dict:
    """The numbers behind notebook 03's "is a 4-point gap evidence?" exercise, from the shipped results.json.

    The model whose seeds moved most leads the explanation: it is the one that shows the gap is noise.
    """
    from ...checkpoint import shipped_results  # here, not at the top: checkpoint loads torch

    results = shipped_results()
    accuracies = per_seed(results, models=("agn", "fcn"))
    spreads = {label: spread(accuracies[label].values()) for label in ("AGN", "FCN")}
    moved = {label: s["max"] - s["min"] for label, s in spreads.items()}
    noisy = max(moved, key=moved.get)  # ties: the AGN, the model of the claim
    other = next(label for label in moved if label != noisy)
    agn, fcn = spreads["AGN"], spreads["FCN"]
    n_images = results["runs"]["agn_seed0"]["accuracy"]["gt_centre"]["n_images"]
    per_image = 100 / n_images

    def listed(label):
        return ", ".join(f"{v:.0f}" for v in accuracies[label].values())

    versus = {1: "more than", 0: "as much as", -1: "less than"}
    return {
        "n_images": n_images,
        "per_image": f"{per_image:g}",
        "gap_images": f"{GAP_POINTS / per_image:g}",
        "noisy": noisy,
        "other": other,
        "noisy_scores": listed(noisy),
        "other_scores": listed(other),
        "noisy_sd": f"{spreads[noisy]['sd']:.1f}",
        "noisy_range": f"{moved[noisy]:.0f}",
        "other_range": f"{moved[other]:.0f}",
        "spreads": f"AGN {agn['min']:.0f}–{agn['max']:.0f}, FCN {fcn['min']:.0f}–{fcn['max']:.0f}",
        "seeds": ", ".join(str(seed) for seed in accuracies["AGN"]),
        "versus": versus[int(np.sign(round(moved[noisy] - GAP_POINTS, 6)))],
        "overlap": "overlap" if agn["min"] <= fcn["max"] and fcn["min"] <= agn["max"] else "do not overlap",
    }


GAP_POINTS = 4  #: the gap between two single runs that notebook 03's exercise asks about

_SEED_REASONS = (
    "{gap} points is {gap_images} images out of {n_images} (one image is {per_image} points). With nothing "
    "changed but the seed ({seeds}), the shipped reproduce run's {noisy} scored {noisy_scores}% (sd {noisy_sd} "
    "points): the same {noisy} recipe moved {noisy_range} points with the seed alone, {versus} the {gap}-point "
    "gap (the {other}: {other_scores}%, {other_range} points). The kit's rule (over_seeds.compare_runs) calls a "
    "gap beyond the spread only when every run of one model beats every run of the other; at J > 0.25 these "
    "seeds {overlap} ({spreads})."
)


def check_single_run_gap(answer) -> Verdict:
    """Notebook 03: is a 4-point gap between one AGN run and one FCN run evidence that attention helps? (True/False)

    The right answer is False; both the verdict and the "why" are worked out from the
    seeds of the shipped ``reproduce`` run (:func:`agn_lite.checkpoint.shipped_results`).
    """
    numbers = _seed_evidence() | {"gap": GAP_POINTS}
    reasons = _SEED_REASONS.format(**numbers)
    exercise = Exercise(
        hint=(
            "first turn the gap into test images (how many points is one image out of "
            f"{numbers['n_images']}?), then compare it with how far the same model moves between seeds (the "
            "table of 'One run is not a result')."
        ),
        success=f"a single pair of runs is not evidence. {reasons}",
        cases=(Case((), False),),
        read=lambda got, e: bool(got) if isinstance(got, (bool, np.bool_)) else None,
        refused="answer True (it is evidence) or False (it is not), got {got!r}.",
        right=lambda v, e, a: v == e,
        mistakes=(Mistake(lambda v, e, a: v, f"it is not evidence. {reasons}"),),
        function=False,
    )
    return check(answer, exercise)
