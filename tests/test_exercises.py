"""The self-checks: right answers are "Correct!", wrong ones say what is wrong, unfinished ones give a hint."""

import math
import runpy
from pathlib import Path

import numpy as np
import pytest
import torch

from agn_lite.analysis.over_seeds import per_seed
from agn_lite.checkpoint import shipped_results
from agn_lite.grasp import polygon_mask, wrap_angle
from agn_lite.lessons import exercises
from agn_lite.lessons.exercises import selfcheck
from agn_lite.metrics import is_correct
from agn_lite.models import AGN, count_parameters

SOLUTIONS = Path(__file__).resolve().parents[1] / "notebooks" / "solutions"


def verdict(capsys, checker, answer):
    ok = checker(answer)
    out = capsys.readouterr().out
    return ok, out


def unfinished(*args):
    raise NotImplementedError


ALL_CHECKERS = [
    exercises.check_angle_from_corners,
    exercises.check_pixel_to_camera,
    exercises.check_angle_decoding,
    exercises.check_width_encoding,
    exercises.check_gate_parameters,
    exercises.check_attention_gate,
    exercises.check_alpha_inside_outside,
    exercises.check_iou,
    exercises.check_is_correct,
]


@pytest.mark.parametrize("checker", ALL_CHECKERS, ids=lambda c: c.__name__)
@pytest.mark.parametrize("answer", [None, unfinished], ids=["None", "NotImplementedError"])
def test_unfinished_answers_give_a_hint_not_an_error(capsys, checker, answer):
    if checker in (exercises.check_gate_parameters, exercises.check_iou) and answer is unfinished:
        answer = None  # these take a number
    ok, out = verdict(capsys, checker, answer)
    assert not ok and isinstance(ok, selfcheck.Verdict)
    assert "Not done yet" in out and "Hint:" in out
    assert "Correct!" not in out


def test_hints_stay_closed_until_clicked(capsys):
    hint = selfcheck.Hint("use np.arctan2 & halve")
    assert hint._repr_html_().startswith("<details><summary>") and "np.arctan2 &amp; halve" in hint._repr_html_()
    assert "<details" not in hint._repr_html_().split("</summary>")[0].split("<summary>")[1]  # the label only
    ok, out = verdict(capsys, exercises.check_angle_decoding, lambda s, c: 0.0)  # wrong: the hint is referred to
    assert not ok and "(see the hint below)" in out and "Hint: " in out and "Hint: " in ok.message


def test_a_crashing_answer_is_reported(capsys):
    ok, out = verdict(capsys, exercises.check_angle_from_corners, lambda corners: corners.nonexistent)
    assert not ok and "raised AttributeError" in out
    ok, out = verdict(capsys, exercises.check_width_encoding, 0.5)
    assert not ok and "expected a function, got float" in out


@pytest.mark.parametrize(
    "name", ["01_grasp_representation", "02_grasp_maps", "03_fcn_vs_attention", "04_attention_maps", "05_evaluation"]
)
def test_the_solutions_are_correct(capsys, name):
    runpy.run_path(str(SOLUTIONS / f"{name}.py"), run_name="__main__")
    out = capsys.readouterr().out
    # every check says Correct!; the other lines are numbers the discussions compute
    verdicts = [line for line in out.splitlines() if line.startswith(("Correct!", "Not "))]
    assert verdicts and all(line.startswith("Correct!") for line in verdicts), out


def test_angle_from_corners_explains_mistakes(capsys):
    def angle(corners, sign=-1, start=0, deg=False, wrap=True):
        (x0, y0), (x1, y1) = corners[start], corners[start + 1]
        a = math.atan2(sign * (y1 - y0), x1 - x0)
        a = float(wrap_angle(a)) if wrap else a
        return math.degrees(a) if deg else a

    assert verdict(capsys, exercises.check_angle_from_corners, angle) == (
        True,
        "Correct! the angle of p0 -> p1, counter-clockwise on screen.\n",
    )
    ok, out = verdict(capsys, exercises.check_angle_from_corners, lambda c: angle(c, sign=1))
    assert not ok and "sign is flipped" in out
    ok, out = verdict(capsys, exercises.check_angle_from_corners, lambda c: angle(c, start=1))
    assert not ok and "p1 -> p2" in out
    ok, out = verdict(capsys, exercises.check_angle_from_corners, lambda c: angle(c, deg=True))
    assert not ok and "degrees" in out
    ok, out = verdict(capsys, exercises.check_angle_from_corners, lambda c: angle(c, wrap=False))
    assert not ok and "wrap" in out


def test_pixel_to_camera_explains_mistakes(capsys):
    def back(u, v, z, K, times_depth=True, centre=True):
        fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
        cx, cy = (cx, cy) if centre else (0, 0)
        s = z if times_depth else 1
        return [(u - cx) * s / fx, (v - cy) * s / fy, z]

    assert verdict(capsys, exercises.check_pixel_to_camera, back)[0]
    ok, out = verdict(capsys, exercises.check_pixel_to_camera, lambda *a: back(*a, times_depth=False))
    assert not ok and "multiplied by the depth" in out
    ok, out = verdict(capsys, exercises.check_pixel_to_camera, lambda *a: back(*a, centre=False))
    assert not ok and "principal point" in out


def test_angle_decoding_and_width(capsys):
    assert verdict(capsys, exercises.check_angle_decoding, lambda c, s: 0.5 * np.arctan2(s, c))[0]
    ok, out = verdict(capsys, exercises.check_angle_decoding, lambda c, s: np.arctan2(s, c))
    assert not ok and "2 theta" in out
    ok, out = verdict(capsys, exercises.check_angle_decoding, lambda c, s: 0.5 * np.arctan(s / c))
    assert not ok and "arctan2" in out
    assert verdict(capsys, exercises.check_width_encoding, lambda w: np.clip(w / 150, 0, 1))[0]
    ok, out = verdict(capsys, exercises.check_width_encoding, lambda w: w / 150)
    assert not ok and "clip" in out


def test_notebook_02_checkers_also_try_whole_maps(capsys):
    """Issue 12: single numbers alone let math.atan2 and min(w / 150, 1) pass, though the maps are arrays."""
    ok, out = verdict(capsys, exercises.check_angle_decoding, lambda c, s: 0.5 * math.atan2(s, c))
    assert not ok and "raised TypeError on numpy arrays" in out and "use np.arctan2" in out
    ok, out = verdict(capsys, exercises.check_width_encoding, lambda w: min(w / 150, 1))
    assert not ok and "raised ValueError on numpy arrays" in out and "use np.clip" in out
    assert verdict(capsys, exercises.check_width_encoding, lambda w: np.clip(np.asarray(w) / 150, 0, 1).tolist())[0]

    def scalar_only(w):  # right on numbers, one number for a whole map
        return float(np.clip(w / 150, 0, 1)) if np.ndim(w) == 0 else 0.5

    ok, out = verdict(capsys, exercises.check_width_encoding, scalar_only)
    assert not ok and "arrays of shape (2, 3)" in out and "got float" in out

    def doubled_on_maps(c, s):  # a mistake only on maps is explained at its first wrong pixel
        return 0.5 * np.arctan2(s, c) if np.ndim(c) == 0 else np.arctan2(s, c)

    ok, out = verdict(capsys, exercises.check_angle_decoding, doubled_on_maps)
    assert not ok and "for theta = 45 deg you got 90 deg: that is 2 theta" in out
    ok, out = verdict(capsys, exercises.check_width_encoding, lambda w: np.asarray(w) / 150)
    assert not ok and "a 240 px opening gives 1.60: clip" in out


def test_an_answer_that_changes_its_inputs_cannot_spoil_the_cases(capsys):
    def spoiling(corners):
        (x0, y0), (x1, y1) = corners[:2]
        corners[:] = 0  # changes the array it was given
        return float(wrap_angle(math.atan2(-(y1 - y0), x1 - x0)))

    assert verdict(capsys, exercises.check_angle_from_corners, spoiling)[0]
    assert verdict(capsys, exercises.check_angle_from_corners, spoiling)[0]  # the cases are the same next time


def test_gate_parameters(capsys):
    gate = AGN().gate2
    parts = tuple(count_parameters(part) for part in (gate.W_x, gate.W_g, gate.psi))
    assert parts == exercises.GATE2_PARTS  # the checker's answer is the real network's
    assert verdict(capsys, exercises.check_gate_parameters, parts)[0]
    assert verdict(capsys, exercises.check_gate_parameters, list(parts))[0]
    for wrong, words in (
        ((200, 264, 9), "bias"),
        ((192, 256, 9), "W_g's biases"),
        ((192, 264, 8), "b_psi"),
        ((768, 264, 9), "not to g's 32"),
        ((264, 192, 9), "wrong order"),
        ((192, 264, 10), "psi not right"),
        ((192.5, 264, 9), "whole number"),
        (count_parameters(gate), "not their total"),
        ("many", "expected three whole numbers"),
    ):
        ok, out = verdict(capsys, exercises.check_gate_parameters, wrong)
        assert not ok and words in out, (wrong, out)


def test_attention_gate(capsys):
    def good(f, g, gate):
        return torch.sigmoid(gate.psi(torch.relu(gate.W_g(g) + gate.W_x(f))))

    assert verdict(capsys, exercises.check_attention_gate, good)[0]
    ok, out = verdict(
        capsys, exercises.check_attention_gate, lambda f, g, gate: gate.psi(torch.relu(gate.W_g(g) + gate.W_x(f)))
    )
    assert not ok and "sigmoid" in out
    ok, out = verdict(capsys, exercises.check_attention_gate, lambda f, g, gate: gate(f, g)[0])
    assert not ok and "f * alpha" in out


def test_alpha_inside_outside(capsys):
    def means(alpha, rectangles, first_only=False):
        mask = np.zeros(alpha.shape, bool)
        for r in rectangles[:1] if first_only else rectangles:
            mask |= polygon_mask(r.corners, alpha.shape)
        return alpha[mask].mean(), alpha[~mask].mean()

    assert verdict(capsys, exercises.check_alpha_inside_outside, means)[0]
    ok, out = verdict(capsys, exercises.check_alpha_inside_outside, lambda a, r: means(a, r)[::-1])
    assert not ok and "swapped" in out
    ok, out = verdict(capsys, exercises.check_alpha_inside_outside, lambda a, r: means(a, r, first_only=True))
    assert not ok and "ANY" in out


class PaintedAlpha(torch.nn.Module):
    """Stands in for an AGN: alpha is the input's first channel (1 on the painted label, 0 elsewhere),
    pooled onto each gate's grid, so a right function must find inside ~1 and elsewhere ~0."""

    gate1 = gate2 = torch.nn.Identity()  # it has gates, as far as the lesson helpers' checks go

    def forward(self, x, return_attention=False):
        a = x[:, :1]
        return x, {2: torch.nn.functional.avg_pool2d(a, 8), 1: torch.nn.functional.avg_pool2d(a, 4)}


def painted_data():
    from types import SimpleNamespace

    from agn_lite.grasp import Grasp

    truths = [[Grasp(150, 120, 0.4, 60, 30).to_rectangle()]]
    x = np.zeros((3, 224, 224), np.float32)
    x[0] = polygon_mask(truths[0][0].corners, (224, 224))
    return SimpleNamespace(images=[np.zeros((224, 224, 3), np.uint8)], inputs=[x], truths=truths)


def test_alpha_inside_outside_then_runs_on_real_alpha(capsys):
    def means(alpha, rectangles):
        mask = np.zeros(alpha.shape, bool)
        for r in rectangles:
            mask |= polygon_mask(r.corners, alpha.shape)
        return alpha[mask].mean(), alpha[~mask].mean()

    data = painted_data()
    ok = exercises.check_alpha_inside_outside(means, {"painted": PaintedAlpha()}, data)
    out = capsys.readouterr().out
    assert ok and out.startswith("Correct! on this made-up map inside > outside, as built")
    assert "passes more where the grasps are" not in out.split("\n")[0]  # no claim about real gates from made-up data
    rows = exercises.real_alpha_means(means, {"painted": PaintedAlpha()}, data)
    assert [(label, gate, shape) for label, gate, shape, _, _ in rows] == [
        ("painted", 1, (56, 56)),
        ("painted", 2, (28, 28)),
    ]
    for _, _, _, inside, outside in rows:  # the labels were moved onto each gate's grid: they cover the paint
        assert inside > 0.8 and outside < 0.05
    assert "painted  1 (56x56)" in out and "ratio = inside / elsewhere" in out and ok.message.endswith("below 1 less.")
    # a wrong function prints no real numbers, a function that fails on the real maps is told so
    ok = exercises.check_alpha_inside_outside(lambda a, r: means(a, r)[::-1], {"painted": PaintedAlpha()}, data)
    assert not ok and "real alpha" not in capsys.readouterr().out
    calls = []

    def fails_on_real_maps(alpha, rectangles):
        calls.append(alpha.shape)
        if alpha.shape == (56, 56):
            raise ValueError("boom")
        return means(alpha, rectangles)

    ok = exercises.check_alpha_inside_outside(fails_on_real_maps, {"painted": PaintedAlpha()}, data)
    assert ok and "On the real alpha maps your function raised ValueError: boom" in capsys.readouterr().out


def test_iou(capsys):
    a, b = exercises.IOU_EXERCISE
    from agn_lite.metrics import iou

    assert iou(a, b) == pytest.approx(0.5)  # the exercise's answer is right
    assert verdict(capsys, exercises.check_iou, 0.5)[0]
    for wrong, words in ((2 / 3, "one box's area"), (1 / 3, "twice"), (50, "fraction"), (0.1, "not it")):
        ok, out = verdict(capsys, exercises.check_iou, wrong)
        assert not ok and words in out


def test_is_correct_checker_agrees_with_the_metric(capsys):
    for _, (pred, truths, jaccard, tol), expected in exercises.metric._metric_cases():
        assert is_correct(pred, truths, jaccard, tol) == expected
    assert verdict(capsys, exercises.check_is_correct, lambda p, t, j, a: is_correct(p, t, j, a))[0]
    ok, out = verdict(capsys, exercises.check_is_correct, lambda p, t, j, a: is_correct(p, t, j - 1e-9, a) or False)
    assert not ok and "exactly 0.25" in out
    # testing the two conditions on different ground truths is the classic mistake
    from agn_lite.metrics import angle_difference, iou

    def separate(pred, truths, jaccard, tol):
        return any(iou(pred, g) > jaccard for g in truths) and any(
            math.degrees(angle_difference(pred.angle, g.angle)) <= tol for g in truths
        )

    ok, out = verdict(capsys, exercises.check_is_correct, separate)
    assert not ok and "no single ground truth" in out


def test_single_run_gap_explains_with_the_shipped_seeds(capsys):
    ok, out = verdict(capsys, exercises.check_single_run_gap, False)
    assert ok and out.startswith("Correct!")
    # the shipped reproduce run's seeds (weights/reproduce_results.json), not numbers written into the checker
    results = shipped_results()
    seeds = per_seed(results, models=("agn", "fcn"))
    moved = {label: max(s.values()) - min(s.values()) for label, s in seeds.items()}
    noisy = max(moved, key=moved.get)
    other = next(label for label in moved if label != noisy)
    n_images = results["split"]["n_test"]
    assert f"is {4 / (100 / n_images):g} images out of {n_images}" in out
    # it leads with the model whose seeds moved most: that is the convincing figure
    assert f"the same {noisy} recipe moved {moved[noisy]:.0f} points" in out
    assert out.index(", ".join(f"{v:.0f}" for v in seeds[noisy].values())) < out.index(
        ", ".join(f"{v:.0f}" for v in seeds[other].values())
    )
    ok, out = verdict(capsys, exercises.check_single_run_gap, True)
    assert not ok and "it is not evidence" in out and "2 images out of 50" in out
    ok, out = verdict(capsys, exercises.check_single_run_gap, "no")
    assert not ok and "answer True (it is evidence) or False (it is not)" in out
    ok, out = verdict(capsys, exercises.check_single_run_gap, None)
    assert not ok and "Not done yet" in out and "Hint:" in out


def test_gate_that_matters_reads_its_answer_from_the_ablation_table(capsys):
    from agn_lite.lessons.examples import GATE_ABLATIONS

    accuracy = {"attend": 96.0, (1,): 52.0, (2,): 32.0}  # the shipped AGN's (notebook 04, section 5)
    rows = [
        [label, accuracy.get(gates, accuracy["attend"]) if mode != "mean" else 80.0, 92.0]
        for label, mode, gates in GATE_ABLATIONS
    ]
    ok, out = verdict(capsys, lambda a: exercises.check_gate_that_matters(a, rows), 2)
    assert ok and "gate 2 costs more: as trained 96%, gate 1 off 52%, gate 2 off 32%" in out and "dec3" in out
    ok, out = verdict(capsys, lambda a: exercises.check_gate_that_matters(a, rows), 1)
    assert not ok and "on the whole test split gate 2 costs more" in out
    for wrong in (True, "2", 3):
        ok, out = verdict(capsys, lambda a: exercises.check_gate_that_matters(a, rows), wrong)
        assert not ok and "answer 1 (gate 1, fine) or 2 (gate 2, coarse)" in out
    ok, out = verdict(capsys, lambda a: exercises.check_gate_that_matters(a, rows), None)
    assert not ok and "Not done yet" in out
    ok, out = verdict(capsys, lambda a: exercises.check_gate_that_matters(a, rows, column=2), 1)
    assert ok and "both cost the same here" in out  # a tie (the α-supervised AGN): either answer
    swapped = [[r[0], {52.0: 32.0, 32.0: 52.0}.get(r[1], r[1]), r[2]] for r in rows]
    ok, out = verdict(capsys, lambda a: exercises.check_gate_that_matters(a, swapped), 1)
    assert ok and "this checkpoint needs gate 1 more" in out  # another checkpoint: the table decides
