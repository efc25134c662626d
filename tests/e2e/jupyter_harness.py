"""What the browser tests need that pytest-playwright does not know: JupyterLab.

pytest-playwright gives the tests a Chromium ``page`` (and screenshots on failure);
this module adds the JupyterLab side:

* the server: ``start_jupyter_lab`` / ``stop_jupyter_lab`` run JupyterLab from *this*
  Python on 127.0.0.1, a free port and a random token, with private Jupyter folders
  (nothing of the user's set-up leaks in) and ``AGN_LITE_QUICK=1`` for the kernels;
* the page: ``open_notebook`` / ``run_all_cells`` / ``open_and_run``, the checks
  ``assert_no_error_outputs`` and ``JupyterLab.assert_no_kernel_errors``, and helpers
  to find cells, widgets and sliders and to move sliders.

It catches what running a notebook with nbclient cannot: widgets that never render,
callbacks that do not update the page, errors raised inside a widget callback.
The pytest fixtures that use it live in ``conftest.py``.
"""

from __future__ import annotations

import json
import os
import re
import secrets
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import quote

REPO_ROOT = Path(__file__).resolve().parents[2]

# JupyterLab user settings. Why each one:
# no news / update toasts (they would cover widgets, and there is no internet anyway),
# a fixed theme, every cell kept in the DOM (the default "windowing" detaches cells that
# are off screen, and locators cannot find them), the kernel started without a dialog,
# no autosave (the copies stay as they were), no extension manager (it calls PyPI).
LAB_SETTINGS: dict[str, dict] = {
    "@jupyterlab/apputils-extension/notification": {
        "fetchNews": "false",
        "checkForUpdates": False,
        "doNotDisturbMode": True,
    },
    "@jupyterlab/apputils-extension/themes": {"theme": "JupyterLab Light", "adaptive-theme": False},
    "@jupyterlab/notebook-extension/tracker": {"windowingMode": "none", "autoStartDefaultKernel": True},
    "@jupyterlab/docmanager-extension/plugin": {"autosave": False, "confirmClosingDocument": False},
    "@jupyterlab/extensionmanager-extension/plugin": {"enabled": False},
}

# Tracebacks the kernel writes to its stderr (which lands in the server's log) but no
# cell shows, e.g. when a comm handler raises.
KERNEL_LOG_ERRORS = re.compile(
    r"^Traceback \(most recent call last\):|Exception in comm_msg|Error in (?:observer|callback)", re.MULTILINE
)


# --------------------------------------------------------------------------
# the server
# --------------------------------------------------------------------------


@dataclass
class JupyterLab:
    """A running JupyterLab server (made by ``start_jupyter_lab``)."""

    base_url: str  # "http://127.0.0.1:PORT/"
    token: str = field(repr=False)
    root_dir: Path  # the temporary folder it serves
    log_path: Path  # the server's and its kernels' stdout + stderr
    proc: subprocess.Popen = field(repr=False)

    def api(self, method: str, path: str):
        """Call JupyterLab's REST API (``/api/...``); returns the decoded JSON answer."""
        request = urllib.request.Request(
            f"{self.base_url}api/{path}", method=method, headers={"Authorization": f"token {self.token}"}
        )
        with urllib.request.urlopen(request, timeout=10) as response:
            body = response.read()
        return json.loads(body) if body else None

    def shutdown_all_kernels(self) -> None:
        """Shut down every kernel of the server, so that the next test starts from none."""
        for kernel in self.api("GET", "kernels"):
            self.api("DELETE", f"kernels/{kernel['id']}")

    def log_offset(self) -> int:
        """Where the log ends now: pass it to ``assert_no_kernel_errors(since=...)``."""
        return self.log_path.stat().st_size

    def assert_no_kernel_errors(self, since: int = 0) -> None:
        """Fail if a kernel wrote a traceback to the server's log after offset ``since``."""
        with open(self.log_path, "rb") as log:
            log.seek(since)
            text = log.read().decode("utf-8", errors="replace")
        hits = [text[max(0, m.start() - 200) : m.start() + 1500] for m in KERNEL_LOG_ERRORS.finditer(text)]
        assert not hits, f"kernel traceback(s) in {self.log_path}:\n" + "\n-----\n".join(hits[:3])


def _free_port() -> int:
    """A TCP port nobody listens on right now (the OS picks it)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _prepare_home(home: Path) -> dict:
    """Fill ``home`` with private Jupyter folders; returns the server's environment.

    The kernelspec ``python3`` there runs this very Python (so the kernel imports the
    same agn_lite as the tests), and the JupyterLab settings are ``LAB_SETTINGS``.
    """
    kernel_dir = home / "data" / "kernels" / "python3"
    kernel_dir.mkdir(parents=True)
    kernel = {
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "Python 3 (ipykernel)",
        "language": "python",
        "metadata": {"debugger": False},
    }
    (kernel_dir / "kernel.json").write_text(json.dumps(kernel))
    for plugin, values in LAB_SETTINGS.items():
        path = home / "settings" / f"{plugin}.jupyterlab-settings"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(values))

    env = dict(os.environ)
    # MPLBACKEND=Agg (common in CI) would stop the inline backend: no figure <img>.
    for var in ("JUPYTER_CONFIG_PATH", "JUPYTER_PREFER_ENV_PATH", "JUPYTER_TOKEN", "PYTHONSTARTUP", "MPLBACKEND"):
        env.pop(var, None)
    env.update(
        JUPYTER_CONFIG_DIR=str(home / "config"),
        JUPYTER_DATA_DIR=str(home / "data"),
        JUPYTER_PATH=str(home / "data"),  # searched first: our python3 kernelspec wins
        JUPYTER_RUNTIME_DIR=str(home / "runtime"),
        IPYTHONDIR=str(home / "ipython"),
        AGN_LITE_QUICK="1",  # the lessons' quick mode: small data, few steps
        PYTHONUNBUFFERED="1",  # kernel tracebacks reach the log at once
    )
    return env


def start_jupyter_lab(root_dir: Path, home: Path, log_path: Path, timeout: float = 90) -> JupyterLab:
    """Start JupyterLab serving ``root_dir``; returns once its ``/lab`` page answers.

    ``home`` (an empty folder) gets the private Jupyter folders, ``log_path`` the log.
    Always pair with ``stop_jupyter_lab``.
    """
    env = _prepare_home(home)
    port, token = _free_port(), secrets.token_hex(24)
    cmd = [
        sys.executable,
        "-m",
        "jupyterlab",
        "--no-browser",
        "--ServerApp.ip=127.0.0.1",
        f"--ServerApp.port={port}",
        "--ServerApp.port_retries=0",
        f"--IdentityProvider.token={token}",
        f"--ServerApp.root_dir={root_dir}",
        "--ServerApp.allow_root=True",  # CI runs as root
        # if this process dies without stopping it, the server stops itself later
        "--ServerApp.shutdown_no_activity_timeout=900",
        "--LabApp.expose_app_in_browser=True",  # window.jupyterapp, used by the page helpers
        "--LabApp.news_url=None",
        "--LabApp.check_for_updates_class=jupyterlab.handlers.announcements.NeverCheckForUpdate",
        "--LabApp.extension_manager=readonly",
        f"--LabApp.user_settings_dir={home / 'settings'}",
        f"--LabApp.workspaces_dir={home / 'workspaces'}",
        "--KernelSpecManager.ensure_native_kernel=False",
    ]
    log_path.parent.mkdir(parents=True, exist_ok=True)
    with open(log_path, "w") as log:  # the child keeps its own copy of the file handle
        # own session: a Ctrl-C in the terminal reaches pytest only, which then stops the server
        proc = subprocess.Popen(
            cmd,
            cwd=root_dir,
            env=env,
            stdin=subprocess.DEVNULL,
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
    lab = JupyterLab(f"http://127.0.0.1:{port}/", token, root_dir, log_path, proc)
    deadline = time.monotonic() + timeout
    while True:
        try:
            with urllib.request.urlopen(f"{lab.base_url}lab?token={token}", timeout=5):
                return lab
        except OSError:  # not listening yet (URLError is an OSError)
            pass
        if proc.poll() is not None or time.monotonic() > deadline:
            stop_jupyter_lab(lab)
            raise RuntimeError(f"JupyterLab did not start; its log {log_path}:\n{log_path.read_text()[-4000:]}")
        time.sleep(0.2)


def stop_jupyter_lab(lab: JupyterLab) -> None:
    """Stop the server: its kernels through the API, then SIGTERM (SIGKILL if it hangs).

    No kernel can outlive it: each kernel also exits by itself when the server that
    started it is gone (ipykernel watches its parent process).
    """
    if lab.proc.poll() is None:
        try:
            lab.shutdown_all_kernels()
        except OSError:
            pass  # the SIGTERM below shuts them down too
        lab.proc.send_signal(signal.SIGTERM)
        try:
            lab.proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            os.killpg(lab.proc.pid, signal.SIGKILL)
            lab.proc.wait()


# --------------------------------------------------------------------------
# the page (Playwright's sync API)
# --------------------------------------------------------------------------

# Defines window.__agnState(): the state of the current notebook tab, read from
# window.jupyterapp (exposed by --LabApp.expose_app_in_browser).
_JS_DEFINE_STATE = """
() => {
  window.__agnState = () => {
    const w = window.jupyterapp && window.jupyterapp.shell.currentWidget;
    if (!w || !w.content || !w.sessionContext || !w.context) return null;
    const kernel = w.sessionContext.session && w.sessionContext.session.kernel;
    return {
      path: w.context.path,
      ready: w.context.isReady,
      kernelName: kernel ? kernel.name : null,
      kernelStatus: w.sessionContext.kernelDisplayStatus,
      busyPrompts: Array.from(w.content.node.querySelectorAll('.jp-InputArea-prompt'))
          .filter(p => p.textContent.includes('*')).length,
    };
  };
}
"""

# Records every error and stderr message of the notebook's kernel in window.__agnKernelErrors:
# an exception in a widget callback arrives as an "error" message in reply to a "comm_msg",
# which JupyterLab shows in no cell (only in its Log Console).
_JS_RECORD_KERNEL_ERRORS = """
() => {
  window.__agnKernelErrors = [];
  window.jupyterapp.shell.currentWidget.sessionContext.iopubMessage.connect((_, m) => {
    const type = m.header.msg_type;
    if (type !== 'error' && !(type === 'stream' && m.content.name === 'stderr')) return;
    const raw = type === 'error' ? (m.content.traceback || []).join('\\n') || m.content.evalue : m.content.text;
    window.__agnKernelErrors.push({
      type,
      parent: (m.parent_header && m.parent_header.msg_type) || null,
      text: String(raw).replace(/\\x1b\\[[0-9;]*[A-Za-z]/g, ''),  // no terminal colours
    });
  });
}
"""

_NOTEBOOK = ".jp-NotebookPanel:not(.lm-mod-hidden) .jp-Notebook"  # the notebook tab on show
# a widget's text/plain repr instead of the widget: the widget manager did not render it
_WIDGET_REPR = re.compile(r"^\s*[A-Z]\w*\((?:value|children|layout|description|options|index|max|min)=", re.MULTILINE)
_ERROR_WORDS = re.compile(r"Traceback|\b\w*Error\b")
_WIDGET_FAILURES = ("Error displaying widget", "model not found")


def open_notebook(page, lab: JupyterLab, name: str, timeout: float = 90_000) -> None:
    """Open notebook ``name`` (a path under the server's root) and wait for its idle kernel.

    ``?reset`` makes JupyterLab ignore any saved workspace. From here on, the kernel's
    error messages are recorded for ``assert_no_error_outputs``.
    """
    page.goto(f"{lab.base_url}lab/tree/{quote(name)}?reset&token={lab.token}", wait_until="domcontentloaded")
    page.evaluate(_JS_DEFINE_STATE)
    page.wait_for_function(
        """(name) => {
             const s = window.__agnState();
             return s && s.path === name && s.ready && s.kernelName !== null && s.kernelStatus === 'idle';
           }""",
        arg=name,
        timeout=timeout,
        polling=200,
    )
    kernel = page.evaluate("() => window.__agnState().kernelName")
    assert kernel == "python3", f"{name} opened with kernel {kernel!r}, not python3"
    page.evaluate(_JS_RECORD_KERNEL_ERRORS)
    page.evaluate("() => window.jupyterapp.shell.collapseLeft()")  # room for the notebook
    page.locator(_NOTEBOOK).first.wait_for(state="visible", timeout=timeout)


def run_all_cells(page, timeout: float = 180_000) -> None:
    """JupyterLab's "Run > Run All Cells", then wait until every cell has finished.

    JupyterLab stops at the first cell that raises: that fails with the error outputs.
    """
    page.evaluate(
        """() => {
             window.__agnRunAll = null;
             window.jupyterapp.commands.execute('notebook:run-all-cells').then(
               ok => { window.__agnRunAll = {ok: ok !== false}; },
               err => { window.__agnRunAll = {ok: false}; });
           }"""
    )
    page.wait_for_function("() => window.__agnRunAll !== null", timeout=timeout, polling=200)
    wait_for_kernel_idle(page, timeout=timeout)
    if not page.evaluate("() => window.__agnRunAll.ok"):
        raise AssertionError(
            "Run All Cells stopped on an error:\n\n" + ("\n\n".join(error_outputs(page)) or "(no error output found)")
        )


def open_and_run(page, lab: JupyterLab, name: str, timeout: float = 180_000) -> None:
    """``open_notebook``, ``run_all_cells`` and ``assert_no_error_outputs``: a lesson test's start."""
    open_notebook(page, lab, name, timeout=timeout)
    run_all_cells(page, timeout=timeout)
    assert_no_error_outputs(page)


def wait_for_kernel_idle(page, timeout: float = 120_000, settle_ms: int = 300) -> None:
    """Wait until the kernel is idle and no cell shows ``[*]``, for ``settle_ms`` in a row.

    In a row, because a widget callback can make the kernel busy again right after
    a cell's reply.
    """
    page.wait_for_function(
        """(settle) => {
             const s = window.__agnState();
             const idle = s && s.kernelStatus === 'idle' && s.busyPrompts === 0;
             if (!idle) { window.__agnIdleSince = null; return false; }
             window.__agnIdleSince = window.__agnIdleSince || Date.now();
             return Date.now() - window.__agnIdleSince >= settle;
           }""",
        arg=settle_ms,
        timeout=timeout,
        polling=100,
    )
    page.evaluate("() => { window.__agnIdleSince = null; }")


def error_outputs(page) -> list[str]:
    """Every problem the open notebook shows (an empty list: all is well).

    A traceback or "...Error" in an output, a widget that failed to render or shows as
    plain text, and an error the kernel sent outside any cell (a widget callback's).
    """
    problems = []
    notebook = page.locator(_NOTEBOOK).first
    for text in notebook.locator('.jp-RenderedText[data-mime-type="application/vnd.jupyter.stderr"]').all_inner_texts():
        if _ERROR_WORDS.search(text):
            problems.append("stderr/error output:\n" + text[:3000])
    for text in notebook.locator(".jp-OutputArea-output").all_inner_texts():
        problems += [f"widget failure ({needle!r}):\n" + text[:1000] for needle in _WIDGET_FAILURES if needle in text]
    for text in notebook.locator('.jp-RenderedText[data-mime-type="text/plain"]').all_inner_texts():
        if _WIDGET_REPR.search(text):
            problems.append("widget shown as plain text (widget manager missing?):\n" + text[:500])
    for msg in page.evaluate("() => window.__agnKernelErrors"):
        if msg["parent"] == "execute_request":
            continue  # a cell's own error: its output was checked above
        if msg["type"] == "error" or _ERROR_WORDS.search(msg["text"]):
            problems.append(
                f"kernel {msg['type']} outside any cell (in reply to {msg['parent']}; e.g. a widget callback "
                "raised; JupyterLab shows it only in its Log Console):\n" + msg["text"][-2000:]
            )
    return problems


def assert_no_error_outputs(page) -> None:
    """Fail with the list of ``error_outputs`` when there is any."""
    problems = error_outputs(page)
    assert not problems, f"{len(problems)} problem output(s) in the notebook:\n\n" + "\n\n".join(problems)


def find_cell(page, source_contains: str):
    """Locator of the first cell whose source contains ``source_contains``.

    The source is looked up in the notebook's model, not in the editor's DOM (which may
    not render every line).
    """
    index = page.evaluate(
        """(needle) => window.jupyterapp.shell.currentWidget.content.widgets
             .findIndex(cell => cell.model.sharedModel.getSource().includes(needle))""",
        source_contains,
    )
    assert index >= 0, f"no cell contains {source_contains!r}"
    cell = page.locator(f'{_NOTEBOOK} .jp-Cell[data-windowed-list-index="{index}"]')
    cell.wait_for(state="attached")
    return cell


def cell_outputs(cell):
    """Locator of the outputs of a cell (from ``find_cell``)."""
    return cell.locator(".jp-OutputArea-output")


def widget_with_text(page, text: str | re.Pattern):
    """Locator of the innermost widget (HTML, Label...) showing ``text``; use it with ``expect``."""
    return page.locator(
        ".jupyter-widgets:not(.widget-box):not(.widget-slider):not(.jp-OutputArea-output)", has_text=text
    ).last


def find_slider(page, description: str, timeout: float = 60_000):
    """Locator of the one ipywidgets slider labelled ``description``, once it is visible.

    ipywidgets 8 draws ``div.widget-slider`` > ``label.widget-label`` (the description),
    a noUiSlider (handle ``.noUi-handle``) and ``div.widget-readout`` (the value).
    """
    label = page.locator("label.widget-label", has_text=re.compile(rf"^\s*{re.escape(description)}\s*$"))
    slider = page.locator(".jupyter-widgets.widget-slider").filter(has=label)
    slider.first.wait_for(state="visible", timeout=timeout)
    assert slider.count() == 1, f"{slider.count()} sliders labelled {description!r}"
    slider.locator(".noUi-handle").wait_for(state="visible", timeout=timeout)
    slider.scroll_into_view_if_needed()  # so that a failure's screenshot shows it
    return slider


def slider_readout(slider) -> str:
    """The value the slider shows, as text (formatted by its ``readout_format``)."""
    return slider.locator(".widget-readout").inner_text().strip()


def move_slider(page, slider, steps: int, timeout: float = 30_000) -> str:
    """Move a slider by ``steps`` steps (negative: to the left) with the arrow keys, as a student would.

    Every key press is a noUiSlider "change", so ipywidgets sends the value even with
    ``continuous_update=False``. Waits for the new readout and an idle kernel; returns the readout.
    """
    before = slider_readout(slider)
    handle = slider.locator(".noUi-handle")
    handle.scroll_into_view_if_needed()
    handle.focus()
    for _ in range(abs(steps)):
        handle.press("ArrowRight" if steps > 0 else "ArrowLeft")
    page.wait_for_function(
        "([el, before]) => el.textContent.trim() !== before",
        arg=[slider.locator(".widget-readout").element_handle(), before],
        timeout=timeout,
    )
    wait_for_kernel_idle(page, timeout=timeout)
    return slider_readout(slider)


def set_slider_readout(page, slider, value, timeout: float = 30_000) -> str:
    """Type ``value`` into the slider's readout and press Enter; returns the new readout."""
    readout = slider.locator(".widget-readout")
    readout.scroll_into_view_if_needed()
    readout.click()
    page.keyboard.press("Control+A")
    page.keyboard.type(str(value))
    page.keyboard.press("Enter")
    wait_for_kernel_idle(page, timeout=timeout)
    return slider_readout(slider)
