"""Every figure of the lessons and of the report, one function per figure (notebooks 01-05, ``reproduce``).

Pure drawing on matplotlib: each function takes images, grasps, maps or histories (and,
for the attention figures, the AGN whose gates it shows) and either draws on the
``Axes`` it is given, returning them, or makes a new figure and returns it. The
notebooks call them directly, the explorers of :mod:`agn_lite.lessons.explorers` redraw them
live, and ``reproduce`` saves them for its report.

==============================  ========  ================================================
figure                          notebook  what
==============================  ========  ================================================
:func:`plot_rectangles`         01        rectangles on an axis, jaw plates thicker
:func:`draw_grasp`              01        one grasp: corners p0..p3, opening arrow, centre
:func:`draw_grasp_pair`         01        the whole image and a close-up of one grasp
:func:`draw_labels`             01        an image's positive and negative labels, close up
:func:`draw_grasps`             --        rectangles drawn into the pixels (``predict --out``)
:func:`draw_ranked_grasps`      --        grasps drawn by rank, best boldest, numbered (``demo``)
:func:`show_maps`               02        quality, angle and width maps (angle, width grey where q = 0)
:func:`show_targets`            02        the four target channels of ``maps.encode``
:func:`show_quality_maps`       02        a crop and its rectangles beside quality maps
:func:`show_augmentations`      02        random crops of one sample and their quality targets
:func:`draw_maps_view`          02        a crop with its rectangles beside their maps
:func:`to_display`              02        a network input back to a displayable image
:func:`plot_history`            03        training loss, validation accuracy and IoU (Fig. 7)
:func:`plot_comparison`         03        quality map and best grasp per model (Fig. 3 vs 8)
:func:`draw_architecture`       03        the AGN / FCN as boxes and arrows, shapes measured
:func:`plot_seed_spread`        03        accuracy per seed and mean ± sd per model
:func:`plot_budget`             03        test accuracy against training steps, per run
:func:`overlay_attention`       04        alpha over the image
:func:`draw_attention_grid`     04        alpha2 and alpha1 of one or more AGNs, per image
:func:`plot_alpha_histograms`   04        alpha inside the labels vs elsewhere
:func:`draw_attention_view`     04        the attention explorer's figure
:func:`draw_alpha_scales`       04        alpha alone, on the absolute and a stretched scale
:func:`draw_gate_ablations`     04        the quality map with alpha attending, := its mean, := 1
:func:`plot_jaccard_sweep`      05        accuracy against the Jaccard threshold (Table I)
:func:`draw_metric_view`        05        the metric explorer's figure
:func:`draw_failure_gallery`    05        the worst images, labels and top-1 grasp (``evaluate --gallery``)
==============================  ========  ================================================
"""

from .attention_maps import (
    ABLATION_PANELS,
    draw_alpha_scales,
    draw_attention_grid,
    draw_attention_view,
    draw_gate_ablations,
    overlay_attention,
    plot_alpha_histograms,
)
from .common import FAIL_COLOUR, GT_COLOUR, PASS_COLOUR, PRED_COLOUR, PRED_RGB
from .grasp_maps import (
    ANGLE_TICKS,
    MAP_TITLES,
    NO_GRASP,
    depth_to_rgb,
    draw_maps_view,
    show_augmentations,
    show_maps,
    show_quality_maps,
    show_targets,
    to_display,
)
from .metric import draw_failure_gallery, draw_metric_view, plot_jaccard_sweep
from .networks import draw_architecture, plot_budget, plot_comparison, plot_history, plot_seed_spread
from .representation import (
    draw_grasp,
    draw_grasp_pair,
    draw_grasps,
    draw_labels,
    draw_ranked_grasps,
    plot_rectangles,
)

__all__ = [
    "FAIL_COLOUR",
    "GT_COLOUR",
    "PASS_COLOUR",
    "PRED_COLOUR",
    "PRED_RGB",
    "draw_grasp",
    "draw_grasp_pair",
    "draw_grasps",
    "draw_ranked_grasps",
    "draw_labels",
    "plot_rectangles",
    "ANGLE_TICKS",
    "MAP_TITLES",
    "NO_GRASP",
    "depth_to_rgb",
    "draw_maps_view",
    "show_augmentations",
    "show_maps",
    "show_quality_maps",
    "show_targets",
    "to_display",
    "draw_architecture",
    "plot_comparison",
    "plot_history",
    "plot_budget",
    "plot_seed_spread",
    "ABLATION_PANELS",
    "draw_alpha_scales",
    "draw_attention_grid",
    "draw_attention_view",
    "draw_gate_ablations",
    "overlay_attention",
    "plot_alpha_histograms",
    "draw_failure_gallery",
    "draw_metric_view",
    "plot_jaccard_sweep",
]
