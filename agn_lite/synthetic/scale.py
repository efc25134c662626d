"""The sizes every part of the scene shares: the image, a pixel on the table, the gripper."""

IMAGE_WIDTH, IMAGE_HEIGHT = 640, 480
#: Size of one pixel on the table, in metres (a Kinect at ~1.1 m): turns pixel sizes
#: into object heights for the depth image and the shading.
METRES_PER_PIXEL = 0.0015
#: The gripper's maximum opening in pixels: positives' openings never exceed it
#: (the kit scales widths by 150 px, so every positive stays well inside that scale).
MAX_OPENING = 100.0


def metres(px):
    """A size in pixels on the table, in metres (e.g. how tall a pen ``px`` wide stands)."""
    return px * METRES_PER_PIXEL
