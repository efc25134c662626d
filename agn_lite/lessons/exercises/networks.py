"""Self-checks: notebook 03."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from ...analysis.over_seeds import per_seed, spread
from .selfcheck import Case, Exercise, Mistake, Verdict, check

_GATE2_COUNTS = {  # known wrong counts
    473: "you gave W_x a bias; in the paper's gate W_x has none (W_g's bias covers both).",
    456: "you forgot the biases of W_g (8) and psi (1).",
    457: "you forgot W_g's biases (8).",
    464: "you forgot psi's bias b_psi (1).",
    337: "that is gate1 (f has 16 channels and g 24 there); the question is about gate2.",
    802: "that is both gates together; the question is about gate2 alone.",
}


def _equals(count: int) -> Callable:
    return lambda v, e, a: v == count


GATE_PARAMETERS = Exercise(
    hint=(
        "W_x is a 1x1 conv 24 -> 8 without bias, W_g a 1x1 conv 32 -> 8 with bias, psi a 1x1 conv 8 -> 1 "
        "with bias. A 1x1 conv cin -> cout has cin * cout weights (+ cout biases)."
    ),
    success="24*8 (W_x) + 32*8 + 8 (W_g) + 8*1 + 1 (psi) = 465 parameters.",
    cases=(Case((), 465),),
    refused="expected a whole number, got {got!r}. {hint}",
    right=lambda v, e, a: v == e,
    mistakes=(
        Mistake(lambda v, e, a: not v.is_integer(), "a parameter count is a whole number. {hint}"),
        *(Mistake(_equals(count), message) for count, message in _GATE2_COUNTS.items()),
    ),
    otherwise="{count} is not it. {hint}",
    fields=lambda v, e, a: {"count": int(v) if v.is_integer() else v},
    function=False,
)


def check_gate_parameters(answer) -> Verdict:
    """Notebook 03: the number of learnable parameters of AGN's ``gate2`` (f: 24 channels, g: 32, 8 intermediate)."""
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
    """The numbers behind notebook 03's "is a 4-point gap evidence?" exercise, from the shipped results.json."""
    from ...checkpoint import shipped_results  # here, not at the top: checkpoint loads torch

    results = shipped_results()
    accuracies = per_seed(results, models=("agn", "fcn"))
    agn, fcn = (spread(accuracies[m].values()) for m in ("AGN", "FCN"))
    n_images = results["runs"]["agn_seed0"]["accuracy"]["gt_centre"]["n_images"]
    per_image = 100 / n_images

    def listed(label):
        return ", ".join(f"{v:.0f}" for v in accuracies[label].values())

    return {
        "n_images": n_images,
        "per_image": f"{per_image:g}",
        "gap_images": f"{GAP_POINTS / per_image:g}",
        "agn": listed("AGN"),
        "fcn": listed("FCN"),
        "agn_sd": f"{agn['sd']:.1f}",
        "agn_range": f"{agn['max'] - agn['min']:.0f}",
        "spreads": f"AGN {agn['min']:.0f}–{agn['max']:.0f}, FCN {fcn['min']:.0f}–{fcn['max']:.0f}",
        "seeds": ", ".join(str(seed) for seed in accuracies["AGN"]),
        "versus": "more than" if agn["max"] - agn["min"] > GAP_POINTS else "not more than",
        "overlap": "overlap" if agn["min"] <= fcn["max"] and fcn["min"] <= agn["max"] else "do not overlap",
    }


GAP_POINTS = 4  #: the gap between two single runs that notebook 03's exercise asks about

_SEED_REASONS = (
    "{gap} points is {gap_images} images out of {n_images} (one image is {per_image} points). With nothing "
    "changed but the seed ({seeds}), the shipped reproduce run's AGN scored {agn}% (sd {agn_sd} points) and "
    "its FCN {fcn}%: the same AGN recipe moved {agn_range} points with the seed alone, {versus} the {gap}-point "
    "gap. The kit's rule (over_seeds.compare_runs) calls a gap beyond the spread only when every "
    "run of one model beats every run of the other; at J > 0.25 these seeds {overlap} ({spreads})."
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
