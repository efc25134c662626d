"""A small Cornell-like grasping dataset, generated on the spot (notebooks 02 and 03).

The real Cornell Grasping Dataset cannot ship with the kit, so the kit ships this
deterministic generator of a stand-in set in **exactly the Cornell file format**.
Notebook 02 (``02_grasp_maps.ipynb``) introduces it and turns its rectangles into grasp
maps; notebook 03 trains on it. Everything that reads Cornell reads this set unchanged,
and everything that works on this set works on a real Cornell download (see
``data/README.md``).

What a scene looks like (imitating Cornell's rig, seen obliquely from above):

* a light, slightly textured board with faint marks, a white panel at the back, carpet
  and some clutter at the image borders, soft uneven lighting and a slight camera blur; the rig
  stays put for :data:`SESSION_LENGTH` consecutive images, then moves a little;
* one household object somewhere in the central region, in any rotation, with
  shading from its height profile, a little texture, a soft shadow and, for tall
  objects, the front face that Cornell's oblique camera sees.

Everything is drawn with OpenCV polygons (anti-aliased) and blurs: no 3D engine.

Object families (each object -- shape, colour, size -- is generated once and shown in
2-5 images at different poses, as Cornell shows each object ~3.7 times):

``long``    pens, markers, screwdrivers, remote controls: grasped across the shaft
            (or the shaft of a screwdriver) at several points along it.
``box``     printed boxes lying on one of their faces: across the short side at
            several points, and across the long side too when it fits the gripper.
``round``   cans, jars (seen from above: the lid), balls: across the diameter at
            several angles.
``ring``    tape rolls and mugs: across the rim wall (one jaw in the hole), across a
            mug's handle, across a small roll's diameter.
``angled``  L- and T-shaped tools (Allen keys, brackets, hammers, spatulas): across
            each arm, away from the joint where a jaw would hit the other arm.

Labels follow a labeller's physics: a positive closes the gripper across a part
narrower than the maximum opening (:data:`MAX_OPENING` px), centred on it, with the
opening a little wider than the part, so both jaws land on free space; this is checked
against the rendered height map. Every such grasp is labelled, at fixed spacing along
each part (as Jacquard labels every feasible grasp), so a network can learn the labels
and a perfect one scores 100% (:func:`agn_lite.evaluate.label_ceiling` measures it).
Negatives (0-4 per image) are the classic mistakes: jaws closing along the long axis or
diagonally onto the object, an opening narrower than the part, a rectangle off the
object, an opening too wide for the gripper.

Depth is a table plane (about 1.1 m away, tilted as in the real files) minus the
object's height, with sensor noise and a few small NaN / 0 holes (``load_depth`` fills
them), stored as float32 metres quantised to 1/512 m (about 2 mm, like a Kinect at 1 m).

Everything is a function of ``(seed, image index)`` only: the same seed gives
byte-identical files, and image k is the same whatever ``n`` is. :func:`ensure_dataset`
is the kit's default data folder: it generates :data:`DEFAULT_N` images there on first use
(the file layout: :mod:`.dataset`).

The modules, in the order an image is made:

========================  ==============================================================
:mod:`.streams`           random streams of ``(seed, key)``; which object each image shows
:mod:`.objects`           each object's identity: families, subtypes and their builders
:mod:`.colours`           the materials' colours
:mod:`.shapes`            each subtype's parts and graspable sections in one image
:mod:`.parts`             the vocabulary of shapes: parts, bars, discs, walls
:mod:`.geometry`          polygons and their anti-aliased coverage
:mod:`.render`            an object's layer (colour, height, gloss) and its shading
:mod:`.rig`               the board, panel and clutter of a recording session
:mod:`.labels`            the labeller: positives and negatives
:mod:`.sensor`            the depth sensor's noise, quantisation and holes
:mod:`.scene`             one image put together (:func:`render_scene`)
:mod:`.dataset`           the files on disk, and the default data folder
:mod:`.scale`             the image size, the table's pixel size, the gripper's opening
========================  ==============================================================
"""

from ..environment import DATA_ENV_VAR as ENV_VAR
from ..environment import default_data_dir
from .dataset import (
    DEFAULT_N,
    FIRST_ID,
    GENERATOR_VERSION,
    MARKER_NAME,
    ensure_dataset,
    generate_dataset,
    read_marker,
    sample_id,
)
from .objects import FAMILIES
from .rig import SESSION_LENGTH
from .scale import IMAGE_HEIGHT, IMAGE_WIDTH, MAX_OPENING, METRES_PER_PIXEL
from .scene import Scene, render_scene
from .streams import object_of_image

__all__ = [
    "DEFAULT_N",
    "ENV_VAR",
    "FAMILIES",
    "FIRST_ID",
    "GENERATOR_VERSION",
    "IMAGE_HEIGHT",
    "IMAGE_WIDTH",
    "MARKER_NAME",
    "MAX_OPENING",
    "METRES_PER_PIXEL",
    "SESSION_LENGTH",
    "Scene",
    "default_data_dir",
    "ensure_dataset",
    "generate_dataset",
    "object_of_image",
    "read_marker",
    "render_scene",
    "sample_id",
]
