"""Self-checks: notebook 04."""

from __future__ import annotations

import math

import numpy as np

from ...analysis.alpha import attention_maps, rectangles_on_grid
from ...grasp import Grasp, polygon_mask
from .selfcheck import Case, Exercise, Mistake, Verdict, check, read_pair


def _alpha_case() -> Case:
    """A random 64 x 64 alpha, raised inside two rectangles, and the two means the answer should return."""
    alpha = np.random.default_rng(3).uniform(0, 1, (64, 64)).astype(np.float32)
    rectangles = [Grasp(20, 24, 0.3, 20, 10).to_rectangle(), Grasp(44, 40, -0.9, 24, 12).to_rectangle()]
    mask = polygon_mask(rectangles[0].corners, alpha.shape) | polygon_mask(rectangles[1].corners, alpha.shape)
    alpha[mask] = np.clip(alpha[mask] + 0.4, 0, 1)
    return Case((alpha, rectangles), (float(alpha[mask].mean()), float(alpha[~mask].mean())))


def _first_only(alpha, rectangles) -> float:
    """Mean alpha inside the first rectangle alone."""
    return float(alpha[polygon_mask(rectangles[0].corners, alpha.shape)].mean())


ALPHA_INSIDE_OUTSIDE = Exercise(
    hint=(
        "build one boolean mask of the pixels inside any rectangle (agn_lite.grasp.polygon_mask(r.corners, "
        "alpha.shape), combined with |), then alpha[mask].mean() and alpha[~mask].mean()."
    ),
    success="on this made-up map inside > outside, as built: it was raised by 0.4 inside the rectangles.",
    cases=(_alpha_case(),),
    read=read_pair,
    refused="expected two numbers (inside, outside), got {got!r}. {hint}",
    right=lambda v, e, a: np.allclose(v, e, atol=1e-4),
    mistakes=(
        Mistake(lambda v, e, a: np.allclose(v[::-1], e, atol=1e-4), "inside and outside are swapped."),
        Mistake(
            lambda v, e, a: abs(v[0] - _first_only(*a)) < 1e-4,
            "you used only the first rectangle: a pixel is inside when it is inside ANY of them.",
        ),
    ),
    otherwise=(
        "expected inside {expected[0]:.3f} and outside {expected[1]:.3f}, got {value[0]:.3f} and {value[1]:.3f}. {hint}"
    ),
)


def real_alpha_means(answer, models: dict, data) -> list[tuple[str, int, tuple, float, float]]:
    """``answer(alpha, rectangles)`` run on the real α of trained gates: one row per model and gate.

    For each ``{label: AGN}`` of ``models`` and each image of ``data`` (from
    :func:`agn_lite.lessons.examples.collect`), both gates' α with the labels moved onto their
    grid (:func:`agn_lite.analysis.alpha.rectangles_on_grid`); a row is ``(label, gate, α's
    shape, mean inside, mean elsewhere)``, the answer's per-image means averaged over the
    images (NaN ones skipped). Notebook 04, exercise 1.
    """

    sums = {(label, gate): [] for label in models for gate in (1, 2)}
    shapes = {}
    for label, model in models.items():
        for x, image, truths in zip(data.inputs, data.images, data.truths):
            for gate, alpha in attention_maps(model, x)[1].items():
                shapes[gate] = alpha.shape
                got = answer(alpha.copy(), rectangles_on_grid(truths, image.shape, alpha.shape))
                pair = read_pair(got)
                if pair is None:
                    raise TypeError(f"expected two numbers (inside, outside), got {got!r}")
                sums[label, gate].append(pair)
    rows = []
    for (label, gate), pairs in sums.items():
        inside, outside = np.nanmean(np.array(pairs, float), axis=0) if pairs else (math.nan, math.nan)
        rows.append((label, gate, shapes.get(gate, ()), float(inside), float(outside)))
    return rows


def _real_alpha_text(rows, n_images: int) -> str:
    width = max(len(label) for label, *_ in rows) + 2
    lines = [
        f"Your function on the real alpha of {n_images} test images (the labels moved onto each gate's grid):",
        f"{'':{width}}{'gate':18}{'inside':>8}{'elsewhere':>11}{'ratio':>8}",
    ]
    for label, gate, shape, inside, outside in rows:
        grid = f"{gate} ({shape[1]}x{shape[0]})" if shape else str(gate)
        ratio = inside / outside if outside > 0 else math.nan
        lines.append(f"{label:{width}}{grid:18}{inside:8.2f}{outside:11.2f}{ratio:8.2f}")
    lines.append("ratio = inside / elsewhere: above 1 the gate passes more where the grasps are, below 1 less.")
    return "\n".join(lines)


def check_alpha_inside_outside(answer, models: dict | None = None, data=None) -> Verdict:
    """Notebook 04: ``answer(alpha, rectangles)`` returns (mean alpha inside any rectangle, mean alpha outside).

    Checked on a made-up map first. When it is right and ``models`` (``{label: AGN}``)
    and ``data`` (:func:`agn_lite.lessons.examples.collect`) are given, the same function then
    runs on those models' real α (:func:`real_alpha_means`) and the numbers are printed,
    with no verdict on them: they are the lesson's finding, not the student's mistake.
    """
    verdict = check(answer, ALPHA_INSIDE_OUTSIDE)
    if not verdict or not models:
        return verdict
    try:
        text = _real_alpha_text(real_alpha_means(answer, models, data), len(data.images))
    except Exception as e:  # noqa: BLE001 -- the student's code failed on real maps: say how, keep the verdict
        text = f"On the real alpha maps your function raised {type(e).__name__}: {e}"
    print(text)
    return Verdict(True, f"{verdict.message}\n{text}")


_OFF_ROWS = {1: "gate 1 off", 2: "gate 2 off"}  # how examples.gate_ablations labels its rows


def _gate_off_accuracies(ablations, column: int) -> tuple[float, dict]:
    """(accuracy as trained, {gate: accuracy with that gate off}) from :func:`examples.gate_ablations`'s rows."""
    trained = ablations[0][column]
    off = {gate: next(r[column] for r in ablations if r[0].startswith(label)) for gate, label in _OFF_ROWS.items()}
    return float(trained), {gate: float(v) for gate, v in off.items()}


def check_gate_that_matters(answer, ablations, column: int = 1) -> Verdict:
    """Notebook 04, exercise 2: which gate, switched off (α := 1), costs the AGN more accuracy (1 or 2)?

    ``ablations`` is :func:`agn_lite.lessons.examples.gate_ablations`'s table (section 5 of the
    notebook, over the whole test split); ``column`` picks its model (1: the first, the
    paper's AGN). The right answer is read from that table, not written into the checker,
    so it holds for whatever checkpoint the notebook loaded; a tie accepts either gate.
    """
    trained, off = _gate_off_accuracies(ablations, column)
    worse = min(off, key=off.get)
    numbers = (
        f"as trained {trained:.0f}%, gate 1 off {off[1]:.0f}%, gate 2 off {off[2]:.0f}% "
        f"(section 5's table, every test image)"
    )
    why = (  # the structural reason, when the table agrees with it (another checkpoint may not)
        "Gate 2 sits deeper: its gated features go through dec3, and dec3's output, upsampled, is g2, the gating "
        "signal of gate 1. Switching gate 2 off changes alpha1 too, so both skips change; gate 1 off changes only "
        "the last one. (One image's 'changed by up to' can point the other way: that is the map's largest "
        "change at one pixel, not whether the best grasp survives.)"
        if worse == 2
        else "Gate 2 sits deeper (dec3's output is gate 1's gating signal), yet this checkpoint needs gate 1 more."
    )
    tie = off[1] == off[2]
    exercise = Exercise(
        hint=(
            "follow gate 2's output through AGN.forward (agn_lite/models.py): where does dec3's output go? "
            "Then read the rows 'gate 1 off' and 'gate 2 off' of section 5's table."
        ),
        success=(f"both cost the same here: {numbers}." if tie else f"gate {worse} costs more: {numbers}. " + why),
        cases=(Case((), worse),),
        read=lambda got, e: (
            int(got) if isinstance(got, (int, np.integer)) and not isinstance(got, bool) and got in (1, 2) else None
        ),
        refused="answer 1 (gate 1, fine) or 2 (gate 2, coarse), got {got!r}.",
        right=lambda v, e, a: tie or v == e,
        mistakes=(
            Mistake(
                lambda v, e, a: True,
                f"on the whole test split gate {worse} costs more: {numbers}. Hint: follow gate 2's output "
                "through AGN.forward: where does dec3's output go?",
            ),
        ),
        function=False,
    )
    return check(answer, exercise)
