"""What the attention gates attend to: α inside the grasp labels versus elsewhere (notebook 04).

An AGN's gate multiplies every skip pixel by α in (0, 1). If the gates did what the
paper says -- focus on the object -- α would be higher on the labelled grasps than on
the background. :func:`alpha_statistics` measures exactly that, per gate, over a
dataset; ``reproduce`` reports it for every trained AGN and notebook 04 shows it.

torch is imported inside the two functions that run a network: the mask helpers here
also serve the lessons' explorers, which start without loading torch.
"""

from __future__ import annotations

import cv2
import numpy as np

from .. import checks
from ..grasp import GraspRectangle, polygon_mask

GATES = {1: "gate 1 (fine, H/4)", 2: "gate 2 (coarse, H/8)"}


def inside_mask(rectangles, shape) -> np.ndarray:
    """Pixels of ``shape`` inside any of ``rectangles`` (a boolean mask)."""
    mask = np.zeros(shape[:2], bool)
    for r in rectangles:
        mask |= polygon_mask(r.corners, shape)
    return mask


def alpha_mask(alpha: np.ndarray, rectangles, image_shape) -> np.ndarray:
    """The rectangles (in image pixels) on α's coarser grid: the cells more than half inside."""
    return (
        cv2.resize(
            inside_mask(rectangles, image_shape).astype(np.float32), alpha.shape[::-1], interpolation=cv2.INTER_AREA
        )
        > 0.5
    )


def rectangles_on_grid(rectangles, image_shape, grid_shape) -> list[GraspRectangle]:
    """``rectangles`` (in image pixels) moved onto a coarser grid of ``grid_shape``, an α map's.

    Pixel centres line up: a cell of α1 (H/4) covers 4 x 4 image pixels, so its centre
    sits at image pixel 4 j + 1.5, and x on the grid is ``(x + 0.5) * s - 0.5`` with
    ``s`` = grid width / image width (likewise y). Notebook 04's exercise 1 runs the
    student's function on real α with these.
    """
    sx, sy = grid_shape[1] / image_shape[1], grid_shape[0] / image_shape[0]
    scale, shift = np.array([sx, sy]), np.array([0.5 * sx - 0.5, 0.5 * sy - 0.5])
    return [GraspRectangle(np.asarray(r.corners, float) * scale + shift) for r in rectangles]


def alpha_inside_outside(alpha: np.ndarray, rectangles, image_shape) -> tuple[float, float]:
    """Mean α inside the rectangles and elsewhere, for one image (NaN when a side is empty)."""
    inside = alpha_mask(alpha, rectangles, image_shape)
    return (
        float(alpha[inside].mean()) if inside.any() else float("nan"),
        float(alpha[~inside].mean()) if (~inside).any() else float("nan"),
    )


def attention_maps(model, x) -> tuple[np.ndarray, dict]:
    """Run an AGN on one input (C x H x W); return ``(maps, {1: α1, 2: α2})`` as numpy arrays.

    The maps are the raw 4 x H x W output; each α is at its gate's resolution (H/4, H/8).
    Wrap the call in :func:`agn_lite.models.switch_gates` to see it with gates switched.
    Notebook 04.
    """
    checks.gated(model, "attention_maps: model")
    import torch  # noqa: PLC0415 (see the module docstring)

    with torch.inference_mode():
        maps, alphas = model(torch.as_tensor(x)[None], return_attention=True)
    return maps[0].numpy(), {k: a[0, 0].numpy() for k, a in alphas.items()}


def alpha_statistics(model, dataset, batch_size: int = 16) -> dict:
    """Mean α inside the positive labels and elsewhere, per gate, over every image of ``dataset``.

    Pixels are pooled over the images (each gate at its own resolution). Returns
    ``{"gate1": {"inside", "elsewhere", "ratio"}, "gate2": {...}}``; ratio > 1 means the
    gate passes more of the features where the grasps are. Used by ``reproduce`` and
    notebook 04. A model without gates returns ``{}``.
    """
    import torch  # noqa: PLC0415 (see the module docstring)

    if getattr(model, "gate1", None) is None:
        return {}
    model.eval()
    device = next(model.parameters()).device
    sums = {gate: np.zeros(4) for gate in (1, 2)}  # inside sum, inside count, elsewhere sum, elsewhere count
    for start in range(0, len(dataset), batch_size):
        items = [dataset[i] for i in range(start, min(start + batch_size, len(dataset)))]
        inputs = torch.stack([x for x, _, _ in items]).to(device)
        with torch.inference_mode():
            _, alphas = model(inputs, return_attention=True)
        for gate in (1, 2):
            for alpha, (x, _, corners) in zip(alphas[gate][:, 0].float().cpu().numpy(), items):
                inside = alpha_mask(alpha, [GraspRectangle(c) for c in corners.numpy()], x.shape[1:])
                sums[gate] += (alpha[inside].sum(), inside.sum(), alpha[~inside].sum(), (~inside).sum())
    result = {}
    for gate, (s_in, n_in, s_out, n_out) in sums.items():
        inside, elsewhere = s_in / max(n_in, 1), s_out / max(n_out, 1)
        result[f"gate{gate}"] = {
            "inside": float(inside),
            "elsewhere": float(elsewhere),
            "ratio": float(inside / elsewhere) if elsewhere > 0 else float("inf"),
        }
    return result
