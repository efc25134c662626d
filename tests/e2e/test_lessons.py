"""Lessons 05 and 04 in a real JupyterLab, driven by headless Chromium (quick mode).

What a student does, checked end to end on temporary copies of ``notebooks/``:

* ``05_evaluation.ipynb``: Run All Cells; the "Jaccard threshold" slider renders;
  raising it changes the threshold and the **accuracy** in the text under the
  sliders (never upwards: raising J can only lower accuracy) and redraws the
  figure; the point-metric cell, rerun as its text invites, follows the slider;
  no error anywhere (cells, widget callbacks, kernel log).
* ``04_attention_maps.ipynb``: Run All Cells; the AGN vs alpha-supervised AGN
  comparison figure appears; a hint opens on click (a ``<details>`` summary is
  clicked and its text becomes visible); the attention explorer shows one figure,
  live, under its controls (no static copy), its gate dropdown's labels uncut; the
  opacity slider and the "switch gate 1 off" box redraw it and update its text; no
  error anywhere.

A failed test leaves a screenshot in ``test-artifacts/e2e/<test>/`` (``--screenshot on``:
every test). The kernel runs with ``AGN_LITE_QUICK=1`` (set by the harness) and the
shipped weights ``agn_lite/weights/{agn,fcn,agn_att}_rgb.pt``.
"""

from __future__ import annotations

import contextlib
import re

import pytest
from jupyter_harness import (
    REPO_ROOT,
    assert_no_error_outputs,
    cell_outputs,
    find_cell,
    find_slider,
    move_slider,
    open_and_run,
    set_slider_readout,
    slider_readout,
    wait_for_kernel_idle,
    widget_with_text,
)
from playwright.sync_api import Error as PlaywrightError
from playwright.sync_api import expect

pytestmark = [pytest.mark.e2e, pytest.mark.slow]  # browser tests: the slow stage

NOTEBOOK = ".jp-NotebookPanel:not(.lm-mod-hidden) .jp-Notebook"  # the notebook tab on show

WEIGHTS = [REPO_ROOT / "agn_lite" / "weights" / f"{m}_rgb.pt" for m in ("agn", "fcn", "agn_att")]

# "AGN accuracy 87.5% (7 of 8 images)  |  FCN accuracy ..." then "... IoU > 0.25 and angle within 30 deg ..."
ACCURACY = re.compile(r"(\S+) accuracy (\d+(?:\.\d+)?)% \((\d+) of (\d+) images\)")
THRESHOLD = re.compile(r"IoU > (\d\.\d\d) and angle within (\d+) deg")


@pytest.fixture(scope="module", autouse=True)
def _lesson_inputs(synthetic_data):
    """The shipped weights must exist (the lessons load them); the synthetic set is
    generated before the first lesson (``synthetic_data``), not inside its cell timeout."""
    missing = [str(p.relative_to(REPO_ROOT)) for p in WEIGHTS if not p.is_file()]
    if missing:
        pytest.fail(f"shipped weights missing: {', '.join(missing)} (lessons 04/05 load them)", pytrace=False)


def _stderr_outputs(page) -> list[str]:
    """Texts of stderr outputs (warnings...) shown in the current notebook."""
    nb = page.locator(".jp-NotebookPanel:not(.lm-mod-hidden) .jp-Notebook").first
    return [
        el.inner_text() for el in nb.locator('.jp-RenderedText[data-mime-type="application/vnd.jupyter.stderr"]').all()
    ]


def _truncated_labels(page) -> list[str]:
    """Widget descriptions cut off with an ellipsis ("angle tolerance (..."): wider than their box."""
    return page.evaluate(
        """() => Array.from(document.querySelectorAll(
                   '.jp-NotebookPanel:not(.lm-mod-hidden) .jupyter-widgets label.widget-label'))
               .filter(l => l.offsetParent !== null && l.scrollWidth > l.clientWidth + 1)
               .map(l => `${l.textContent.trim()} (${l.scrollWidth} px in ${l.clientWidth} px)`)"""
    )


def _cut_dropdown_options(page) -> list[str]:
    """Dropdown options whose text is wider than the visible ``<select>`` leaves for it
    (its width less its padding, which holds the arrow): shown cut off when chosen."""
    return page.evaluate(
        """() => {
             const ctx = document.createElement('canvas').getContext('2d');
             return Array.from(document.querySelectorAll(
                 '.jp-NotebookPanel:not(.lm-mod-hidden) .jupyter-widgets.widget-dropdown select'))
               .filter(s => s.offsetParent !== null)
               .flatMap(s => {
                 const style = getComputedStyle(s);
                 ctx.font = `${style.fontWeight} ${style.fontSize} ${style.fontFamily}`;
                 const room = s.clientWidth - parseFloat(style.paddingLeft) - parseFloat(style.paddingRight);
                 return Array.from(s.options)
                   .map(o => [o.text, Math.ceil(ctx.measureText(o.text).width)])
                   .filter(([, width]) => width > room)
                   .map(([text, width]) => `${text} (${width} px in ${room} px)`);
               });
           }"""
    )


def _assert_clean(page, lab, log_start: int) -> None:
    """No error output, no failed widget, no callback traceback, no warning printed to a
    student, no control label cut off."""
    assert_no_error_outputs(page)
    lab.assert_no_kernel_errors(since=log_start)
    noise = _stderr_outputs(page)
    assert not noise, "stderr output (warnings?) shown to the student:\n\n" + "\n-----\n".join(t[:1500] for t in noise)
    cut = _truncated_labels(page)
    assert not cut, f"widget labels cut off: {cut}"


def _read_metric_text(text: str) -> tuple[float, dict[str, float]]:
    """(threshold shown, {model: accuracy %}) from the metric explorer's text."""
    m = THRESHOLD.search(text)
    assert m, f"no 'IoU > J and angle within ...' in the accuracy text: {text!r}"
    acc = {name: float(pct) for name, pct, _, _ in ACCURACY.findall(text)}
    assert acc, f"no 'MODEL accuracy X% (k of n images)' in the accuracy text: {text!r}"
    for name, pct, k, n in ACCURACY.findall(text):
        assert abs(100 * int(k) / int(n) - float(pct)) < 0.06, f"{name}: {pct}% is not {k} of {n}"
    return float(m.group(1)), acc


def _widget_image(cell):
    """The <img> inside the (live) view's Output widget of a cell; the cell's first
    output is the static copy, also an <img>, which must not be confused with it."""
    img = cell_outputs(cell).locator(".widget-output img").first
    expect(img).to_be_visible(timeout=30_000)
    assert img.evaluate("el => el.complete && el.naturalWidth") > 200, "view figure <img> did not load"
    return img


def _wait_src_change(page, img, before: str, what: str) -> str:
    """Wait (up to 20 s) until the figure ``img`` shows something new; returns its new ``src``."""
    # the <img> may be replaced rather than updated, and the wait time out: look it up again below
    with contextlib.suppress(PlaywrightError):
        page.wait_for_function(
            "([el, before]) => el.isConnected && el.src !== before", arg=[img.element_handle(), before], timeout=20_000
        )
    after = img.get_attribute("src")
    if not after or after == before:
        raise AssertionError(f"the figure did not change after {what}")
    return after


def test_05_evaluation_jaccard_slider_changes_accuracy(page, jupyter_lab):
    lab = jupyter_lab
    log_start = lab.log_offset()
    open_and_run(page, lab, "notebooks/05_evaluation.ipynb")

    slider = find_slider(page, "Jaccard threshold")
    assert slider_readout(slider) == "0.25"
    text = widget_with_text(page, ACCURACY)
    expect(text).to_be_visible()
    j0, acc0 = _read_metric_text(text.inner_text())
    assert j0 == 0.25 and set(acc0) >= {"AGN", "FCN"}, (j0, acc0)
    assert any(a > 0 for a in acc0.values()), (
        f"every model scores 0% at J > 0.25 ({acc0}): the shipped weights cannot show a threshold effect"
    )

    cell = find_cell(page, "explorers.metric_explorer(")
    src0 = _widget_image(cell).get_attribute("src")

    # 1) the keyboard, as a student would: 0.25 -> 0.45 (Table I's range)
    assert move_slider(page, slider, +4) == "0.45"
    assert_no_error_outputs(page)  # a callback that raised: its traceback, which no cell shows
    expect(text).to_contain_text("IoU > 0.45", timeout=20_000)  # a dead callback leaves "0.25" here
    j1, acc1 = _read_metric_text(text.inner_text())
    assert j1 == 0.45
    for name, a in acc1.items():
        assert a <= acc0[name], f"{name}: accuracy rose from {acc0[name]}% to {a}% when J went 0.25 -> 0.45"
    _wait_src_change(page, _widget_image(cell), src0, "moving the Jaccard threshold")

    # the point-metric cell invites a rerun after moving the sliders: after Run All (which added
    # GG-CNN to `nets` further down) it must rerun cleanly and follow the sliders
    wait_for_kernel_idle(page)
    point = find_cell(page, "point metric {100 * view.point_accuracy")
    point.locator(".jp-InputArea-editor").click()
    page.keyboard.press("Shift+Enter")
    expect(cell_outputs(point).first).to_contain_text("(J > 0.45)", timeout=30_000)
    wait_for_kernel_idle(page)
    assert_no_error_outputs(page)
    assert "GG-CNN" not in cell_outputs(point).first.inner_text()  # the explorer's models, as before

    # 2) typed into the readout: a threshold few predicted rectangles clear, so accuracy must drop
    assert set_slider_readout(page, slider, 0.9) == "0.90"
    expect(text).to_contain_text("IoU > 0.90", timeout=20_000)
    _, acc2 = _read_metric_text(text.inner_text())
    for name, a in acc2.items():
        assert a <= acc1[name], f"{name}: accuracy rose from {acc1[name]}% to {a}% when J went 0.45 -> 0.90"
    assert acc2 != acc0, f"the displayed accuracy did not change between J > 0.25 ({acc0}) and J > 0.90 ({acc2})"
    assert any(acc2[n] < acc0[n] for n in acc0 if acc0[n] > 0), (acc0, acc2)

    # back to the lesson's default: the same accuracy as at the start
    assert set_slider_readout(page, slider, 0.25) == "0.25"
    expect(text).to_contain_text("IoU > 0.25", timeout=20_000)
    assert _read_metric_text(text.inner_text())[1] == acc0
    wait_for_kernel_idle(page)

    _assert_clean(page, lab, log_start)


def _cell_figure(cell):
    """The one figure (``<img>``) a cell drew, once it has loaded."""
    img = cell_outputs(cell).locator("img")
    expect(img).to_have_count(1, timeout=30_000)
    expect(img).to_be_visible()
    assert img.evaluate("el => el.complete && el.naturalWidth") > 200, "figure <img> did not load"
    return img


def test_04_attention_maps_view_shows_and_redraws(page, jupyter_lab):
    lab = jupyter_lab
    log_start = lab.log_offset()
    open_and_run(page, lab, "notebooks/04_attention_maps.ipynb")

    # the paper-faithful AGN next to the alpha-supervised one: one figure
    comparison = find_cell(page, "figures.draw_attention_grid(MODELS")
    comparison.scroll_into_view_if_needed()
    _cell_figure(comparison)

    # a hint stays closed until its summary is clicked, then its text shows
    hint = page.locator(f"{NOTEBOOK} .jp-MarkdownOutput details").filter(has=page.locator("summary", has_text="Hint 1"))
    assert hint.count() >= 3, f"{hint.count()} 'Hint 1' <details> in the rendered markdown (one per exercise)"
    hint = hint.first
    body = hint.get_by_text("Build one boolean mask")
    expect(body).to_be_hidden()
    hint.locator("summary").click()
    expect(body).to_be_visible()
    assert hint.evaluate("el => el.open")

    cell = find_cell(page, "explorers.attention_explorer(")
    img = _widget_image(cell)  # the live view's attention figure
    expect(cell_outputs(cell).locator("img")).to_have_count(1)  # under its controls, no static copy beside it
    expect(cell_outputs(cell).locator(".widget-dropdown")).to_have_count(2)
    assert not _cut_dropdown_options(page), f"dropdown labels cut off: {_cut_dropdown_options(page)}"
    src0 = img.get_attribute("src")
    info = widget_with_text(page, re.compile(r"alpha1 \(56x56\): mean \d"))  # gate 1 works at H/4
    expect(info).to_be_visible()

    opacity = find_slider(page, "overlay opacity")
    assert slider_readout(opacity) == "0.6"
    assert move_slider(page, opacity, -3) == "0.3"
    src1 = _wait_src_change(page, _widget_image(cell), src0, "moving the overlay opacity")

    gate1 = cell.locator(".widget-checkbox", has_text="switch gate 1 off").locator("input[type=checkbox]")
    gate1.check()
    wait_for_kernel_idle(page)
    expect(widget_with_text(page, "gate 1 is switched off")).to_be_visible(timeout=20_000)
    expect(widget_with_text(page, "the quality map changed by up to")).to_be_visible()
    _wait_src_change(page, _widget_image(cell), src1, "switching gate 1 off")
    gate1.uncheck()
    wait_for_kernel_idle(page)
    expect(info).to_be_visible(timeout=20_000)

    _assert_clean(page, lab, log_start)
