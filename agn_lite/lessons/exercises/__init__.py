"""Self-checks for the notebooks' exercises (notebooks 01-05).

Each ``check_*`` function takes your answer -- a number or a function, as the exercise
says -- prints either ``Correct!`` or what is wrong (with a hint), and returns a
:class:`~agn_lite.lessons.exercises.selfcheck.Verdict`, true exactly when the answer is right. An unfinished
exercise (``None``, ``...``, or a function that still raises ``NotImplementedError``) is
not an error: the checker prints a hint and the notebook carries on, so it always runs
top to bottom. Solutions: ``notebooks/solutions/``.

Each checker is a table (an :class:`~agn_lite.lessons.exercises.selfcheck.Exercise`): the cases, the right
answer, and the known mistakes with their messages; :func:`agn_lite.lessons.exercises.selfcheck.check`
runs them all the same way.
"""

from .attention_maps import ALPHA_INSIDE_OUTSIDE, check_alpha_inside_outside, check_gate_that_matters, real_alpha_means
from .grasp_maps import ANGLE_DECODING, WIDTH_ENCODING, check_angle_decoding, check_width_encoding
from .metric import IOU, IOU_EXERCISE, IS_CORRECT, check_iou, check_is_correct
from .networks import (
    GAP_POINTS,
    GATE2_PARTS,
    GATE_PARAMETERS,
    check_attention_gate,
    check_gate_parameters,
    check_single_run_gap,
)
from .representation import ANGLE_FROM_CORNERS, PIXEL_TO_CAMERA, check_angle_from_corners, check_pixel_to_camera

__all__ = [
    "ANGLE_FROM_CORNERS",
    "PIXEL_TO_CAMERA",
    "check_angle_from_corners",
    "check_pixel_to_camera",
    "ANGLE_DECODING",
    "WIDTH_ENCODING",
    "check_angle_decoding",
    "check_width_encoding",
    "GAP_POINTS",
    "GATE2_PARTS",
    "GATE_PARAMETERS",
    "check_attention_gate",
    "check_gate_parameters",
    "check_single_run_gap",
    "ALPHA_INSIDE_OUTSIDE",
    "check_alpha_inside_outside",
    "check_gate_that_matters",
    "real_alpha_means",
    "IOU",
    "IOU_EXERCISE",
    "IS_CORRECT",
    "check_iou",
    "check_is_correct",
]
