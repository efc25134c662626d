"""Self-checks: notebook 04."""

from __future__ import annotations

import math

import numpy as np

from ..attention import attention_maps, rectangles_on_grid
from ..grasp import Grasp, polygon_mask
from ..selfcheck import Case, Exercise, Mistake, Verdict, check, read_pair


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
    :func:`agn_lite.lesson_data.collect`), both gates' α with the labels moved onto their
    grid (:func:`agn_lite.attention.rectangles_on_grid`); a row is ``(label, gate, α's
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
    and ``data`` (:func:`agn_lite.lesson_data.collect`) are given, the same function then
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
