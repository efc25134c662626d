"""From Cornell-format samples to training tensors: preprocessing, crops, augmentation.

Splits of the samples are in :mod:`agn_lite.splits`.

Introduced in notebook 02 (crops and augmentation) and used by notebook 03 (training).

* :func:`preprocess` -- the ONE function that turns an RGB (and/or depth) image into
  the network's input. Training, evaluation and ``predict`` on a new image all call
  it, so they cannot drift apart (GR-ConvNet normalises depth differently at
  inference than in training: a known bug this avoids).
* :class:`GraspDataset` -- a square crop of each sample (224 px by default, at the
  image's own scale, so widths stay in the original pixels), its 4 target maps and
  its ground-truth rectangles in the crop's pixel frame. With ``augment=True`` one
  random affine transform (rotation, zoom, shift) moves image, depth and rectangles
  together, and the maps are drawn from the moved rectangles, so they stay exact.

Crop centring (``crop=``):

* ``"gt_centre"`` -- the standard protocol of GG-CNN and GR-ConvNet: the crop is centred
  on the mean of the ground-truth corners, at test time too. The network is thus
  told where the object is: this **leaks the label position** and flatters accuracy.
* ``"image_centre"`` -- the honest alternative: the crop is centred on the image.
* ``"full"`` (evaluation only) -- no crop: the whole image as ``predict`` and the
  instructor page see it, shrunk to the networks' scale (:func:`~agn_lite.images.shrink_for_network`),
  any size, the labels moved with it.
"""

from __future__ import annotations

import math
import warnings
from collections import Counter
from dataclasses import dataclass

import cv2
import numpy as np
import shapely.geometry
import torch

from .cornell import CornellSample, load_images
from .errors import InputError
from .grasp import describe_dropped, load_cornell_rectangles, transform_points
from .images import HEADER_BYTES, image_size, shrink_for_network
from .maps import draw_maps, encode

INPUT_CHANNELS = {"rgb": 3, "depth": 1, "rgbd": 4}  # input mode -> channels of the network input


def input_channels(input: str) -> int:
    """The network input's channels for input mode ``input``; an unknown mode is an InputError."""
    if input not in INPUT_CHANNELS:
        raise InputError(f"unknown input mode {input!r}; choose one of {', '.join(INPUT_CHANNELS)}")
    return INPUT_CHANNELS[input]


CROPS = ("gt_centre", "image_centre")  # what training crops; evaluation may also score the whole image
FULL = "full"
EVAL_CROPS = (*CROPS, FULL)


def preprocess(rgb: np.ndarray | None = None, depth: np.ndarray | None = None, input: str = "rgb") -> np.ndarray:
    """Normalise an image into the network's input, a float32 array C x H x W.

    * RGB: H x W x 3 integers 0..255 (uint8, as images are read), scaled to [0, 1],
      minus the image's own mean (one scalar), as in GG-CNN. A grayscale H x W image
      is used as three equal channels. Floats are refused: 0..1 and 0..255 cannot be
      told apart reliably, so convert explicitly (``(image * 255).astype(np.uint8)``).
    * Depth: H x W metres, finite (holes filled, as :func:`~agn_lite.cornell.load_depth`
      does), minus its own mean, clipped to [-1, 1] (the object's relief).
    * ``input="rgbd"`` stacks the channels as R, G, B, D; both images must have one size.

    Anything else raises :class:`~agn_lite.errors.InputError`.
    Introduced in notebook 02; the dataset, the evaluation and ``predict`` all use it.
    """
    input_channels(input)
    channels = []
    if input in ("rgb", "rgbd"):
        if rgb is None:
            raise InputError(f"input={input!r} needs an RGB image")
        # channels first while still 8-bit (cheap), then one float pass: this runs for every training crop
        image = np.ascontiguousarray(_rgb_array(rgb).transpose(2, 0, 1), dtype=np.float32)
        image *= np.float32(1 / 255)
        image -= image.mean()
        channels.append(image)
    if input in ("depth", "rgbd"):
        if depth is None:
            raise InputError(f"input={input!r} needs a depth image (pcdXXXXd.tiff)")
        d = _depth_array(depth)
        channels.append(np.clip(d - d.mean(), -1.0, 1.0)[None])
    if len(channels) == 2 and channels[0].shape[1:] != channels[1].shape[1:]:
        (_, h, w), (_, hd, wd) = channels[0].shape, channels[1].shape
        raise InputError(f"the RGB image is {w}x{h} but the depth image is {wd}x{hd}: they must have the same size")
    return channels[0] if len(channels) == 1 else np.concatenate(channels)


def _rgb_array(rgb) -> np.ndarray:
    """``rgb`` as an H x W x 3 integer array of 0..255, or an InputError saying what it is instead."""
    image = np.asarray(rgb)
    if image.ndim == 3 and image.shape[2] == 1:
        image = image[..., 0]
    if image.ndim == 2:  # grayscale: the same value in R, G and B
        image = np.stack([image] * 3, axis=-1)
    if image.ndim != 3 or image.shape[2] != 3 or image.size == 0:
        raise InputError(f"expected an RGB image of shape H x W x 3 (or a grayscale H x W), got shape {image.shape}")
    if image.dtype.kind not in "ui":
        hint = " (for values in 0..1 pass (image * 255).astype(np.uint8))" if image.dtype.kind == "f" else ""
        raise InputError(f"expected RGB values as integers 0..255 (uint8), got {image.dtype}{hint}")
    if image.dtype != np.uint8 and (image.min() < 0 or image.max() > 255):
        raise InputError(f"expected RGB values 0..255, got {image.min()}..{image.max()}")
    return image


def _depth_array(depth) -> np.ndarray:
    """``depth`` as an H x W float32 array of finite values, or an InputError saying what it is instead."""
    d = np.asarray(depth)
    if d.ndim == 3 and d.shape[2] == 1:
        d = d[..., 0]
    if d.ndim != 2 or d.size == 0 or d.dtype.kind not in "uif":
        raise InputError(f"expected a depth image of H x W numbers (metres), got {d.dtype} of shape {d.shape}")
    d = d.astype(np.float32)
    if not np.isfinite(d).all():
        raise InputError(
            "the depth image has NaN or infinite pixels: fill its holes first (agn_lite.cornell.load_depth does)"
        )
    return d


@dataclass(frozen=True)
class Augmentation:
    """Ranges of the random training transform (the paper: random crop, zoom, rotation).

    Rotation is any angle in [-max_rotation, max_rotation]; zoom multiplies the image by
    a factor drawn log-uniformly in [1 / max_zoom, max_zoom]; the crop centre moves by
    up to ``max_shift`` pixels in x and y. Zoom stays near 1 because widths are
    learned in pixels: a 2x zoom (GG-CNN's range) would push many openings past 150 px.

    ``background`` is the share of crops centred anywhere in the image (uniformly over the
    centres where the crop fits) instead of on the labels: crops centred on the labels
    never show a photo's far corners, the board's edges or the wall behind, yet the whole
    photo that ``predict`` sees is mostly that; every unlabelled pixel is a "no grasp"
    target, so these crops teach the network that background is not graspable.
    """

    max_rotation: float = math.pi
    max_zoom: float = 1.25
    max_shift: float = 20.0
    background: float = 0.0


def image_centre(shape) -> np.ndarray:
    """The ``(x, y)`` centre of an image of ``shape`` (H, W, ...), in pixel coordinates (pixel centres at integers)."""
    height, width = shape[:2]
    return np.array([width / 2 - 0.5, height / 2 - 0.5])


def warp_crop(image: np.ndarray, matrix: np.ndarray, output_size: int) -> np.ndarray:
    """``image`` (H x W or H x W x C) through the 2 x 3 image -> crop map ``matrix`` (see
    :func:`crop_transform`) into an ``output_size`` square: bilinear, edges replicated."""
    if not np.isfinite(matrix).all():  # OpenCV crashes the whole process (a segmentation fault) on NaN or inf
        raise InputError(f"crop transform: expected finite numbers, got {np.asarray(matrix).tolist()}")
    size = (output_size, output_size)
    return cv2.warpAffine(image, matrix, size, flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)


def resize_transform(before, after) -> np.ndarray:
    """The 2x3 map from an image's pixels to those of its resized copy (shapes ``before`` -> ``after``, H x W first)."""
    sy, sx = after[0] / before[0], after[1] / before[1]
    # pixel centres at integers: cv2.resize takes pixel x to (x + 0.5) * sx - 0.5
    return np.array([[sx, 0, 0.5 * sx - 0.5], [0, sy, 0.5 * sy - 0.5]])


def network_scale(rgb: np.ndarray | None, depth: np.ndarray | None):
    """``(rgb, depth, matrix)``: the images shrunk as ``predict`` shrinks them, and the 2x3 map into their pixels."""
    small = [None if x is None else shrink_for_network(x) for x in (rgb, depth)]
    before, after = (rgb, small[0]) if rgb is not None else (depth, small[1])
    return small[0], small[1], resize_transform(before.shape, after.shape)


def crop_transform(centre, output_size: int, rotation: float = 0.0, zoom: float = 1.0) -> np.ndarray:
    """The 2x3 affine map from image pixels to crop pixels.

    ``centre`` (x, y) in the image goes to the crop's centre; the image is rotated by
    ``rotation`` radians (counter-clockwise on screen, like grasp angles) and scaled by
    ``zoom`` about it.
    """
    c, s = math.cos(rotation) * zoom, math.sin(rotation) * zoom
    # On screen (y down) a counter-clockwise turn maps (dx, dy) to (c dx + s dy, -s dx + c dy).
    linear = np.array([[c, s], [-s, c]])
    offset = np.array([output_size / 2 - 0.5] * 2) - linear @ np.asarray(centre, float)
    return np.hstack([linear, offset[:, None]])


class GraspDataset(torch.utils.data.Dataset):
    """Cornell-format samples (real or synthetic) as ``(input, targets, rectangles)``.

    * ``input``: float32 tensor C x S x S from :func:`preprocess` (S = ``output_size``).
    * ``targets``: float32 tensor 4 x S x S -- quality, cos 2theta, sin 2theta, width / 150;
      with ``target_stride`` k > 1, 4 x S/k x S/k, drawn on a k times coarser grid
      (training compares the network's maps before its last upsampling with them).
    * ``rectangles``: float32 tensor K x 4 x 2, the positive rectangles in crop pixels.

    With ``crop="full"`` the "crop" is the whole image at the networks' scale, of its own
    size (evaluation only; batch one image at a time).

    Label files are read once, here. Unusable rectangles are dropped (see
    :func:`~agn_lite.grasp.load_cornell_rectangles`, and those with no part inside their
    image, :func:`_inside_image`; ``self.dropped`` maps each label
    file that lost some to the reasons) and samples left without a positive are skipped
    (``self.skipped``, the count); one warning names the files, unless ``warn=False``
    (see :func:`check_datasets`). With ``cache=True`` decoded images are kept in memory
    (about 2 MB per 640 x 480 RGB-D sample), and so are the items of a dataset without
    augmentation (1.4 MB each for RGB at 224 x 224): its crops never change, and a test
    split is scored many times (seeds, gate ablations, Jaccard sweeps). Whole images
    (``crop="full"``, 9 MB an item at 640 x 480) are remade from the cached image instead.
    Use :meth:`collate` as the DataLoader's ``collate_fn`` (rectangle counts vary).
    Introduced in notebook 02.
    """

    def __init__(
        self,
        samples: list[CornellSample],
        output_size: int = 224,
        input: str = "rgb",
        crop: str = "gt_centre",
        augment: bool | Augmentation = False,
        cache: bool = True,
        seed: int | None = None,
        warn: bool = True,
        target_stride: int = 1,
    ):
        input_channels(input)
        if crop not in EVAL_CROPS:
            raise InputError(f"crop must be one of {', '.join(EVAL_CROPS)}; got {crop!r}")
        if crop == FULL and (augment or target_stride != 1):
            raise InputError("crop='full' (the whole image) is for evaluation: no augmentation, target_stride 1")
        if not samples:
            raise InputError("the dataset has no samples")
        if output_size % target_stride:
            raise InputError(f"the crop size {output_size} is not a multiple of the target stride {target_stride}")
        self.output_size, self.input, self.crop, self.cache = output_size, input, crop, cache
        self.target_stride = target_stride
        self.augmentation = Augmentation() if augment is True else (augment or None)
        self.rng = np.random.default_rng(seed)
        self.samples, self.rectangles, self.dropped, self.skipped_files = [], [], {}, []
        for sample in samples:
            if input != "rgb" and sample.depth is None:
                raise InputError(
                    f"input={input!r} needs depth, but '{sample.rgb.with_name(f'pcd{sample.id}d.tiff')}'"
                    f" is missing (RGB-only data: use input='rgb')"
                )
            rects, dropped = load_cornell_rectangles(sample.positives, return_dropped=True)
            rects = _inside_image(rects, sample.rgb, dropped)
            if dropped:
                self.dropped[sample.positives.name] = dropped
            if not rects:
                self.skipped_files.append(sample.positives.name)
                continue
            self.samples.append(sample)
            self.rectangles.append(np.stack([r.corners for r in rects]))
        self.skipped = len(self.skipped_files)
        summary = label_summary(self) if warn else None
        if summary:
            warnings.warn(summary, stacklevel=2)
        if not self.samples:
            raise InputError(f"no sample has a usable positive rectangle (in {_files(self.skipped_files)})")
        self._images: dict[int, tuple] = {}
        self._items: dict[int, tuple] = {}

    def reseed(self, seed) -> None:
        """Restart the augmentation's random generator from ``seed`` (the trainer does it each epoch)."""
        self.rng = np.random.default_rng(seed)

    def __len__(self) -> int:
        return len(self.samples)

    def images(self, index: int) -> tuple[np.ndarray | None, np.ndarray | None]:
        """The full-size ``(rgb, depth)`` of sample ``index`` (depth ``None`` for RGB input)."""
        if index in self._images:
            return self._images[index]
        sample = self.samples[index]
        rgb, depth = load_images(
            sample.rgb if self.input != "depth" else None, sample.depth if self.input != "rgb" else None
        )
        size = (rgb if rgb is not None else depth).shape[:2]
        if self.crop != FULL and min(size) < self.output_size:
            raise InputError(
                f"'{sample.rgb}' is {size[1]}x{size[0]}: smaller than the "
                f"{self.output_size}x{self.output_size} crop (expected Cornell's 640x480)"
            )
        if self.cache:
            self._images[index] = (rgb, depth)
        return rgb, depth

    def image_shape(self, index: int) -> tuple[int, int]:
        """``(height, width)`` of sample ``index``'s image."""
        rgb, depth = self.images(index)
        return (rgb if rgb is not None else depth).shape[:2]

    def crop_centre(self, index: int) -> np.ndarray:
        """Where the crop is centred in the image, ``(x, y)``, according to ``self.crop``."""
        if self.crop == "gt_centre":
            return self.rectangles[index].reshape(-1, 2).mean(axis=0)
        return image_centre(self.image_shape(index))

    def transform(self, index: int) -> np.ndarray:
        """The 2x3 image -> crop transform for this draw: random when augmenting, fixed otherwise."""
        centre = self.crop_centre(index)
        aug = self.augmentation
        if aug is None:
            return crop_transform(centre, self.output_size)
        if aug.background and self.rng.random() < aug.background:  # (no draw at 0: the same crops as before)
            height, width = self.image_shape(index)
            half = self.output_size / 2
            centre = self.rng.uniform((half, half), (width - half, height - half))  # images() refuses smaller images
        shift = self.rng.uniform(-aug.max_shift, aug.max_shift, size=2)
        rotation = self.rng.uniform(-aug.max_rotation, aug.max_rotation)
        zoom = math.exp(self.rng.uniform(-math.log(aug.max_zoom), math.log(aug.max_zoom)))
        return crop_transform(centre + shift, self.output_size, rotation, zoom)

    def __getitem__(self, index: int):
        if index in self._items:
            return self._items[index]
        rgb, depth = self.images(index)
        if self.crop == FULL:  # predict's own step, so that the scores describe what it returns
            rgb, depth, matrix = network_scale(rgb, depth)
        else:
            matrix = self.transform(index)
            rgb = warp_crop(rgb, matrix, self.output_size) if rgb is not None else None
            depth = warp_crop(depth, matrix, self.output_size) if depth is not None else None
        corners = transform_points(self.rectangles[index], matrix)  # (an affine map keeps the corners' order)
        x = preprocess(rgb, depth, self.input)
        item = (
            torch.from_numpy(x),
            torch.from_numpy(self.targets(corners, x.shape[1:])),
            torch.from_numpy(corners.astype(np.float32)),
        )
        if self.cache and self.augmentation is None and self.crop != FULL:
            self._items[index] = item
        return item

    def targets(self, corners, shape=None) -> np.ndarray:
        """The 4 target maps of rectangles (K x 4 x 2 corners in crop pixels), ``target_stride`` times coarser.

        ``shape`` (H, W): the crop's, where it is not the ``output_size`` square (a whole image).
        """
        k, size = self.target_stride, self.output_size // self.target_stride
        if k == 1:
            return encode(*draw_maps(corners, shape or (size, size)))
        # Crop pixel x lies at (x + 0.5) / k - 0.5 on the coarse grid; widths stay in crop pixels.
        to_grid = np.array([[1 / k, 0, 0.5 / k - 0.5], [0, 1 / k, 0.5 / k - 0.5]])
        quality, angle, width = draw_maps(transform_points(corners, to_grid), (size, size))
        return encode(quality, angle, width * k)

    @staticmethod
    def collate(batch):
        """Stack inputs and targets; keep the per-image rectangle tensors in a list."""
        inputs, targets, rects = zip(*batch)
        return torch.stack(inputs), torch.stack(targets), list(rects)


#: The reason :func:`_inside_image` gives for the rectangles it drops.
OUTSIDE = "no part inside the image"


def _inside_image(rectangles: list, rgb_path, dropped: Counter) -> list:
    """The ``rectangles`` that overlap the image ``rgb_path``; the others are counted in ``dropped``.

    A rectangle entirely outside the image (a label of another image, or mistyped
    coordinates) marks no pixel of the targets, yet would centre gt_centre crops off the
    image and count in the metric. The size comes from the file's header (nothing is
    decoded); a file without a readable header is refused when its image is read.
    """
    try:
        with open(rgb_path, "rb") as f:
            size = image_size(f.read(HEADER_BYTES))
    except OSError:
        size = None
    if size is None:
        return rectangles
    image = shapely.geometry.box(0, 0, *size)
    inside = [r for r in rectangles if shapely.geometry.Polygon(r.corners).intersects(image)]
    if len(inside) < len(rectangles):
        dropped[OUTSIDE] += len(rectangles) - len(inside)
    return inside


def _files(names: list[str]) -> str:
    """``"a, b, c, ..."``: the first three names of a list, so a warning stays one readable line."""
    return ", ".join(names[:3]) + (", ..." if len(names) > 3 else "")


def label_summary(*datasets: GraspDataset) -> str | None:
    """One line on what ``datasets`` dropped from their label files, naming the files; None if nothing.

    E.g. ``dropped 3 rectangles with non-finite corners in 2 files: pcd0165cpos.txt,
    pcd0170cpos.txt``, then the samples skipped because no positive was left.
    """
    dropped, files, skipped = Counter(), [], []
    for dataset in datasets:
        for name, reasons in dataset.dropped.items():
            dropped.update(reasons)
            files.append(name)
        skipped += dataset.skipped_files
    parts = []
    if dropped:
        reasons = describe_dropped(dropped)
        what = f"with {next(iter(dropped))}" if len(dropped) == 1 else f"({reasons})"
        parts.append(f"dropped {dropped.total()} rectangle(s) {what} in {len(files)} file(s): {_files(files)}")
    if skipped:
        parts.append(f"skipped {len(skipped)} sample(s) left without a usable positive rectangle: {_files(skipped)}")
    return "; ".join(parts) or None


def check_datasets(*datasets: GraspDataset) -> None:
    """Before training: read every image once, and warn once about the labels ``datasets`` dropped.

    Reading all images now (into the cache, where training would put them anyway) makes
    a corrupt file stop the run before its first step, naming the file, rather than
    part-way through, or never, depending on which samples the epochs happen to draw.
    """
    for dataset in datasets:
        for index in range(len(dataset)):
            dataset.images(index)
    summary = label_summary(*datasets)
    if summary:
        warnings.warn(summary, stacklevel=2)
