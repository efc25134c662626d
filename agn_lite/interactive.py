"""The notebooks' interactive views, and the small data helpers behind them (notebooks 01-05).

Every view is built by one function and returned as an object holding

* ``.widget`` -- the ipywidgets box to display (controls, a text line, the figure);
* the individual controls (``.jaccard``, ``.angle``, ``.gate`` ...): set
  ``control.value`` and the view recomputes, in a browser or in a test alike;
* the state of the last update (``.figure``, ``.accuracy``, ``.alphas`` ...).

Figures are drawn by the pure functions of this module and of :mod:`agn_lite.plotting`.
Each update draws exactly one fresh figure into the view's ``Output`` (cleared first)
and closes it, so nothing is shown twice or goes stale. The notebooks display
``view.figure`` once as a plain image before ``view.widget``: that static copy is what
GitHub, nbconvert and CI show, where widgets do not render.

==========================  ========  ======================================================
view                        notebook  controls
==========================  ========  ======================================================
:func:`grasp_explorer`      01        ``x``, ``y``, ``angle``, ``width``, ``length``
:func:`maps_explorer`       02        ``shrink``, ``rotation``, ``zoom``
:func:`attention_explorer`  04        ``image``, ``gate``, ``opacity``, ``stretch``, ``gate1_off``, ``gate2_off``
:func:`metric_explorer`     05        ``jaccard``, ``angle``, ``model``
==========================  ========  ======================================================
"""

from __future__ import annotations

import html
import math
from types import SimpleNamespace

import cv2
import ipywidgets as widgets
import matplotlib.pyplot as plt
import numpy as np
from IPython.display import clear_output, display

from .attention import GATES, alpha_inside_outside, alpha_mask, attention_maps, gates_off, inside_mask
from .grasp import Grasp, GraspRectangle
from .maps import decode, detect_grasps, draw_maps
from .metrics import match_table, point_correct
from .plotting import overlay_attention, plot_rectangles, show_maps

GT_COLOUR, PRED_COLOUR, NEG_COLOUR = "lime", "orange", "red"
PASS_COLOUR, FAIL_COLOUR = "#2a9d3f", "#d62728"


# --- data helpers -----------------------------------------------------------------------


def held_out_dataset(config: dict, crop: str = "gt_centre", data=None):
    """The held-out test split of the training run described by a checkpoint's ``config``.

    The split is rebuilt from the run's settings (seed, split kind, fractions, image
    count) on ``data`` -- by default the kit's data folder, which is the synthetic set
    or ``$AGN_LITE_DATA`` (see :func:`agn_lite.synthetic.ensure_dataset`). Returns a
    non-augmented :class:`~agn_lite.data.GraspDataset` with the given ``crop`` centring.
    Notebooks 03-05.
    """
    from .data import GraspDataset
    from .synthetic import ensure_dataset
    from .train import held_out_samples

    test = held_out_samples(config, data or ensure_dataset(progress=False))
    return GraspDataset(test, config.get("output_size", 224), config.get("input", "rgb"), crop)


def crop_image(dataset, index: int) -> np.ndarray:
    """The RGB crop (H x W x 3, uint8) that ``dataset[index]`` feeds the network, for display."""
    rgb, depth = dataset.images(index)
    size = (dataset.output_size, dataset.output_size)
    image = rgb if rgb is not None else cv2.cvtColor(
        cv2.normalize(depth, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8), cv2.COLOR_GRAY2RGB)
    return cv2.warpAffine(image, dataset.transform(index), size, flags=cv2.INTER_LINEAR,
                          borderMode=cv2.BORDER_REPLICATE)


def collect(models: dict, dataset, indices=None, top_n: int = 1, batch_size: int = 16) -> SimpleNamespace:
    """Run each model of ``models`` (``{name: model}``) on images of ``dataset`` once.

    Returns a namespace: ``indices``, ``ids``, ``images`` (RGB crops), ``inputs`` (the
    network inputs, C x H x W arrays), ``truths`` (ground-truth rectangles per image),
    ``outputs[name]`` (raw 4 x H x W maps per image) and ``grasps[name]`` (the
    ``top_n`` best grasps per image). The views and the comparison figures share it.
    """
    import torch

    from .inference import grasps_from_output, predict_maps

    indices = list(range(len(dataset))) if indices is None else [int(i) for i in indices]
    items = [dataset[i] for i in indices]
    inputs = torch.stack([x for x, _, _ in items])
    result = SimpleNamespace(
        indices=indices, ids=[dataset.samples[i].id for i in indices],
        images=[crop_image(dataset, i) for i in indices], inputs=[x.numpy() for x in inputs],
        truths=[[GraspRectangle(c) for c in corners.numpy()] for _, _, corners in items],
        outputs={}, grasps={})
    for name, model in models.items():
        model.eval()
        outputs = np.concatenate([predict_maps(model, inputs[i:i + batch_size])
                                  for i in range(0, len(inputs), batch_size)]) if len(inputs) else []
        result.outputs[name] = list(outputs)
        result.grasps[name] = [grasps_from_output(o, n=top_n) for o in outputs]
    return result


def augmented_crop(image: np.ndarray, rectangles, rotation_deg: float = 0.0, zoom: float = 1.0,
                   centre=None, size: int = 224):
    """A ``size`` crop of ``image`` rotated and zoomed about ``centre``, with the rectangles moved along.

    ``centre`` defaults to the mean of the rectangles' corners (the standard crop).
    Image and rectangles go through the same 2 x 3 affine map
    (:func:`agn_lite.data.crop_transform`), which is why the maps drawn from the moved
    rectangles still fit the moved image. Returns ``(crop, rectangles_in_crop, matrix)``.
    Notebook 02.
    """
    from .data import crop_transform

    rectangles = [r.to_rectangle() if isinstance(r, Grasp) else r for r in rectangles]
    if centre is None:
        centre = np.concatenate([r.corners for r in rectangles]).mean(axis=0)
    matrix = crop_transform(centre, size, math.radians(rotation_deg), zoom)
    crop = cv2.warpAffine(image, matrix, (size, size), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return crop, [r.transformed(matrix) for r in rectangles], matrix


def format_table(header, rows, caption: str = "") -> widgets.HTML:
    """A small HTML table (``rows`` of cells; floats: one decimal from 1 up, else two) for notebooks 03-05."""
    def cell(v):
        if v is None:
            return "&ndash;"
        if isinstance(v, float):  # 87.5 -> "87.5", -8.0 -> "-8.0", 0.62 -> "0.62", 0.02 -> "0.02"
            return f"{v:.1f}" if v == 0 or abs(v) >= 1 else f"{v:.2f}"
        return html.escape(str(v))

    head = "".join(f"<th style='padding:2px 10px'>{html.escape(str(h))}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td style='padding:2px 10px;text-align:right'>{cell(v)}</td>" for v in row)
                   + "</tr>" for row in rows)
    cap = f"<caption style='caption-side:top;text-align:left'>{html.escape(caption)}</caption>" if caption else ""
    from IPython.display import HTML

    return HTML(f"<table>{cap}<tr>{head}</tr>{body}</table>")


def load_history(checkpoint) -> dict:
    """The training history recorded beside a checkpoint (notebook 03).

    A shipped ``weights/agn_rgb.pt`` has ``weights/agn_rgb_history.json``; a run folder's
    ``best.pt`` has ``history.json`` (what :func:`agn_lite.train.train` writes).
    """
    import json
    from pathlib import Path

    from .errors import InputError

    checkpoint = Path(checkpoint)
    for path in (checkpoint.with_name(f"{checkpoint.stem}_history.json"), checkpoint.with_name("history.json")):
        if path.is_file():
            return json.loads(path.read_text())
    raise InputError(f"no training history beside '{checkpoint}' (expected {checkpoint.stem}_history.json "
                     f"or history.json in the same folder)")


def plot_training(histories: dict, axes=None):
    """Training loss, validation accuracy and validation mean IoU (the paper's Fig. 7).

    ``histories`` maps a run's name to its history dict (``train``'s return value or
    :func:`load_history`). The x axis counts training batches (epochs x batches per
    epoch), so runs with epochs of different lengths line up.
    """
    fig = None
    if axes is None:
        fig, axes = plt.subplots(1, 3, figsize=(10, 3.3))
    for name, history in histories.items():
        per_epoch = history["config"]["batches_per_epoch"]
        x = [e["epoch"] * per_epoch for e in history["epochs"]]
        style = dict(marker="o", markersize=3, label=name)  # a one-epoch run is a single point
        axes[0].plot(x, [e["train_loss"] for e in history["epochs"]], **style)
        axes[1].plot(x, [100 * e["val_accuracy"] for e in history["epochs"]], **style)
        axes[2].plot(x, [e["val_iou"] for e in history["epochs"]], **style)
    axes[0].set(ylabel="training loss", yscale="log", title="training loss")
    axes[1].set(ylabel="accuracy (%)", ylim=(0, 101), title="validation accuracy (IoU > 0.25)")
    axes[2].set(ylabel="mean IoU", ylim=(0, 1), title="validation IoU")
    for ax in axes:
        ax.set_xlabel("training batches (of 8 crops)")
        ax.grid(alpha=0.3)
        ax.title.set_fontsize(9)
        ax.legend(fontsize=7)
    if fig is not None:
        fig.tight_layout()
    return axes


# --- the view machinery ------------------------------------------------------------------


class View:
    """Base class: an ``Output`` that always holds exactly the latest figure."""

    figure = None

    def __init__(self):
        self.output = widgets.Output()

    def _show(self, fig) -> None:
        self.figure = fig
        with self.output:
            clear_output(wait=True)
            display(fig)
        plt.close(fig)

    def _watch(self, *controls) -> None:
        for control in controls:
            control.observe(self.update, names="value")

    def update(self, change=None) -> None:  # pragma: no cover - overridden
        raise NotImplementedError

    def _ipython_display_(self):
        display(self.widget)


def _slider(kind, description, value, lo, hi, step, width="440px", **kwargs):
    return kind(value=value, min=lo, max=hi, step=step, description=description, continuous_update=False,
                style={"description_width": "150px"}, layout=widgets.Layout(width=width), **kwargs)


# --- notebook 01: a grasp and its rectangle ---------------------------------------------


def grasp_vector(grasp: Grasp) -> str:
    """The image grasp g~ = {(u, v), theta~, w~, q~} as one line of text."""
    q = "-" if grasp.quality is None else f"{grasp.quality:.2f}"
    return (f"g~ = (u, v, theta~, w~, q~) = ({grasp.x:.1f} px, {grasp.y:.1f} px, "
            f"{math.degrees(grasp.angle):.1f} deg, {grasp.width:.1f} px, {q})")


def draw_grasp(image: np.ndarray, grasp, ax=None, zoom: float | None = None):
    """The image with one grasp: rectangle, corners p0..p3, the opening arrow p0 -> p1 and the centre.

    ``zoom`` (pixels) crops the view to a square of that side around the grasp. Notebook 01.
    """
    rect = grasp.to_rectangle() if isinstance(grasp, Grasp) else grasp
    g = rect.to_grasp()
    if ax is None:
        _, ax = plt.subplots(figsize=(6.4, 4.8))
    ax.imshow(image)
    plot_rectangles(ax, [rect], color=GT_COLOUR)
    c = rect.corners
    ax.annotate("", xy=c[1], xytext=c[0], arrowprops=dict(arrowstyle="->", color="yellow", lw=2))
    for i, (x, y) in enumerate(c):
        ax.text(x, y, f" p{i}", color="white", fontsize=10, fontweight="bold",
                bbox=dict(facecolor="black", alpha=0.55, pad=1, linewidth=0))
    ax.plot(g.x, g.y, "o", color="yellow", markersize=5)
    if zoom:
        ax.set_xlim(g.x - zoom / 2, g.x + zoom / 2)
        ax.set_ylim(g.y + zoom / 2, g.y - zoom / 2)
    ax.set_title(f"centre ({g.x:.0f}, {g.y:.0f}) px, angle {math.degrees(g.angle):.0f} deg, "
                 f"width {g.width:.0f} px, jaw {g.length:.0f} px", fontsize=9)
    ax.axis("off")
    return ax


def draw_grasp_pair(image: np.ndarray, grasp, zoom: float | None = None):
    """Two panels: the whole image with the grasp, and a close-up labelling corners p0..p3 (notebook 01).

    The close-up is a square of side ``zoom`` px (default: three times the grasp's
    larger side, at least 90 px) around the grasp. Returns the figure.
    """
    rect = grasp.to_rectangle() if isinstance(grasp, Grasp) else grasp
    g = rect.to_grasp()
    zoom = zoom or max(3 * max(g.width, g.length), 90)
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.9), gridspec_kw={"width_ratios": [4, 3]})
    axes[0].imshow(image)
    plot_rectangles(axes[0], [rect], color=GT_COLOUR)
    x0, y0 = g.x - zoom / 2, g.y - zoom / 2
    axes[0].plot([x0, x0 + zoom, x0 + zoom, x0, x0], [y0, y0, y0 + zoom, y0 + zoom, y0], ":", color="yellow")
    axes[0].set_title(f"the whole image ({image.shape[1]}x{image.shape[0]} px); dotted: the close-up", fontsize=9)
    axes[0].axis("off")
    draw_grasp(image, rect, axes[1], zoom=zoom)
    fig.tight_layout()
    return fig


class GraspExplorer(View):
    """Notebook 01: move, rotate and resize a grasp; see its rectangle and its 5-D vector."""

    def __init__(self, image, grasp: Grasp):
        super().__init__()
        self.image = image
        height, width = image.shape[:2]
        quality = 1.0 if grasp.quality is None else grasp.quality
        self.quality = quality
        self.x = _slider(widgets.FloatSlider, "centre u (px)", round(grasp.x), 0, width - 1, 1)
        self.y = _slider(widgets.FloatSlider, "centre v (px)", round(grasp.y), 0, height - 1, 1)
        self.angle = _slider(widgets.IntSlider, "angle (deg)", round(math.degrees(grasp.angle)), -180, 180, 5)
        self.width = _slider(widgets.FloatSlider, "width w (px)", round(grasp.width), 4, 200, 2)
        self.length = _slider(widgets.FloatSlider, "jaw length (px)", round(grasp.length), 4, 100, 2)
        self.vector_text = widgets.HTML()
        controls = (self.x, self.y, self.angle, self.width, self.length)
        self.widget = widgets.VBox([*controls, self.vector_text, self.output])
        self._watch(*controls)
        self.update()

    def update(self, change=None) -> None:
        self.grasp = Grasp(self.x.value, self.y.value, math.radians(self.angle.value), self.width.value,
                           self.length.value, self.quality)
        self.rectangle = self.grasp.to_rectangle()
        wrapped = ""
        if abs(self.angle.value - math.degrees(self.grasp.angle)) > 1e-6:
            wrapped = (f" (the slider says {self.angle.value} deg: turned by 180 deg it is the same grasp, "
                       f"so theta~ is kept in [-90, 90) deg)")
        corners = " &nbsp; ".join(f"p{i} ({x:.1f}, {y:.1f})" for i, (x, y) in enumerate(self.rectangle.corners))
        self.vector_text.value = (f"<code>{html.escape(grasp_vector(self.grasp))}</code>{wrapped}<br>"
                                  f"Cornell corners: {corners}")
        self._show(draw_grasp_pair(self.image, self.grasp))


def grasp_explorer(image: np.ndarray, grasp) -> GraspExplorer:
    """Sliders for a grasp's centre, angle, width and jaw length on ``image`` (notebook 01).

    Returns a :class:`GraspExplorer`: controls ``.x``, ``.y``, ``.angle`` (degrees),
    ``.width``, ``.length``; state ``.grasp``, ``.rectangle``, ``.vector_text`` (HTML),
    ``.figure``; ``.widget`` to display.
    """
    grasp = grasp.to_grasp(quality=1.0) if isinstance(grasp, GraspRectangle) else grasp
    return GraspExplorer(image, grasp)


# --- notebook 02: rectangles to maps -----------------------------------------------------


def draw_maps_view(crop: np.ndarray, rectangles, maps, shrink: float, axes=None):
    """The crop with its rectangles (and their shrunk centre parts, dashed) next to the three maps."""
    if axes is None:
        _, axes = plt.subplots(1, 4, figsize=(10, 2.9))
    axes[0].imshow(crop)
    plot_rectangles(axes[0], rectangles, color=GT_COLOUR, linewidth=1)
    for r in rectangles:
        c = r.scaled_width(shrink).corners
        axes[0].plot(*np.vstack([c, c[:1]]).T, "--", color="white", linewidth=0.8)
    axes[0].set_title(f"crop, labels (dashed: x{shrink:.2f})", fontsize=9)
    axes[0].axis("off")
    show_maps(*maps, axes=axes[1:])
    return axes


class MapsExplorer(View):
    """Notebook 02: shrink factor, rotation and zoom, and the maps drawn from the moved rectangles."""

    SHRINKS = [("1/5", 0.2), ("1/4", 0.25), ("1/3", 1 / 3), ("1/2", 0.5), ("2/3", 2 / 3), ("1 (all)", 1.0)]

    def __init__(self, image, rectangles, size: int = 224, centre=None):
        super().__init__()
        self.image, self.source, self.size = image, list(rectangles), size
        self.centre = centre
        self.shrink = widgets.SelectionSlider(options=self.SHRINKS, value=1 / 3, description="shrink factor",
                                              continuous_update=False, style={"description_width": "150px"},
                                              layout=widgets.Layout(width="440px"))
        self.rotation = _slider(widgets.IntSlider, "rotation (deg)", 0, -180, 180, 15)
        self.zoom = _slider(widgets.FloatSlider, "zoom", 1.0, 0.6, 1.6, 0.1, readout_format=".1f")
        self.stats_text = widgets.HTML()
        self.widget = widgets.VBox([self.shrink, self.rotation, self.zoom, self.stats_text, self.output])
        self._watch(self.shrink, self.rotation, self.zoom)
        self.update()

    def update(self, change=None) -> None:
        self.crop, self.rectangles, _ = augmented_crop(self.image, self.source, self.rotation.value,
                                                       self.zoom.value, self.centre, self.size)
        self.maps = draw_maps(self.rectangles, self.crop.shape, shrink=self.shrink.value)
        q, _, width = self.maps
        on = q > 0
        widths = width[on]
        span = (f"widths {widths.min():.0f}-{widths.max():.0f} px, stored as {widths.min() / 150:.2f}-"
                f"{widths.max() / 150:.2f}" if on.any() else "no pixel inside")
        self.stats_text.value = (f"quality = 1 on {on.sum()} of {q.size} pixels ({100 * on.mean():.1f}%); {span}. "
                                 f"Image turned by {self.rotation.value} deg and zoomed x{self.zoom.value:.1f}: "
                                 f"the rectangles, so the angles and widths in the maps, moved with it.")
        fig, axes = plt.subplots(1, 4, figsize=(10, 2.9))
        draw_maps_view(self.crop, self.rectangles, self.maps, self.shrink.value, axes)
        fig.tight_layout()
        self._show(fig)


def maps_explorer(image: np.ndarray, rectangles, size: int = 224, centre=None) -> MapsExplorer:
    """Sliders for the centre-third shrink factor, a rotation and a zoom of the crop (notebook 02).

    Returns a :class:`MapsExplorer`: controls ``.shrink``, ``.rotation`` (degrees),
    ``.zoom``; state ``.crop``, ``.rectangles`` (in crop pixels), ``.maps``
    (quality, angle, width), ``.stats_text``, ``.figure``; ``.widget`` to display.
    """
    return MapsExplorer(image, rectangles, size, centre)


# --- notebook 04: attention maps --------------------------------------------------------


def attention_summary(model, data: SimpleNamespace) -> list[list]:
    """Per image of ``data``: its id, then for gate 2 and gate 1 the mean alpha inside / outside the labels."""
    rows = []
    for k, (x, image, truths) in enumerate(zip(data.inputs, data.images, data.truths)):
        _, alphas = attention_maps(model, x)
        rows.append([data.ids[k], *alpha_inside_outside(alphas[2], truths, image.shape),
                     *alpha_inside_outside(alphas[1], truths, image.shape)])
    return rows


def plot_alpha_histograms(model, data: SimpleNamespace, axes=None):
    """For each gate, the distribution of alpha inside the labelled rectangles and elsewhere, over ``data``'s images."""
    values = {gate: {"inside": [], "elsewhere": []} for gate in (2, 1)}
    for x, image, truths in zip(data.inputs, data.images, data.truths):
        _, alphas = attention_maps(model, x)
        for gate, alpha in alphas.items():
            mask = alpha_mask(alpha, truths, image.shape)
            values[gate]["inside"].append(alpha[mask])
            values[gate]["elsewhere"].append(alpha[~mask])
    if axes is None:
        _, axes = plt.subplots(1, 2, figsize=(10, 3))
    for ax, gate in zip(axes, (2, 1)):
        everything = np.concatenate(values[gate]["inside"] + values[gate]["elsewhere"])
        bins = np.linspace(everything.min(), everything.max() + 1e-6, 41)  # the values' own range: they can be close
        for where, colour in (("elsewhere", "grey"), ("inside", GT_COLOUR)):
            ax.hist(np.concatenate(values[gate][where]), bins=bins, density=True, alpha=0.6, color=colour,
                    label=f"{where} the labels")
        ax.set(xlabel="alpha", ylabel="density", title=f"alpha{gate}, {GATES[gate]}: {len(data.images)} images")
        ax.title.set_fontsize(9)
        ax.legend(fontsize=8)
    return axes


def draw_attention_grid(model, data: SimpleNamespace, count: int = 3, opacity: float = 0.6, stretch: bool = True):
    """For ``count`` images: the image with its labels, alpha2 and alpha1 over it (notebook 04). Returns the figure.

    With ``stretch`` each map's colours span its own range (see :func:`agn_lite.plotting.overlay_attention`).
    """
    count = min(count, len(data.images))
    fig, axes = plt.subplots(count, 3, figsize=(8.5, 2.5 * count), squeeze=False)
    for row in range(count):
        _, alphas = attention_maps(model, data.inputs[row])
        image = data.images[row]
        axes[row][0].imshow(image)
        plot_rectangles(axes[row][0], data.truths[row], color=GT_COLOUR, linewidth=0.8)
        axes[row][0].set_title(f"image {row} (id {data.ids[row]}) + labels", fontsize=9)
        axes[row][0].axis("off")
        for col, gate in ((1, 2), (2, 1)):
            shown = overlay_attention(axes[row][col], image, alphas[gate], opacity, f"alpha{gate}: {GATES[gate]}", stretch)
            fig.colorbar(shown, ax=axes[row][col], fraction=0.046, pad=0.03)
    fig.tight_layout()
    return fig




class AttentionExplorer(View):
    """Notebook 04: the attention coefficients of each gate over the image, and gates switched off."""

    def __init__(self, model, data: SimpleNamespace, name: str = "AGN"):
        super().__init__()
        self.model, self.data, self.name = model, data, name
        options = [(f"image {k} (id {i})", k) for k, i in enumerate(data.ids)]
        self.image = widgets.Dropdown(options=options, value=0, description="image",
                                      style={"description_width": "150px"}, layout=widgets.Layout(width="340px"))
        self.gate = widgets.Dropdown(options=[(v, k) for k, v in GATES.items()], value=1, description="gate shown",
                                     style={"description_width": "150px"})
        self.opacity = _slider(widgets.FloatSlider, "overlay opacity", 0.6, 0.0, 1.0, 0.1, readout_format=".1f")
        self.gate1_off = widgets.Checkbox(value=False, description="switch gate 1 off (alpha1 := 1)",
                                          indent=False)
        self.gate2_off = widgets.Checkbox(value=False, description="switch gate 2 off (alpha2 := 1)",
                                          indent=False)
        self.stretch = widgets.Checkbox(value=True, description="stretch the colours to alpha's range", indent=False)
        self.info = widgets.HTML()
        self.widget = widgets.VBox([widgets.HBox([self.image, self.gate]), widgets.HBox([self.opacity, self.stretch]),
                                    widgets.HBox([self.gate1_off, self.gate2_off]), self.info, self.output])
        self._cache: dict = {}
        self._watch(self.image, self.gate, self.opacity, self.stretch, self.gate1_off, self.gate2_off)
        self.update()

    def _run(self, index, off):
        key = (index, off)
        if key not in self._cache:
            self._cache[key] = attention_maps(self.model, self.data.inputs[index], off)
        return self._cache[key]

    def update(self, change=None) -> None:
        index = self.image.value
        off = tuple(k for k, box in ((1, self.gate1_off), (2, self.gate2_off)) if box.value)
        output, self.alphas = self._run(index, off)
        reference, _ = self._run(index, ())
        self.alpha = self.alphas[self.gate.value]
        self.maps = decode(*output)
        self.reference_maps = decode(*reference)
        grasps = detect_grasps(*self.maps)
        self.grasp = grasps[0] if grasps else None
        image, truths = self.data.images[index], self.data.truths[index]
        inside, outside = alpha_inside_outside(self.alpha, truths, image.shape)
        self.alpha_inside, self.alpha_outside = inside, outside
        change_q = self.maps[0] - self.reference_maps[0]
        self.quality_change = float(np.abs(change_q).max())
        gate = self.gate.value
        if gate in off:
            text = f"gate {gate} is switched off: alpha{gate} = 1 everywhere (the skip passes unchanged)."
        else:
            text = (f"alpha{gate} ({self.alpha.shape[1]}x{self.alpha.shape[0]}): mean {self.alpha.mean():.2f}, "
                    f"from {self.alpha.min():.2f} to {self.alpha.max():.2f}; inside the ground-truth rectangles "
                    f"{inside:.2f}, elsewhere {outside:.2f}.")
        if off:
            text += (f"<br>Gate(s) {', '.join(map(str, off))} off: the quality map changed by up to "
                     f"{self.quality_change:.2f}.")
        if self.grasp is not None:
            best = max(match_table(self.grasp, truths)[0], default=0.0)
            text += f"<br>Best grasp: quality {self.grasp.quality:.2f}, IoU with the closest label {best:.2f}."
        self.info.value = text
        fig, axes = plt.subplots(1, 4, figsize=(10, 2.8))
        axes[0].imshow(image)
        plot_rectangles(axes[0], truths, color=GT_COLOUR, linewidth=0.8)
        axes[0].set_title(f"image {index} + labels", fontsize=9)
        axes[0].axis("off")
        shown = overlay_attention(axes[1], image, self.alpha, self.opacity.value,
                                  f"alpha{gate}{' (off)' if gate in off else ''} over the image", self.stretch.value)
        fig.colorbar(shown, ax=axes[1], fraction=0.046, pad=0.03)
        q = axes[2].imshow(self.maps[0], cmap="viridis", vmin=0, vmax=1)
        if self.grasp is not None:
            plot_rectangles(axes[2], [self.grasp], color=PRED_COLOUR)
        axes[2].set_title("quality + best grasp" + (f" (gate {', '.join(map(str, off))} off)" if off else ""),
                          fontsize=9)
        fig.colorbar(q, ax=axes[2], fraction=0.046, pad=0.03)
        d = axes[3].imshow(change_q, cmap="coolwarm", vmin=-0.5, vmax=0.5)
        axes[3].set_title("quality change vs all gates on", fontsize=9)
        fig.colorbar(d, ax=axes[3], fraction=0.046, pad=0.03)
        for ax in axes[2:]:
            ax.axis("off")
        fig.tight_layout()
        self._show(fig)


def attention_explorer(model, data: SimpleNamespace, name: str = "AGN") -> AttentionExplorer:
    """Dropdowns for the image and the gate, an opacity slider and gate switches (notebook 04).

    ``data`` comes from :func:`collect` (images, inputs, truths). Returns an
    :class:`AttentionExplorer`: controls ``.image``, ``.gate`` (1 or 2), ``.opacity``,
    ``.stretch`` (colours over alpha's own range), ``.gate1_off``, ``.gate2_off``; state ``.alphas`` (``{1: alpha1, 2: alpha2}``),
    ``.alpha`` (the shown gate's), ``.maps`` / ``.reference_maps`` (decoded, with the
    switches / with all gates on), ``.grasp``, ``.alpha_inside`` / ``.alpha_outside``,
    ``.info`` (HTML), ``.figure``; ``.widget`` to display.
    """
    if getattr(model, "gate1", None) is None:
        raise ValueError(f"{type(model).__name__} has no attention gates (use an AGN)")
    return AttentionExplorer(model, data, name)


# --- notebook 05: the rectangle metric, live ---------------------------------------------


def explain(grasps, truths, jaccard: float = 0.25, angle_tol_deg: float = 30.0) -> tuple[bool, float, str]:
    """Why an image passes or fails the rectangle metric: ``(passed, best_iou, reason)``.

    ``best_iou`` is the best IoU among ground truths within the angle tolerance, the
    number the metric compares with the threshold.
    """
    if not grasps:
        return False, 0.0, "no grasp found"
    best, best_any, angle_of_best_any = 0.0, 0.0, 0.0
    for g in grasps:
        ious, angles = match_table(g, truths)
        if len(ious):
            ok = angles <= angle_tol_deg
            best = max(best, float(ious[ok].max(initial=0.0)))
            if ious.max() > best_any:
                best_any, angle_of_best_any = float(ious.max()), float(angles[ious.argmax()])
    if best > jaccard:
        return True, best, f"IoU {best:.2f} > {jaccard:.2f}"
    if best_any > jaccard:
        return False, best, f"angle {angle_of_best_any:.0f} deg off (IoU {best_any:.2f})"
    return False, best, f"best IoU {best:.2f} <= {jaccard:.2f}"


def plot_jaccard_sweep(results: dict, paper: dict | None = None, ax=None):
    """Accuracy (%) against the Jaccard threshold: measured runs solid, the paper's dashed (Table I)."""
    if ax is None:
        _, ax = plt.subplots(figsize=(6, 3.6))
    from .paper import JACCARD_COLUMNS

    colours = {}
    for name, accuracy in results.items():
        points = sorted((float(j), 100 * float(a)) for j, a in accuracy.items())  # keys 0.25 or "0.25"
        colours[name.split()[0]] = ax.plot(*zip(*points), "o-", label=name)[0].get_color()
    for name, row in (paper or {}).items():
        pts = [(j, v) for j, v in zip(JACCARD_COLUMNS, row) if v is not None]
        same = [c for key, c in colours.items() if key in name]  # the paper's AGN in our AGN's colour
        ax.plot(*zip(*pts), "x--", alpha=0.7, color=same[0] if same else None,
                label=name if "paper" in name else f"{name} (paper)")
    ax.set(xlabel="Jaccard threshold", ylabel="accuracy (%)", ylim=(0, 101), title="accuracy vs Jaccard threshold")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return ax


class MetricExplorer(View):
    """Notebook 05: the Jaccard threshold and angle tolerance, and the accuracy they give, live."""

    def __init__(self, data: SimpleNamespace, show: int = 8):
        super().__init__()
        self.data, self.show = data, min(show, len(data.images))
        names = list(data.grasps)
        self.jaccard = _slider(widgets.FloatSlider, "Jaccard threshold", 0.25, 0.05, 0.95, 0.05,
                               readout_format=".2f")
        self.angle = _slider(widgets.IntSlider, "angle tolerance (deg)", 30, 5, 90, 5)
        self.model = widgets.Dropdown(options=names, value=names[0], description="images of",
                                      style={"description_width": "150px"})
        self.accuracy_text = widgets.HTML()
        self.widget = widgets.VBox([self.jaccard, self.angle, self.model, self.accuracy_text, self.output])
        self._watch(self.jaccard, self.angle, self.model)
        self.update()

    def update(self, change=None) -> None:
        j, tol = self.jaccard.value, self.angle.value
        self.results = {name: [explain(g, t, j, tol) for g, t in zip(grasps, self.data.truths)]
                        for name, grasps in self.data.grasps.items()}
        self.passed = {name: np.array([r[0] for r in rs]) for name, rs in self.results.items()}
        self.accuracy = {name: float(p.mean()) for name, p in self.passed.items()}
        self.point_accuracy = {name: float(np.mean([bool(g) and point_correct(g, t)
                                                    for g, t in zip(grasps, self.data.truths)]))
                               for name, grasps in self.data.grasps.items()}
        parts = [f"<b>{html.escape(name)}</b> accuracy {100 * acc:.1f}% ({int(self.passed[name].sum())} of "
                 f"{len(self.passed[name])} images)" for name, acc in self.accuracy.items()]
        self.accuracy_text.value = (" &nbsp;|&nbsp; ".join(parts)
                                    + f"<br>rectangle metric: IoU &gt; {j:.2f} and angle within {tol} deg of the "
                                      f"same label. (Point metric, centre within 20 px, ignores both: "
                                    + ", ".join(f"{n} {100 * a:.0f}%" for n, a in self.point_accuracy.items())
                                    + ".)")
        self._show(self.draw())

    def draw(self):
        name = self.model.value
        results, j = self.results[name], self.jaccard.value
        cols = 4
        rows = math.ceil(self.show / cols)
        fig = plt.figure(figsize=(10, 2.6 + 2.4 * rows))
        grid = fig.add_gridspec(1 + rows, cols, height_ratios=[1.1] + [1] * rows)
        ax = fig.add_subplot(grid[0, :])
        bests = [r[1] for r in results]
        ax.bar(range(len(bests)), bests, color=[PASS_COLOUR if r[0] else FAIL_COLOUR for r in results])
        zero = [k for k, b in enumerate(bests) if b <= 0]  # no bar to see: mark them
        ax.plot(zero, [0.02] * len(zero), "x", color=FAIL_COLOUR, markersize=5)
        ax.axhline(j, color="black", linestyle="--", linewidth=1, label=f"Jaccard threshold {j:.2f}")
        ax.set_xticks(range(len(bests)))
        ax.tick_params(labelsize=7)
        ax.set(xlabel="test image", ylabel="best IoU (angle ok)", ylim=(0, 1),
               title=f"{name}: accuracy {100 * self.accuracy[name]:.1f}% (green passes, red fails)")
        ax.legend(fontsize=8, loc="upper right")
        for k in range(self.show):
            a = fig.add_subplot(grid[1 + k // cols, k % cols])
            a.imshow(self.data.images[k])
            plot_rectangles(a, self.data.truths[k], color=GT_COLOUR, linewidth=0.8)
            plot_rectangles(a, self.data.grasps[name][k][:1], color=PRED_COLOUR, linewidth=1.2)
            passed, _, reason = results[k]
            a.set_title(f"image {k}: {'PASS' if passed else 'FAIL'}\n{reason}", fontsize=8,
                        color=PASS_COLOUR if passed else FAIL_COLOUR)
            a.axis("off")
        fig.tight_layout()
        return fig


def metric_explorer(data: SimpleNamespace, show: int = 8) -> MetricExplorer:
    """Sliders "Jaccard threshold" and "angle tolerance (deg)" recomputing accuracy live (notebook 05).

    ``data`` comes from :func:`collect` (one or more models' grasps on the same
    images). Returns a :class:`MetricExplorer`: controls ``.jaccard``, ``.angle``,
    ``.model`` (whose images are drawn); state ``.accuracy`` (``{name: fraction}``),
    ``.passed`` (``{name: bool array}``), ``.results`` (per image ``(passed, best IoU,
    reason)``), ``.point_accuracy``, ``.accuracy_text`` (HTML, e.g. "AGN accuracy
    87.5% ..."), ``.figure``; ``.widget`` to display.
    """
    if not data.grasps:
        raise ValueError("collect() the grasps of at least one model first")
    return MetricExplorer(data, show)


__all__ = ["held_out_dataset", "crop_image", "collect", "augmented_crop", "format_table", "load_history",
           "plot_training", "grasp_vector", "draw_grasp", "draw_grasp_pair", "grasp_explorer", "draw_maps_view",
           "maps_explorer", "inside_mask", "gates_off", "attention_maps", "alpha_inside_outside",
           "attention_summary", "plot_alpha_histograms", "draw_attention_grid", "attention_explorer", "explain", "plot_jaccard_sweep",
           "metric_explorer"]
