"""The notebooks' explorers (notebooks 01-05): controls wired to a figure with ``interactive_output``.

Every explorer is built by one function and returned as an object holding

* ``.widget`` -- the ipywidgets box to display (controls, a text line, the figure);
* the individual controls (``.jaccard``, ``.angle``, ``.gate`` ...): set
  ``control.value`` and the explorer recomputes, in a browser or in a test alike;
* the state of the last update (``.figure``, ``.accuracy``, ``.alphas`` ...).

:class:`View` hands its controls to :func:`ipywidgets.interactive_output`, which calls
the explorer's ``update`` with the controls' values whenever one changes, inside the
``Output`` it returns (cleared first). ``update`` recomputes the state and the text and
returns one fresh figure, drawn by :mod:`agn_lite.lessons.figures`; the explorer shows it and
closes it, so nothing is shown twice or goes stale. A notebook shows an explorer by ending a
cell with it: its display carries the widget and the current figure as a PNG, and a front
end that cannot render widgets (GitHub, nbconvert, a JupyterLab without the widget
extension) shows the figure instead.

==========================  ========  ======================================================
explorer                    notebook  controls
==========================  ========  ======================================================
:func:`grasp_explorer`      01        ``x``, ``y``, ``angle``, ``width``, ``length``
:func:`maps_explorer`       02        ``shrink``, ``rotation``, ``zoom``
:func:`attention_explorer`  04        ``image``, ``gate``, ``opacity``, ``stretch``, ``gate1_off``, ``gate2_off``
:func:`metric_explorer`     05        ``jaccard``, ``angle``, ``model``
==========================  ========  ======================================================

Also here: :func:`grasp_vector` (notebook 01) and :func:`format_table` (notebooks 03-05),
the text the lessons show beside their figures.

The explorers start without torch (notebook 01 needs none): :mod:`agn_lite.lessons.examples`,
which loads it, is imported by the two explorers that use it, when they first draw.
"""

from __future__ import annotations

import base64
import html
import io
import math
from types import SimpleNamespace

import ipywidgets as widgets
import matplotlib.pyplot as plt
import numpy as np
from IPython.display import HTML, display

from .. import checks
from ..analysis.alpha import GATES, alpha_inside_outside, attention_maps
from ..grasp import Grasp, GraspRectangle
from ..images import MAX_CROP_SIDE
from ..maps import decode, detect_grasps, draw_maps
from ..metrics import match_table, point_correct
from . import figures

LABEL_STYLE = {"description_width": "150px"}


def grasp_vector(grasp: Grasp) -> str:
    """The image grasp g~ = {(u, v), theta~, w~, q~} as one line of text (notebook 01)."""
    q = "-" if grasp.quality is None else f"{grasp.quality:.2f}"
    return (
        f"g~ = (u, v, theta~, w~, q~) = ({grasp.x:.1f} px, {grasp.y:.1f} px, "
        f"{math.degrees(grasp.angle):.1f} deg, {grasp.width:.1f} px, {q})"
    )


def format_table(header, rows, caption: str = "") -> HTML:
    """A small HTML table (``rows`` of cells; floats: one decimal from 1 up, else two) for notebooks 03-05."""

    def cell(v):
        if v is None:
            return "&ndash;"
        if isinstance(v, float):  # 87.5 -> "87.5", -8.0 -> "-8.0", 0.62 -> "0.62", 0.02 -> "0.02"
            return f"{v:.1f}" if v == 0 or abs(v) >= 1 else f"{v:.2f}"
        return html.escape(str(v))

    head = "".join(f"<th style='padding:2px 10px'>{html.escape(str(h))}</th>" for h in header)
    body = "".join(
        "<tr>" + "".join(f"<td style='padding:2px 10px;text-align:right'>{cell(v)}</td>" for v in row) + "</tr>"
        for row in rows
    )
    cap = f"<caption style='caption-side:top;text-align:left'>{html.escape(caption)}</caption>" if caption else ""
    return HTML(f"<table>{cap}<tr>{head}</tr>{body}</table>")


# --- the explorer machinery --------------------------------------------------------------


class View:
    """Base class: ``controls`` wired to :meth:`update` by ``widgets.interactive_output``.

    A subclass builds its controls and text widgets, then calls :meth:`_connect`;
    ``self.output`` is the ``Output`` that always holds exactly the latest figure.
    """

    figure = None
    error = None  # why the last draw failed, in one line (None when it worked)

    def _connect(self, **controls) -> widgets.Output:
        self.output = widgets.interactive_output(self._redraw, controls)
        return self.output

    def _redraw(self, **values) -> None:
        try:
            figure = self.update(**values)
        except Exception as e:  # noqa: BLE001 -- shown in the explorer as one line; the notebook keeps running
            self.error = f"{type(self).__name__} could not draw: {type(e).__name__}: {e}".replace("\n", " ")
            print(self.error)
            return
        self.figure, self.error = figure, None
        display(self.figure)
        plt.close(self.figure)

    def update(self, **values):  # pragma: no cover - overridden
        """Recompute the state and the text from the controls' ``values``; return the new figure."""
        raise NotImplementedError

    def _repr_mimebundle_(self, include=None, exclude=None):
        """The live widget, and the current figure as a PNG for front ends that cannot show widgets.

        A front end shows the richest kind it can render: JupyterLab and VS Code the widget,
        a static viewer (or a JupyterLab whose widget extension is missing) the figure. So
        each explorer is one figure, under its controls, with no static copy beside it.
        """
        bundle = self.widget._repr_mimebundle_(include=include, exclude=exclude)
        if self.figure is None:  # the first draw failed: say why, instead of a figure that is not there
            return bundle | {"text/plain": self.error or f"{type(self).__name__}: no figure drawn yet"}
        buffer = io.BytesIO()
        self.figure.savefig(buffer, format="png", dpi=72, bbox_inches="tight")
        return bundle | {"image/png": base64.b64encode(buffer.getvalue()).decode("ascii")}


def _slider(kind, description, value, lo, hi, step, width="440px", **kwargs):
    look = {"style": LABEL_STYLE, "layout": widgets.Layout(width=width), "continuous_update": False}
    return kind(value=value, min=lo, max=hi, step=step, description=description, **look, **kwargs)


# --- notebook 01: a grasp and its rectangle ---------------------------------------------


class GraspExplorer(View):
    """Notebook 01: move, rotate and resize a grasp; see its rectangle and its 5-D vector."""

    def __init__(self, image, grasp: Grasp):
        self.image = image
        height, width = image.shape[:2]
        self.quality = 1.0 if grasp.quality is None else grasp.quality
        self.x = _slider(widgets.FloatSlider, "centre u (px)", round(grasp.x), 0, width - 1, 1)
        self.y = _slider(widgets.FloatSlider, "centre v (px)", round(grasp.y), 0, height - 1, 1)
        self.angle = _slider(widgets.IntSlider, "angle (deg)", round(math.degrees(grasp.angle)), -180, 180, 5)
        self.width = _slider(widgets.FloatSlider, "width w (px)", round(grasp.width), 4, 200, 2)
        self.length = _slider(widgets.FloatSlider, "jaw length (px)", round(grasp.length), 4, 100, 2)
        self.vector_text = widgets.HTML()
        controls = {"x": self.x, "y": self.y, "angle": self.angle, "width": self.width, "length": self.length}
        self.widget = widgets.VBox([*controls.values(), self.vector_text, self._connect(**controls)])

    def update(self, x, y, angle, width, length):
        self.grasp = Grasp(x, y, math.radians(angle), width, length, self.quality)
        self.rectangle = self.grasp.to_rectangle()
        wrapped = ""
        if abs(angle - math.degrees(self.grasp.angle)) > 1e-6:
            wrapped = (
                f" (the slider says {angle} deg: turned by 180 deg it is the same grasp, "
                f"so theta~ is kept in [-90, 90) deg)"
            )
        corners = " &nbsp; ".join(f"p{i} ({px:.1f}, {py:.1f})" for i, (px, py) in enumerate(self.rectangle.corners))
        self.vector_text.value = (
            f"<code>{html.escape(grasp_vector(self.grasp))}</code>{wrapped}<br>Cornell corners: {corners}"
        )
        return figures.draw_grasp_pair(self.image, self.grasp)


def grasp_explorer(image: np.ndarray, grasp) -> GraspExplorer:
    """Sliders for a grasp's centre, angle, width and jaw length on ``image`` (notebook 01).

    Returns a :class:`GraspExplorer`: controls ``.x``, ``.y``, ``.angle`` (degrees),
    ``.width``, ``.length``; state ``.grasp``, ``.rectangle``, ``.vector_text`` (HTML),
    ``.figure``; ``.widget`` to display.
    """
    checks.image(image, "grasp_explorer: image")
    grasp = grasp.to_grasp(quality=1.0) if isinstance(grasp, GraspRectangle) else grasp
    return GraspExplorer(image, grasp)


# --- notebook 02: rectangles to maps -----------------------------------------------------


class MapsExplorer(View):
    """Notebook 02: shrink factor, rotation and zoom, and the maps drawn from the moved rectangles."""

    SHRINKS = (("1/5", 0.2), ("1/4", 0.25), ("1/3", 1 / 3), ("1/2", 0.5), ("2/3", 2 / 3), ("1 (all)", 1.0))

    def __init__(self, image, rectangles, size: int = 224, centre=None):
        self.image, self.source, self.size, self.centre = image, list(rectangles), size, centre
        self.shrink = widgets.SelectionSlider(
            options=self.SHRINKS,
            value=1 / 3,
            description="shrink factor",
            continuous_update=False,
            style=LABEL_STYLE,
            layout=widgets.Layout(width="440px"),
        )
        self.rotation = _slider(widgets.IntSlider, "rotation (deg)", 0, -180, 180, 15)
        self.zoom = _slider(widgets.FloatSlider, "zoom", 1.0, 0.6, 1.6, 0.1, readout_format=".1f")
        self.stats_text = widgets.HTML()
        output = self._connect(shrink=self.shrink, rotation=self.rotation, zoom=self.zoom)
        self.widget = widgets.VBox([self.shrink, self.rotation, self.zoom, self.stats_text, output])

    def update(self, shrink, rotation, zoom):
        # imported here, not at the top: examples loads torch (see the module docstring)
        from .examples import augmented_crop

        self.crop, self.rectangles, _ = augmented_crop(self.image, self.source, rotation, zoom, self.centre, self.size)
        self.maps = draw_maps(self.rectangles, self.crop.shape, shrink=shrink)
        q, _, width = self.maps
        on = q > 0
        widths = width[on]
        span = (
            f"widths {widths.min():.0f}-{widths.max():.0f} px, stored as {widths.min() / 150:.2f}-"
            f"{widths.max() / 150:.2f}"
            if on.any()
            else "no pixel inside"
        )
        self.stats_text.value = (
            f"quality = 1 on {on.sum()} of {q.size} pixels ({100 * on.mean():.1f}%); {span}. "
            f"Image turned by {rotation} deg and zoomed x{zoom:.1f}: "
            f"the rectangles, so the angles and widths in the maps, moved with it."
        )
        return figures.draw_maps_view(self.crop, self.rectangles, self.maps, shrink)


def maps_explorer(image: np.ndarray, rectangles, size: int = 224, centre=None) -> MapsExplorer:
    """Sliders for the centre-third shrink factor, a rotation and a zoom of the crop (notebook 02).

    Returns a :class:`MapsExplorer`: controls ``.shrink``, ``.rotation`` (degrees),
    ``.zoom``; state ``.crop``, ``.rectangles`` (in crop pixels), ``.maps``
    (quality, angle, width), ``.stats_text``, ``.figure``; ``.widget`` to display.
    """
    checks.image(image, "maps_explorer: image")
    checks.not_empty(rectangles, "maps_explorer: rectangles", "grasp rectangles")
    checks.count(size, "maps_explorer: size", maximum=MAX_CROP_SIDE)
    if centre is not None:
        centre = checks.point(centre, "maps_explorer: centre")
    return MapsExplorer(image, rectangles, size, centre)


# --- notebook 04: attention maps --------------------------------------------------------


class AttentionExplorer(View):
    """Notebook 04: the attention coefficients of each gate over the image, and gates switched off."""

    def __init__(self, model, data: SimpleNamespace, name: str = "AGN"):
        self.model, self.data, self.name = model, data, name
        options = [(f"image {k} (id {i})", k) for k, i in enumerate(data.ids)]
        self.image = widgets.Dropdown(
            options=options, value=0, description="image", style=LABEL_STYLE, layout=widgets.Layout(width="340px")
        )
        self.gate = widgets.Dropdown(  # as wide as the image's: "gate 2 (coarse, H/8)" fits, uncut
            options=[(v, k) for k, v in GATES.items()],
            value=1,
            description="gate shown",
            style=LABEL_STYLE,
            layout=widgets.Layout(width="340px"),
        )
        self.opacity = _slider(widgets.FloatSlider, "overlay opacity", 0.6, 0.0, 1.0, 0.1, readout_format=".1f")
        self.gate1_off = widgets.Checkbox(value=False, description="switch gate 1 off (alpha1 := 1)", indent=False)
        self.gate2_off = widgets.Checkbox(value=False, description="switch gate 2 off (alpha2 := 1)", indent=False)
        self.stretch = widgets.Checkbox(value=True, description="stretch the colours to alpha's range", indent=False)
        self.info = widgets.HTML()
        self._cache: dict = {}
        output = self._connect(
            image=self.image,
            gate=self.gate,
            opacity=self.opacity,
            stretch=self.stretch,
            gate1_off=self.gate1_off,
            gate2_off=self.gate2_off,
        )
        self.widget = widgets.VBox(
            [
                widgets.HBox([self.image, self.gate]),
                widgets.HBox([self.opacity, self.stretch]),
                widgets.HBox([self.gate1_off, self.gate2_off]),
                self.info,
                output,
            ]
        )

    def _run(self, index, off):
        key = (index, off)
        if key not in self._cache:
            from ..models import switch_gates  # noqa: PLC0415 (torch is loaded by the explorer's first draw)

            with switch_gates(self.model, "ones", *off):
                self._cache[key] = attention_maps(self.model, self.data.inputs[index])
        return self._cache[key]

    def update(self, image, gate, opacity, stretch, gate1_off, gate2_off):
        index = image
        off = tuple(k for k, box in ((1, gate1_off), (2, gate2_off)) if box)
        output, self.alphas = self._run(index, off)
        reference, _ = self._run(index, ())
        self.alpha = self.alphas[gate]
        self.maps = decode(*output)
        self.reference_maps = decode(*reference)
        grasps = detect_grasps(*self.maps)
        self.grasp = grasps[0] if grasps else None
        picture, truths = self.data.images[index], self.data.truths[index]
        inside, outside = alpha_inside_outside(self.alpha, truths, picture.shape)
        self.alpha_inside, self.alpha_outside = inside, outside
        change_q = self.maps[0] - self.reference_maps[0]
        self.quality_change = float(np.abs(change_q).max())
        if gate in off:
            text = f"gate {gate} is switched off: alpha{gate} = 1 everywhere (the skip passes unchanged)."
        else:
            text = (
                f"alpha{gate} ({self.alpha.shape[1]}x{self.alpha.shape[0]}): mean {self.alpha.mean():.2f}, "
                f"from {self.alpha.min():.2f} to {self.alpha.max():.2f}; inside the ground-truth rectangles "
                f"{inside:.2f}, elsewhere {outside:.2f}."
            )
        if off:
            text += (
                f"<br>Gate(s) {', '.join(map(str, off))} off: the quality map changed by up to "
                f"{self.quality_change:.2f}."
            )
        if self.grasp is not None:
            best = max(match_table(self.grasp, truths)[0], default=0.0)
            raw = (
                " (above 1: the network's raw output, a regression nothing bounds; the map's colours stop at 1)"
                if self.grasp.quality > 1
                else ""
            )
            text += f"<br>Best grasp: quality {self.grasp.quality:.2f}{raw}, IoU with the closest label {best:.2f}."
        self.info.value = text
        return figures.draw_attention_view(
            picture, truths, self.alpha, self.maps[0], change_q, self.grasp, index, gate, off, opacity, stretch
        )


def attention_explorer(model, data: SimpleNamespace, name: str = "AGN") -> AttentionExplorer:
    """Dropdowns for the image and the gate, an opacity slider and gate switches (notebook 04).

    ``data`` comes from :func:`agn_lite.lessons.examples.collect` (images, inputs, truths).
    Returns an :class:`AttentionExplorer`: controls ``.image``, ``.gate`` (1 or 2),
    ``.opacity``, ``.stretch`` (colours over alpha's own range), ``.gate1_off``,
    ``.gate2_off``; state ``.alphas`` (``{1: alpha1, 2: alpha2}``), ``.alpha`` (the shown
    gate's), ``.maps`` / ``.reference_maps`` (decoded, with the switches / with all gates
    on), ``.grasp``, ``.alpha_inside`` / ``.alpha_outside``, ``.info`` (HTML), ``.figure``;
    ``.widget`` to display.
    """
    checks.gated(model, "attention_explorer: model")
    return AttentionExplorer(model, data, name)


# --- notebook 05: the rectangle metric, live ---------------------------------------------


class MetricExplorer(View):
    """Notebook 05: the Jaccard threshold and angle tolerance, and the accuracy they give, live."""

    def __init__(self, data: SimpleNamespace, show: int = 8):
        self.data, self.show = data, min(show, len(data.images))
        names = list(data.grasps)
        self.jaccard = _slider(widgets.FloatSlider, "Jaccard threshold", 0.25, 0.05, 0.95, 0.05, readout_format=".2f")
        self.angle = _slider(widgets.IntSlider, "angle tolerance (deg)", 30, 5, 90, 5)
        self.model = widgets.Dropdown(options=names, value=names[0], description="images of", style=LABEL_STYLE)
        self.accuracy_text = widgets.HTML()
        output = self._connect(jaccard=self.jaccard, angle=self.angle, model=self.model)
        self.widget = widgets.VBox([self.jaccard, self.angle, self.model, self.accuracy_text, output])

    def update(self, jaccard, angle, model):
        # imported here, not at the top: examples loads torch (see the module docstring)
        from .examples import explain

        truths = self.data.truths
        self.results = {
            name: [explain(g, t, jaccard, angle) for g, t in zip(grasps, truths)]
            for name, grasps in self.data.grasps.items()
        }
        self.passed = {name: np.array([r[0] for r in rs]) for name, rs in self.results.items()}
        self.accuracy = {name: float(p.mean()) for name, p in self.passed.items()}
        self.point_accuracy = {
            name: float(np.mean([bool(g) and point_correct(g, t) for g, t in zip(grasps, truths)]))
            for name, grasps in self.data.grasps.items()
        }
        parts = [
            f"<b>{html.escape(name)}</b> accuracy {100 * acc:.1f}% ({int(self.passed[name].sum())} of "
            f"{len(self.passed[name])} images)"
            for name, acc in self.accuracy.items()
        ]
        points = ", ".join(f"{n} {100 * a:.0f}%" for n, a in self.point_accuracy.items())
        self.accuracy_text.value = (
            " &nbsp;|&nbsp; ".join(parts)
            + f"<br>rectangle metric: IoU &gt; {jaccard:.2f} and angle within {angle} deg of "
            f"the same label. (Point metric, centre within 20 px, ignores both: {points}.)"
        )
        return figures.draw_metric_view(
            model, self.data.images, truths, self.data.grasps[model], self.results[model], jaccard, self.show
        )


def metric_explorer(data: SimpleNamespace, show: int = 8) -> MetricExplorer:
    """Sliders "Jaccard threshold" and "angle tolerance (deg)" recomputing accuracy live (notebook 05).

    ``data`` comes from :func:`agn_lite.lessons.examples.collect` (one or more models' grasps
    on the same images). Returns a :class:`MetricExplorer`: controls ``.jaccard``,
    ``.angle``, ``.model`` (whose images are drawn); state ``.accuracy`` (``{name:
    fraction}``), ``.passed`` (``{name: bool array}``), ``.results`` (per image ``(passed,
    best IoU, reason)``), ``.point_accuracy``, ``.accuracy_text`` (HTML, e.g. "AGN accuracy
    87.5% ..."), ``.figure``; ``.widget`` to display.
    """
    if not data.grasps:
        raise ValueError("collect() the grasps of at least one model first")
    return MetricExplorer(data, show)
