"""Self-checks for the notebooks' exercises (notebooks 01-05).

Each ``check_*`` function takes your answer -- a number or a function, as the exercise
says -- prints either ``Correct!`` or what is wrong (with a hint), and returns a
:class:`~agn_lite.selfcheck.Verdict`, true exactly when the answer is right. An unfinished
exercise (``None``, ``...``, or a function that still raises ``NotImplementedError``) is
not an error: the checker prints a hint and the notebook carries on, so it always runs
top to bottom. Solutions: ``notebooks/solutions/``.

Each checker is a table (an :class:`~agn_lite.selfcheck.Exercise`): the cases, the right
answer, and the known mistakes with their messages; :func:`agn_lite.selfcheck.check`
runs them all the same way.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from .camera import intrinsics, pixel_to_camera
from .grasp import Grasp, polygon_mask, wrap_angle
from .selfcheck import Case, Exercise, Mistake, Verdict, check, first_wrong, read_pair


def _turn_deg(radians) -> float:
    """How far apart two grasp angles are, modulo 180 deg, for an angle difference in radians."""
    return abs(math.degrees(float(wrap_angle(radians))))


# --- notebook 01 ------------------------------------------------------------------------


def _corners(angle: float, shift: int = 0) -> np.ndarray:
    """A 60 x 25 px rectangle at ``angle``; ``shift`` 2 lists it from p2 (p0 -> p1 then points the other way)."""
    return np.roll(Grasp(320, 240, angle, 60, 25).to_rectangle().corners, shift, axis=0)


ANGLE_FROM_CORNERS = Exercise(
    hint=(
        "the angle of the edge p0 -> p1 (the opening) is atan2(-dy, dx): the minus because image y "
        "points down; wrap it into [-pi/2, pi/2) with agn_lite.grasp.wrap_angle."
    ),
    success="the angle of p0 -> p1, counter-clockwise on screen.",
    cases=tuple(
        Case((_corners(a, shift),), float(wrap_angle(a)))
        for shift, degrees in ((0, (0.0, 25.0, -40.0, 65.0, 89.0, -89.0)), (2, (30.0, -70.0)))
        for a in np.radians(degrees)
    ),
    refused="expected one number (radians), got {type}. {hint}",
    right=lambda v, e, a: _turn_deg(v - e) < 0.5 and -90 <= math.degrees(v) < 90,
    mistakes=(
        Mistake(
            lambda v, e, a: _turn_deg(v - e) < 0.5,
            "{deg:.1f} deg is the right grasp, but angles are kept in [-90, 90) deg (theta and theta + pi are one "
            "grasp): wrap it with agn_lite.grasp.wrap_angle.",
        ),
        Mistake(
            lambda v, e, a: abs(float(wrap_angle(math.radians(v) - e))) < 1e-3,
            "you returned degrees; the kit works in radians (use math.atan2, not math.degrees).",
        ),
        Mistake(
            lambda v, e, a: _turn_deg(v + e) < 0.5,
            "for a grasp at {true:.0f} deg you got {deg:.0f} deg: the sign is flipped. Image y points down, so "
            "counter-clockwise on screen is atan2(-dy, dx).",
        ),
        Mistake(
            lambda v, e, a: abs(_turn_deg(v - e) - 90) < 0.5,
            "for a grasp at {true:.0f} deg you got {deg:.0f} deg, 90 deg off: you measured the jaw (p1 -> p2). "
            "The opening direction is the edge p0 -> p1.",
        ),
    ),
    otherwise="for a grasp at {true:.0f} deg you got {deg:.1f} deg. {hint}",
    fields=lambda v, e, a: {"deg": math.degrees(v), "true": math.degrees(e)},
)


def check_angle_from_corners(answer) -> Verdict:
    """Notebook 01: ``answer(corners)`` returns a rectangle's grasp angle (radians) from its (4, 2) corners."""
    return check(answer, ANGLE_FROM_CORNERS)


_K = intrinsics(600.0, 520.0, 310.0, 250.0)


def _xy(v, *xy) -> bool:
    return np.allclose(v[:2], xy, atol=1e-6)


PIXEL_TO_CAMERA = Exercise(
    hint=(
        "X = (u - cx) * z / fx, Y = (v - cy) * z / fy, Z = z, with fx = K[0, 0], fy = K[1, 1], "
        "cx = K[0, 2], cy = K[1, 2]."
    ),
    success="that is the pinhole back-projection t_CI of Eq. 1.",
    cases=tuple(
        Case((u, v, z, _K), pixel_to_camera(u, v, z, _K))
        for u, v, z in ((400, 300, 1.0), (100, 420, 0.75), (310, 250, 1.2))
    ),
    refused="expected 3 numbers [X, Y, Z], got {got!r}. {hint}",
    right=lambda v, e, a: np.allclose(v, e, atol=1e-6),
    mistakes=(  # args (u, v, z, K); fx = K[0, 0], fy = K[1, 1], cx = K[0, 2], cy = K[1, 2]
        Mistake(
            lambda v, e, a: _xy(v * a[2], *e[:2]),
            "pixel ({u}, {v}) at {z} m: X and Y must be multiplied by the depth z. {hint}",
        ),
        Mistake(lambda v, e, a: _xy(v, e[1], e[0]), "X and Y are swapped: u is the column (x), v the row (y)."),
        Mistake(
            lambda v, e, a: _xy(v, (a[0] - a[3][0, 2]) * a[2] / a[3][1, 1], (a[1] - a[3][1, 2]) * a[2] / a[3][0, 0]),
            "fx and fy are swapped: X uses fx = K[0, 0], Y uses fy = K[1, 1].",
        ),
        Mistake(
            lambda v, e, a: _xy(v, a[0] * a[2] / a[3][0, 0], a[1] * a[2] / a[3][1, 1]),
            "measure u and v from the principal point: subtract cx and cy first.",
        ),
    ),
    otherwise="pixel ({u}, {v}) at {z} m should be {want}, got {have}.",
    fields=lambda v, e, a: dict(zip("uvz", a), want=np.round(e, 4).tolist(), have=np.round(v, 4).tolist()),
)


def check_pixel_to_camera(answer) -> Verdict:
    """Notebook 01: ``answer(u, v, depth, K)`` back-projects a pixel to ``[X, Y, Z]`` in metres."""
    return check(answer, PIXEL_TO_CAMERA)


# --- notebook 02 ------------------------------------------------------------------------
# Both checkers try single numbers first (their mistakes are easiest to explain there),
# then whole maps: a function built on math.atan2 or min/max works on one number only.

_MAP_THETAS = np.radians([[0.0, 45.0, -60.0], [80.0, -80.0, 15.0]])


def _on_maps(use: str) -> dict:
    """The messages of the array case of the two checkers of notebook 02."""
    return {
        "refused": "given whole maps (arrays of shape {shape}), return an array of that shape, one value per "
        "pixel; got {type}. {hint}",
        "raised": "your function works on single numbers but raised {error_type} on numpy arrays ({error}). The "
        f"maps are whole arrays: use {use}.",
    }


ANGLE_DECODING = Exercise(
    hint="theta = 0.5 * atan2(sin 2theta, cos 2theta): use np.arctan2 (it keeps the quadrant), then halve.",
    success="atan2 sees both sin and cos, so every angle in [-90, 90) deg comes back.",
    cases=(
        *(
            Case((float(np.cos(2 * t)), float(np.sin(2 * t))), float(t))
            for t in np.radians([0.0, 30.0, 60.0, 89.0, -89.0, -45.0, -10.0])
        ),
        Case(
            (np.cos(2 * _MAP_THETAS), np.sin(2 * _MAP_THETAS)),
            _MAP_THETAS,
            **_on_maps("np.arctan2, which works elementwise (math.atan2 takes one number)"),
        ),
    ),
    refused="expected one number, got {type}. {hint}",
    right=lambda v, e, a: np.all(np.abs(v - e) < 1e-4),
    mistakes=(
        Mistake(
            lambda v, e, a: np.all((np.abs(v - 2 * e) < 1e-4) | (np.abs(wrap_angle(v / 2 - e)) < 1e-4)),
            "for theta = {true:.0f} deg you got {deg:.0f} deg: that is 2 theta. Halve it.",
        ),
        Mistake(
            lambda v, e, a: np.all(np.abs(wrap_angle(v - e)) < 1e-4),
            "for theta = {true:.0f} deg you got {deg:.0f} deg: right grasp, but keep it in [-90, 90) deg.",
        ),
    ),
    otherwise="for theta = {true:.0f} deg you got {deg:.1f} deg. {hint}",
    fields=lambda v, e, a: first_wrong(v, e, 1e-4, true=np.degrees(e), deg=np.degrees(v)),
)


def check_angle_decoding(answer) -> Verdict:
    """Notebook 02: ``answer(cos2, sin2)`` decodes theta (radians, [-pi/2, pi/2)), from numbers or whole maps."""
    return check(answer, ANGLE_DECODING)


_MAP_WIDTHS = np.array([[0.0, 30.0, 75.0], [150.0, 240.0, 12.0]])

WIDTH_ENCODING = Exercise(
    hint="divide the opening in pixels by agn_lite.maps.WIDTH_SCALE (150 px) and clip to [0, 1] (np.clip).",
    success="widths are learned as width / 150, in [0, 1].",
    cases=(
        *(Case((w,), min(max(w / 150.0, 0.0), 1.0)) for w in (0.0, 30.0, 75.0, 150.0, 240.0)),
        Case(
            (_MAP_WIDTHS,),
            np.clip(_MAP_WIDTHS / 150.0, 0.0, 1.0),
            **_on_maps("np.clip, which works elementwise (min, max and if compare one number)"),
        ),
    ),
    refused="expected one number, got {type}. {hint}",
    right=lambda v, e, a: np.all(np.abs(v - e) < 1e-6),
    mistakes=(
        Mistake(
            lambda v, e, a: np.all(np.abs(v - a[0] / 150.0) < 1e-6),
            "a {w:.0f} px opening gives {value:.2f}: clip the target to [0, 1] (the maps' range).",
        ),
    ),
    otherwise="a {w:.0f} px opening should give {expected:.3f}, got {value:.3f}. {hint}",
    fields=lambda v, e, a: first_wrong(v, e, 1e-6, w=a[0], value=v, expected=e),
)


def check_width_encoding(answer) -> Verdict:
    """Notebook 02: ``answer(width_px)`` returns ``width / 150`` clipped to [0, 1], for numbers or whole maps."""
    return check(answer, WIDTH_ENCODING)


# --- notebook 03 ------------------------------------------------------------------------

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

    from .models import AttentionGate  # the same: models loads torch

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
    from .checkpoint import shipped_results  # here, not at the top: checkpoint loads torch
    from .evaluate import per_seed, spread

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
    "gap. The kit's rule (evaluate.compare_runs) calls a gap beyond the spread only when every "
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


# --- notebook 04 ------------------------------------------------------------------------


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
    from .attention import attention_maps, rectangles_on_grid  # here: attention_maps loads torch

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


# --- notebook 05 ------------------------------------------------------------------------

#: The two rectangles of notebook 05's IoU exercise: 60 x 30 px boxes, the second 20 px to the right.
IOU_EXERCISE = (Grasp(100, 100, 0.0, 60, 30).to_rectangle(), Grasp(120, 100, 0.0, 60, 30).to_rectangle())

IOU = Exercise(
    hint="both boxes are 60 x 30 px; they overlap on 40 x 30 px. IoU = overlap / (area A + area B - overlap).",
    success="1200 / (1800 + 1800 - 1200) = 0.5.",
    cases=(Case((), 0.5),),
    refused="expected a number, got {got!r}. {hint}",
    right=lambda v, e, a: abs(v - e) < 0.01,
    mistakes=(
        Mistake(
            lambda v, e, a: abs(v - 2 / 3) < 0.01,
            "1200 / 1800 divides by one box's area; the union is both areas minus the overlap.",
        ),
        Mistake(
            lambda v, e, a: abs(v - 1 / 3) < 0.01,
            "1200 / 3600 counts the overlap twice in the denominator: subtract it once.",
        ),
        Mistake(lambda v, e, a: abs(v - 50) < 1, "give the IoU as a fraction (0 to 1), not a percentage."),
    ),
    otherwise="{value:.3f} is not it. {hint}",
    function=False,
)


def check_iou(answer) -> Verdict:
    """Notebook 05: the Jaccard index of the two rectangles in :data:`IOU_EXERCISE`, worked out by hand."""
    return check(answer, IOU)


def _metric_cases():
    """``(name, (pred, truths, jaccard, angle_tol_deg), expected)``: the rectangle metric's edge cases."""
    box = lambda x, angle_deg=0.0: Grasp(x, 100, math.radians(angle_deg), 60, 30).to_rectangle()
    return [
        ("a perfect match", (box(100), [box(100)], 0.25, 30.0), True),
        ("an IoU of exactly 0.25 (it must be strictly greater)", (box(136), [box(100)], 0.25, 30.0), False),
        ("a 40 deg angle error with a 30 deg tolerance", (box(100, 40), [box(100)], 0.25, 30.0), False),
        (
            "prediction at 89 deg, ground truth at -89 deg (2 deg apart modulo 180)",
            (box(100, 89), [box(100, -89)], 0.25, 30.0),
            True,
        ),
        (
            (
                "one ground truth overlapping but turned 60 deg, another aligned but far away: no single ground "
                "truth passes both tests"
            ),
            (box(100), [box(100, 60), box(200)], 0.25, 30.0),
            False,
        ),
        ("the second of two ground truths matching", (box(100), [box(300), box(105)], 0.25, 30.0), True),
        ("no ground truth at all", (box(100), [], 0.25, 30.0), False),
        ("a stricter Jaccard threshold of 0.6 with IoU 0.5", (box(120), [box(100)], 0.6, 30.0), False),
    ]


IS_CORRECT = Exercise(
    hint=(
        "for each ground truth compute iou(pred, gt) and the angle difference modulo pi "
        "(agn_lite.metrics.angle_difference, in radians); the image is correct if ONE ground truth has "
        "IoU > jaccard AND angle difference <= the tolerance."
    ),
    success="your metric agrees with agn_lite.metrics.is_correct on every edge case.",
    cases=tuple(Case(args, expected, name) for name, args, expected in _metric_cases()),
    read=lambda got, e: bool(got) if isinstance(got, (bool, np.bool_)) else None,
    refused="return True or False, got {type}.",
    right=lambda v, e, a: v == e,
    otherwise="for {name} the answer is {expected}, yours is {value}.",
)


def check_is_correct(answer) -> Verdict:
    """Notebook 05: ``answer(pred, truths, jaccard, angle_tol_deg)`` implements the rectangle metric (a bool)."""
    return check(answer, IS_CORRECT)
