"""Test helper: write small Cornell-format samples whose labels are visible in the image."""

import cv2
import numpy as np

from agn_lite.grasp import save_cornell_rectangles


def write_sample(folder, sample_id, grasps, size=(480, 640), depth=True):
    """A grey image with each grasp's rectangle painted white (so tests can see where the labels went)."""
    rgb = np.full((*size, 3), 90, np.uint8)
    rects = [g.to_rectangle() for g in grasps]
    for r in rects:
        cv2.fillPoly(rgb, [np.round(r.corners).astype(np.int32)], (255, 255, 255))
    cv2.imwrite(str(folder / f"pcd{sample_id}r.png"), rgb)
    save_cornell_rectangles(folder / f"pcd{sample_id}cpos.txt", rects)
    if depth:
        cv2.imwrite(str(folder / f"pcd{sample_id}d.tiff"), np.full(size, 0.6, np.float32))
