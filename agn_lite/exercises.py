"""Self-checks for the notebooks' exercises (notebooks 01-05).

Each ``check_*`` function takes your answer -- a number or a function, as the exercise
says -- prints either ``Correct!`` or what is wrong (with a hint), and returns a
:class:`Verdict`, true exactly when the answer is right. An unfinished exercise (``None``, ``...``, or a function that still
raises ``NotImplementedError``) is not an error: the checker prints a hint and the
notebook carries on, so it always runs top to bottom. Solutions: ``notebooks/solutions/``.
"""

from __future__ import annotations

import math

import numpy as np

from .grasp import Grasp, wrap_angle

CORRECT = "Correct!"


class Verdict:
    """What a checker returns: true when the answer is correct. The message is already printed,
    so a notebook cell ending with a check shows nothing more (no stray ``False``)."""

    __hash__ = None

    def __init__(self, ok: bool, message: str):
        self.ok, self.message = bool(ok), message

    def __bool__(self) -> bool:
        return self.ok

    def __eq__(self, other):
        return self.ok == other if isinstance(other, bool) else NotImplemented

    def __repr__(self) -> str:
        return f"Verdict({self.ok}, {self.message!r})"

    def _ipython_display_(self):
        pass


class _Unfinished(Exception):
    pass


def _report(ok: bool, message: str) -> Verdict:
    text = f"{CORRECT} {message}" if ok else f"Not quite: {message}"
    print(text)
    return Verdict(ok, text)


def _unfinished(hint: str) -> Verdict:
    text = ("Not done yet: replace `raise NotImplementedError` (or None) with your answer and run the cell again.\n"
            f"Hint: {hint}")
    print(text)
    return Verdict(False, text)


def _call(answer, *args):
    """Call the student's function; unfinished work raises _Unfinished, other errors are reported."""
    try:
        return answer(*args)
    except NotImplementedError:
        raise _Unfinished from None


def _is_unfinished(answer) -> Verdict:
    return answer is None or answer is Ellipsis or answer is NotImplemented


def _number(value):
    try:
        return float(np.asarray(value, dtype=float).reshape(()))
    except (TypeError, ValueError):
        return None


def _run_cases(answer, hint, cases, describe):
    """Shared driver: ``cases`` yields (args, expected); ``describe(args, got, expected)`` -> None if fine,
    else the explanation. Returns the checker's verdict."""
    if _is_unfinished(answer):
        return _unfinished(hint)
    if not callable(answer):
        return _report(False, f"expected a function, got {type(answer).__name__}. {hint}")
    try:
        for args, expected in cases:
            got = _call(answer, *args)
            problem = describe(args, got, expected)
            if problem:
                return _report(False, problem)
    except _Unfinished:
        return _unfinished(hint)
    except Exception as e:  # the student's code failed: say how, do not crash the notebook
        return _report(False, f"your function raised {type(e).__name__}: {e}. {hint}")
    return None


# --- notebook 01 ------------------------------------------------------------------------

_ANGLE_HINT = ("the angle of the edge p0 -> p1 (the opening) is atan2(-dy, dx): the minus because image y "
               "points down; wrap it into [-pi/2, pi/2) with agn_lite.grasp.wrap_angle.")


def check_angle_from_corners(answer) -> Verdict:
    """Notebook 01: ``answer(corners)`` returns a rectangle's grasp angle (radians) from its (4, 2) corners."""
    angles = np.radians([0.0, 25.0, -40.0, 65.0, 89.0, -89.0])
    cases = [((Grasp(320, 240, a, 60, 25).to_rectangle().corners.copy(),), float(wrap_angle(a))) for a in angles]
    # the same rectangles listed from p2: p0 -> p1 now points the other way (theta + pi, the same grasp)
    cases += [((np.roll(Grasp(320, 240, a, 60, 25).to_rectangle().corners, 2, axis=0),), float(wrap_angle(a)))
              for a in np.radians([30.0, -70.0])]

    def describe(args, got, expected):
        value = _number(got)
        if value is None:
            return f"expected one number (radians), got {type(got).__name__}. {_ANGLE_HINT}"
        deg, true = math.degrees(value), math.degrees(expected)
        if abs(math.degrees(float(wrap_angle(value - expected)))) < 0.5:
            if not -90 <= deg < 90:
                return (f"{deg:.1f} deg is the right grasp, but angles are kept in [-90, 90) deg "
                        f"(theta and theta + pi are one grasp): wrap it with agn_lite.grasp.wrap_angle.")
            return None
        if abs(float(wrap_angle(math.radians(value) - expected))) < 1e-3:
            return "you returned degrees; the kit works in radians (use math.atan2, not math.degrees)."
        if abs(math.degrees(float(wrap_angle(value + expected)))) < 0.5:
            return (f"for a grasp at {true:.0f} deg you got {deg:.0f} deg: the sign is flipped. Image y points "
                    f"down, so counter-clockwise on screen is atan2(-dy, dx).")
        if abs(abs(math.degrees(float(wrap_angle(value - expected)))) - 90) < 0.5:
            return (f"for a grasp at {true:.0f} deg you got {deg:.0f} deg, 90 deg off: you measured the jaw "
                    f"(p1 -> p2). The opening direction is the edge p0 -> p1.")
        return f"for a grasp at {true:.0f} deg you got {deg:.1f} deg. {_ANGLE_HINT}"

    verdict = _run_cases(answer, _ANGLE_HINT, cases, describe)
    return verdict if verdict is not None else _report(True, "the angle of p0 -> p1, counter-clockwise on screen.")


_PINHOLE_HINT = ("X = (u - cx) * z / fx, Y = (v - cy) * z / fy, Z = z, with fx = K[0, 0], fy = K[1, 1], "
                 "cx = K[0, 2], cy = K[1, 2].")


def check_pixel_to_camera(answer) -> Verdict:
    """Notebook 01: ``answer(u, v, depth, K)`` back-projects a pixel to ``[X, Y, Z]`` in metres."""
    from .camera import intrinsics, pixel_to_camera

    K = intrinsics(600.0, 520.0, 310.0, 250.0)
    cases = [((u, v, z, K), pixel_to_camera(u, v, z, K)) for u, v, z in ((400, 300, 1.0), (100, 420, 0.75),
                                                                         (310, 250, 1.2))]

    def describe(args, got, expected):
        try:
            value = np.asarray(got, dtype=float).reshape(3)
        except (TypeError, ValueError):
            return f"expected 3 numbers [X, Y, Z], got {got!r}. {_PINHOLE_HINT}"
        if np.allclose(value, expected, atol=1e-6):
            return None
        u, v, z, _ = args
        if np.allclose(value[:2] * z, expected[:2], atol=1e-6):
            return f"pixel ({u}, {v}) at {z} m: X and Y must be multiplied by the depth z. {_PINHOLE_HINT}"
        if np.allclose(value[:2], expected[1::-1], atol=1e-6):
            return "X and Y are swapped: u is the column (x), v the row (y)."
        if np.allclose(value[:2], [(u - 310) * z / 520, (v - 250) * z / 600], atol=1e-6):
            return "fx and fy are swapped: X uses fx = K[0, 0], Y uses fy = K[1, 1]."
        if np.allclose(value[:2], [u * z / 600, v * z / 520], atol=1e-6):
            return "measure u and v from the principal point: subtract cx and cy first."
        return f"pixel ({u}, {v}) at {z} m should be {np.round(expected, 4).tolist()}, got {np.round(value, 4).tolist()}."

    verdict = _run_cases(answer, _PINHOLE_HINT, cases, describe)
    return verdict if verdict is not None else _report(True, "that is the pinhole back-projection t_CI of Eq. 1.")


# --- notebook 02 ------------------------------------------------------------------------

_DECODE_HINT = "theta = 0.5 * atan2(sin 2theta, cos 2theta): use np.arctan2 (it keeps the quadrant), then halve."


def check_angle_decoding(answer) -> Verdict:
    """Notebook 02: ``answer(cos2, sin2)`` turns the encoded angle back into theta (radians, [-pi/2, pi/2))."""
    thetas = np.radians([0.0, 30.0, 60.0, 89.0, -89.0, -45.0, -10.0])
    cases = [((float(np.cos(2 * t)), float(np.sin(2 * t))), float(t)) for t in thetas]

    def describe(args, got, expected):
        value = _number(got)
        if value is None:
            return f"expected one number, got {type(got).__name__}. {_DECODE_HINT}"
        if abs(value - expected) < 1e-4:
            return None
        true, deg = math.degrees(expected), math.degrees(value)
        if abs(value - 2 * expected) < 1e-4 or abs(float(wrap_angle(value / 2 - expected))) < 1e-4:
            return f"for theta = {true:.0f} deg you got {deg:.0f} deg: that is 2 theta. Halve it."
        if abs(float(wrap_angle(value - expected))) < 1e-4:
            return f"for theta = {true:.0f} deg you got {deg:.0f} deg: right grasp, but keep it in [-90, 90) deg."
        return f"for theta = {true:.0f} deg you got {deg:.1f} deg. {_DECODE_HINT}"

    verdict = _run_cases(answer, _DECODE_HINT, cases, describe)
    return verdict if verdict is not None else _report(
        True, "atan2 sees both sin and cos, so every angle in [-90, 90) deg comes back.")


_WIDTH_HINT = "divide the opening in pixels by agn_lite.maps.WIDTH_SCALE (150 px) and clip to [0, 1] (np.clip)."


def check_width_encoding(answer) -> Verdict:
    """Notebook 02: ``answer(width_px)`` returns the width target, ``width / 150`` clipped to [0, 1]."""
    cases = [((w,), min(max(w / 150.0, 0.0), 1.0)) for w in (0.0, 30.0, 75.0, 150.0, 240.0)]

    def describe(args, got, expected):
        value = _number(got)
        if value is None:
            return f"expected one number, got {type(got).__name__}. {_WIDTH_HINT}"
        if abs(value - expected) < 1e-6:
            return None
        (w,) = args
        if abs(value - w / 150.0) < 1e-6:
            return f"a {w:.0f} px opening gives {value:.2f}: clip the target to [0, 1] (the maps' range)."
        return f"a {w:.0f} px opening should give {expected:.3f}, got {value:.3f}. {_WIDTH_HINT}"

    verdict = _run_cases(answer, _WIDTH_HINT, cases, describe)
    return verdict if verdict is not None else _report(True, "widths are learned as width / 150, in [0, 1].")


# --- notebook 03 ------------------------------------------------------------------------


def check_gate_parameters(answer) -> Verdict:
    """Notebook 03: the number of learnable parameters of AGN's ``gate2`` (f: 24 channels, g: 32, 8 intermediate)."""
    hint = ("W_x is a 1x1 conv 24 -> 8 without bias, W_g a 1x1 conv 32 -> 8 with bias, psi a 1x1 conv 8 -> 1 "
            "with bias. A 1x1 conv cin -> cout has cin * cout weights (+ cout biases).")
    if _is_unfinished(answer):
        return _unfinished(hint)
    value = _number(answer)
    if value is None:
        return _report(False, f"expected a whole number, got {answer!r}. {hint}")
    if value == 465:
        return _report(True, "24*8 (W_x) + 32*8 + 8 (W_g) + 8*1 + 1 (psi) = 465 parameters.")
    known = {473: "you gave W_x a bias; in the paper's gate W_x has none (W_g's bias covers both).",
             456: "you forgot the biases of W_g (8) and psi (1).",
             457: "you forgot W_g's biases (8).",
             464: "you forgot psi's bias b_psi (1).",
             337: "that is gate1 (f has 16 channels and g 24 there); the question is about gate2.",
             802: "that is both gates together; the question is about gate2 alone."}
    return _report(False, known.get(int(value), f"{int(value)} is not it. {hint}") if value.is_integer()
                   else f"a parameter count is a whole number. {hint}")


_GATE_HINT = ("alpha = sigmoid(psi(relu(W_g(g) + W_x(f)))): each of gate.W_x, gate.W_g, gate.psi is a module you "
              "can call on a tensor; torch.relu and torch.sigmoid do the rest.")


def check_attention_gate(answer) -> Verdict:
    """Notebook 03: ``answer(f, g, gate)`` computes the coefficients alpha (N x 1 x h x w) of ``gate``."""
    import torch

    from .models import AttentionGate

    torch.manual_seed(0)
    gate = AttentionGate(8, 16, 4).eval()
    f, g = torch.randn(2, 8, 12, 12), torch.randn(2, 16, 12, 12)
    with torch.no_grad():
        expected = gate(f, g)[1]
        pre = gate.psi(torch.relu(gate.W_g(g) + gate.W_x(f)))
        no_relu = torch.sigmoid(gate.psi(gate.W_g(g) + gate.W_x(f)))

    def describe(args, got, expected):
        if not isinstance(got, torch.Tensor):
            return f"expected a torch tensor, got {type(got).__name__}. {_GATE_HINT}"
        got = got.detach()
        if tuple(got.shape) != tuple(expected.shape):
            if tuple(got.shape) == tuple(f.shape):
                return ("you returned the gated feature f * alpha (8 channels); return alpha itself, "
                        "one coefficient per pixel (N x 1 x h x w).")
            return f"alpha should have shape {tuple(expected.shape)}, got {tuple(got.shape)}."
        if torch.allclose(got, expected, atol=1e-5):
            return None
        if torch.allclose(got, pre, atol=1e-5):
            return "you forgot the sigmoid: alpha must lie in (0, 1)."
        if torch.allclose(got, no_relu, atol=1e-5):
            return "you forgot the ReLU between the sum and psi."
        return f"your alpha differs from the gate's (largest difference {float((got - expected).abs().max()):.3g})."

    with torch.no_grad():
        verdict = _run_cases(answer, _GATE_HINT, [((f, g, gate), expected)], describe)
    return verdict if verdict is not None else _report(True, "that is Eq. 2-3, exactly what AttentionGate.forward does.")


# --- notebook 04 ------------------------------------------------------------------------

_INSIDE_HINT = ("build one boolean mask of the pixels inside any rectangle (agn_lite.maps.polygon_mask(r.corners, "
                "alpha.shape), combined with |), then alpha[mask].mean() and alpha[~mask].mean().")


def check_alpha_inside_outside(answer) -> Verdict:
    """Notebook 04: ``answer(alpha, rectangles)`` returns (mean alpha inside any rectangle, mean alpha outside)."""
    from .maps import polygon_mask

    rng = np.random.default_rng(3)
    alpha = rng.uniform(0, 1, (64, 64)).astype(np.float32)
    rectangles = [Grasp(20, 24, 0.3, 20, 10).to_rectangle(), Grasp(44, 40, -0.9, 24, 12).to_rectangle()]
    mask = polygon_mask(rectangles[0].corners, alpha.shape) | polygon_mask(rectangles[1].corners, alpha.shape)
    alpha[mask] = np.clip(alpha[mask] + 0.4, 0, 1)
    expected = (float(alpha[mask].mean()), float(alpha[~mask].mean()))
    only_first = polygon_mask(rectangles[0].corners, alpha.shape)

    def describe(args, got, expected):
        try:
            inside, outside = (float(v) for v in got)
        except (TypeError, ValueError):
            return f"expected two numbers (inside, outside), got {got!r}. {_INSIDE_HINT}"
        if np.allclose([inside, outside], expected, atol=1e-4):
            return None
        if np.allclose([outside, inside], expected, atol=1e-4):
            return "inside and outside are swapped."
        if abs(inside - float(alpha[only_first].mean())) < 1e-4:
            return "you used only the first rectangle: a pixel is inside when it is inside ANY of them."
        return (f"expected inside {expected[0]:.3f} and outside {expected[1]:.3f}, got {inside:.3f} and "
                f"{outside:.3f}. {_INSIDE_HINT}")

    verdict = _run_cases(answer, _INSIDE_HINT, [((alpha.copy(), rectangles), expected)], describe)
    return verdict if verdict is not None else _report(True, "the gate passes more where the grasps are.")


# --- notebook 05 ------------------------------------------------------------------------

#: The two rectangles of notebook 05's IoU exercise: 60 x 30 px boxes, the second 20 px to the right.
IOU_EXERCISE = (Grasp(100, 100, 0.0, 60, 30).to_rectangle(), Grasp(120, 100, 0.0, 60, 30).to_rectangle())


def check_iou(answer) -> Verdict:
    """Notebook 05: the Jaccard index of the two rectangles in :data:`IOU_EXERCISE`, worked out by hand."""
    hint = "both boxes are 60 x 30 px; they overlap on 40 x 30 px. IoU = overlap / (area A + area B - overlap)."
    if _is_unfinished(answer):
        return _unfinished(hint)
    value = _number(answer)
    if value is None:
        return _report(False, f"expected a number, got {answer!r}. {hint}")
    if abs(value - 0.5) < 0.01:
        return _report(True, "1200 / (1800 + 1800 - 1200) = 0.5.")
    if abs(value - 2 / 3) < 0.01:
        return _report(False, "1200 / 1800 divides by one box's area; the union is both areas minus the overlap.")
    if abs(value - 1 / 3) < 0.01:
        return _report(False, "1200 / 3600 counts the overlap twice in the denominator: subtract it once.")
    if abs(value - 50) < 1:
        return _report(False, "give the IoU as a fraction (0 to 1), not a percentage.")
    return _report(False, f"{value:.3f} is not it. {hint}")


_METRIC_HINT = ("for each ground truth compute iou(pred, gt) and the angle difference modulo pi "
                "(agn_lite.metrics.angle_difference, in radians); the image is correct if ONE ground truth has "
                "IoU > jaccard AND angle difference <= the tolerance.")


def _metric_cases():
    box = lambda x, angle_deg=0.0: Grasp(x, 100, math.radians(angle_deg), 60, 30).to_rectangle()  # noqa: E731
    return [
        ("a perfect match", (box(100), [box(100)], 0.25, 30.0), True),
        ("an IoU of exactly 0.25 (it must be strictly greater)", (box(136), [box(100)], 0.25, 30.0), False),
        ("a 40 deg angle error with a 30 deg tolerance", (box(100, 40), [box(100)], 0.25, 30.0), False),
        ("prediction at 89 deg, ground truth at -89 deg (2 deg apart modulo 180)",
         (box(100, 89), [box(100, -89)], 0.25, 30.0), True),
        ("one ground truth overlapping but turned 60 deg, another aligned but far away: no single ground "
         "truth passes both tests", (box(100), [box(100, 60), box(200)], 0.25, 30.0), False),
        ("the second of two ground truths matching", (box(100), [box(300), box(105)], 0.25, 30.0), True),
        ("no ground truth at all", (box(100), [], 0.25, 30.0), False),
        ("a stricter Jaccard threshold of 0.6 with IoU 0.5", (box(120), [box(100)], 0.6, 30.0), False),
    ]


def check_is_correct(answer) -> Verdict:
    """Notebook 05: ``answer(pred, truths, jaccard, angle_tol_deg)`` implements the rectangle metric (a bool)."""
    cases = _metric_cases()

    def describe(args, got, expected):
        if not isinstance(got, (bool, np.bool_)):
            return f"return True or False, got {type(got).__name__}."
        if bool(got) != expected:
            name = next(n for n, a, e in cases if a is args)
            return f"for {name} the answer is {expected}, yours is {bool(got)}."
        return None

    verdict = _run_cases(answer, _METRIC_HINT, [(args, expected) for _, args, expected in cases], describe)
    return verdict if verdict is not None else _report(True, "your metric agrees with agn_lite.metrics.is_correct on "
                                                             "every edge case.")
