"""End-to-end harness: a real JupyterLab driven by a real headless Chromium.

What it catches that an nbclient run cannot: widgets that never render
("Error displaying widget: model not found", a bare ``FloatSlider(...)`` text
repr because the widget extension is missing), sliders whose callbacks do not
update the page, a kernel that cannot import the package, figures that do not
show up.

Two halves:

* the server side (``start_jupyter_lab`` / ``stop_jupyter_lab`` /
  ``JupyterLab``): JupyterLab from *this* Python, on 127.0.0.1, a free port, a
  random token, with private JUPYTER_CONFIG_DIR / JUPYTER_DATA_DIR /
  JUPYTER_RUNTIME_DIR / IPYTHONDIR, a kernelspec ``python3`` pointing at
  ``sys.executable``, settings that keep JupyterLab quiet and deterministic,
  and ``AGN_LITE_QUICK=1`` in the kernel's environment. The notebooks are
  always *copies* in a temporary folder.
* the browser side: helpers taking a Playwright ``Page`` (``open_notebook``,
  ``run_all_cells``, ``wait_for_kernel_idle``, ``assert_no_error_outputs``,
  ``find_slider``, ``move_slider``, ``find_cell``, ``screenshot``...).

The pytest fixtures that glue them together live in ``conftest.py``.
"""

from __future__ import annotations

import atexit
import json
import os
import re
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.request
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable
from urllib.parse import quote

REPO_ROOT = Path(__file__).resolve().parents[2]
ARTIFACTS_ROOT = REPO_ROOT / "test-artifacts"

#: Debian's Chromium (installed by .ci/install_browser.sh). Playwright's own
#: browser download does not work on our machines.
CHROMIUM_PATH = os.environ.get("AGN_LITE_CHROMIUM", "/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--disable-quic",
    "--disable-dev-shm-usage",
]
CHROMIUM_MISSING_REASON = (
    f"CHROMIUM IS MISSING: {CHROMIUM_PATH} does not exist, so the JupyterLab browser "
    "tests (tests/e2e) are SKIPPED and prove nothing. Install it with "
    "`bash .ci/install_browser.sh` (or `apt-get install -y chromium`). "
    "Set AGN_LITE_E2E_REQUIRE_BROWSER=1 to make this a failure instead of a skip."
)

#: Notebook metadata forced onto the temporary copies so JupyterLab never asks
#: which kernel to use.
PYTHON3_KERNELSPEC = {"name": "python3", "display_name": "Python 3 (ipykernel)", "language": "python"}

# JupyterLab user settings: no news / update pop-ups, no toasts over the page,
# every cell attached to the DOM (the default windowing mode detaches
# off-screen cells, which breaks locators), start the kernel without a dialog,
# no autosave / close confirmations, no extension manager (it calls PyPI).
LAB_SETTINGS: dict[str, dict] = {
    "@jupyterlab/apputils-extension/notification": {
        "fetchNews": "false",
        "checkForUpdates": False,
        "doNotDisturbMode": True,
    },
    "@jupyterlab/apputils-extension/themes": {"theme": "JupyterLab Light", "adaptive-theme": False},
    "@jupyterlab/apputils-extension/sessionDialogs": {"skipKernelRestartDialog": True},
    "@jupyterlab/notebook-extension/tracker": {
        "windowingMode": "none",
        "autoStartDefaultKernel": True,
    },
    "@jupyterlab/docmanager-extension/plugin": {"autosave": False, "confirmClosingDocument": False},
    "@jupyterlab/extensionmanager-extension/plugin": {"enabled": False},
}

# Marks kernel-side tracebacks the notebook UI may never show, e.g. an
# exception inside a widget observer (ipykernel only logs those to the kernel's
# stderr, which lands in the JupyterLab log).
KERNEL_ERROR_PATTERNS = (
    re.compile(r"^Traceback \(most recent call last\):", re.M),
    re.compile(r"Exception in comm_msg", re.M),
    re.compile(r"Error in (?:observer|callback)", re.M),
)


# --------------------------------------------------------------------------
# server side
# --------------------------------------------------------------------------


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def set_python3_kernelspec(notebook: Path) -> None:
    """Point a notebook's metadata at kernel ``python3`` (only used on copies)."""
    nb = json.loads(notebook.read_text(encoding="utf-8"))
    meta = nb.setdefault("metadata", {})
    meta["kernelspec"] = dict(PYTHON3_KERNELSPEC)
    meta.setdefault("language_info", {"name": "python"})
    notebook.write_text(json.dumps(nb, indent=1, ensure_ascii=False) + "\n", encoding="utf-8")


def copy_notebooks(src: Path, dst: Path, names: Iterable[str] | None = None) -> Path:
    """Copy a notebooks folder (or only ``names`` from it) to ``dst``.

    The copies get kernelspec ``python3``; ``.ipynb_checkpoints`` is skipped.
    The committed notebooks are never touched.
    """
    src, dst = Path(src), Path(dst)
    if not src.is_dir():
        raise FileNotFoundError(f"notebooks folder {src} does not exist")
    if names is None:
        shutil.copytree(src, dst, dirs_exist_ok=True, ignore=shutil.ignore_patterns(".ipynb_checkpoints", "__pycache__"))
    else:
        dst.mkdir(parents=True, exist_ok=True)
        for name in names:
            target = dst / name
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src / name, target)
    for nb in dst.rglob("*.ipynb"):
        if ".ipynb_checkpoints" not in nb.parts:
            set_python3_kernelspec(nb)
    return dst


@dataclass
class JupyterLab:
    """A running JupyterLab server (see ``start_jupyter_lab``)."""

    base_url: str  # "http://127.0.0.1:PORT/" (ends with "/")
    token: str
    root_dir: Path  # the temporary folder JupyterLab serves; notebooks go here
    log_path: Path  # JupyterLab's (and its kernels') stdout+stderr
    home: Path  # private JUPYTER_* / IPYTHONDIR / settings folders
    proc: subprocess.Popen = field(repr=False)
    _log_file: object = field(default=None, repr=False)

    # -- files -----------------------------------------------------------
    def copy_notebooks(self, src: Path, dest: str | None = None, names: Iterable[str] | None = None) -> Path:
        """Copy a notebooks folder into the served root (as ``dest``, default its name)."""
        src = Path(src)
        return copy_notebooks(src, self.root_dir / (dest or src.name), names)

    def copy_in(self, src: Path, dest: str | None = None) -> Path:
        """Copy any file or folder (e.g. ``data/``) into the served root, keeping
        the repository layout so relative paths such as ``../data`` still work."""
        src = Path(src)
        target = self.root_dir / (dest or src.name)
        if src.is_dir():
            shutil.copytree(src, target, dirs_exist_ok=True, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, target)
        return target

    def write_notebook(self, name: str, nb) -> Path:
        """Write an ``nbformat`` notebook object into the served root."""
        import nbformat

        nb.metadata["kernelspec"] = dict(PYTHON3_KERNELSPEC)
        nb.metadata.setdefault("language_info", {"name": "python"})
        path = self.root_dir / name
        path.parent.mkdir(parents=True, exist_ok=True)
        nbformat.write(nb, str(path))
        return path

    # -- REST --------------------------------------------------------------
    def url(self, path: str = "", **query: str) -> str:
        q = "&".join([f"{k}={v}" for k, v in query.items()] + [f"token={self.token}"])
        return f"{self.base_url}{path.lstrip('/')}?{q}"

    def api(self, method: str, path: str, timeout: float = 10.0):
        req = urllib.request.Request(
            f"{self.base_url}api/{path.lstrip('/')}",
            method=method,
            headers={"Authorization": f"token {self.token}"},
        )
        with urllib.request.urlopen(req, timeout=timeout) as resp:
            body = resp.read()
        return json.loads(body) if body else None

    def shutdown_all_kernels(self) -> None:
        """Delete every session and kernel (best effort); used between tests."""
        try:
            for s in self.api("GET", "sessions"):
                self.api("DELETE", f"sessions/{s['id']}")
            for k in self.api("GET", "kernels"):
                self.api("DELETE", f"kernels/{k['id']}")
        except Exception:  # noqa: BLE001 - teardown must not mask the test's result
            pass

    # -- log ---------------------------------------------------------------
    def log_text(self) -> str:
        try:
            return self.log_path.read_text(encoding="utf-8", errors="replace")
        except OSError:
            return ""

    def log_offset(self) -> int:
        """Current end of the log; pass it to ``kernel_errors(since=...)``."""
        return len(self.log_text())

    def kernel_errors(self, since: int = 0) -> list[str]:
        """Tracebacks written to the kernel's stderr (which JupyterLab logs).

        An exception in a widget callback never reaches the notebook page:
        ipykernel logs it here. Returns the offending log chunks.
        """
        text = self.log_text()[since:]
        hits = []
        for pat in KERNEL_ERROR_PATTERNS:
            for m in pat.finditer(text):
                hits.append(text[max(0, m.start() - 200) : m.start() + 1500])
        return hits

    def assert_no_kernel_errors(self, since: int = 0) -> None:
        hits = self.kernel_errors(since)
        assert not hits, "kernel-side traceback(s) in the JupyterLab log %s:\n%s" % (
            self.log_path,
            "\n-----\n".join(hits[:3]),
        )


def _lab_env(home: Path, extra_env: dict | None) -> dict:
    env = dict(os.environ)
    # Nothing of the user's Jupyter / IPython set-up may leak in.
    for var in (
        "JUPYTER_CONFIG_PATH",
        "JUPYTER_PREFER_ENV_PATH",
        "JUPYTER_PLATFORM_DIRS",
        "JUPYTERLAB_SETTINGS_DIR",
        "JUPYTERLAB_WORKSPACES_DIR",
        "JUPYTER_TOKEN",
        "PYTHONSTARTUP",
        # MPLBACKEND=Agg (common in CI) would stop the inline backend: no <img>.
        "MPLBACKEND",
    ):
        env.pop(var, None)
    env.update(
        JUPYTER_CONFIG_DIR=str(home / "config"),
        JUPYTER_DATA_DIR=str(home / "data"),
        # JUPYTER_PATH comes first in every lookup, so our python3 kernelspec
        # wins over the venv's even when jupyter prefers the env path.
        JUPYTER_PATH=str(home / "data"),
        JUPYTER_RUNTIME_DIR=str(home / "runtime"),
        IPYTHONDIR=str(home / "ipython"),
        AGN_LITE_QUICK="1",
        PYTHONUNBUFFERED="1",
        PYDEVD_DISABLE_FILE_VALIDATION="1",
    )
    if extra_env:
        env.update({k: str(v) for k, v in extra_env.items()})
    return env


def _prepare_home(home: Path) -> None:
    for sub in ("config", "data", "runtime", "ipython", "settings", "workspaces"):
        (home / sub).mkdir(parents=True, exist_ok=True)
    kdir = home / "data" / "kernels" / "python3"
    kdir.mkdir(parents=True, exist_ok=True)
    (kdir / "kernel.json").write_text(
        json.dumps(
            {
                "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
                "display_name": PYTHON3_KERNELSPEC["display_name"],
                "language": "python",
                "metadata": {"debugger": False},
            },
            indent=1,
        )
    )
    for plugin, values in LAB_SETTINGS.items():
        path = home / "settings" / f"{plugin}.jupyterlab-settings"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(values, indent=1))


_LIVE: list[JupyterLab] = []


@atexit.register
def _kill_leftovers() -> None:  # last resort if a fixture finaliser never ran
    for lab in list(_LIVE):
        stop_jupyter_lab(lab, timeout=3)


def start_jupyter_lab(
    root_dir: Path,
    artifacts_dir: Path,
    *,
    home: Path | None = None,
    extra_env: dict | None = None,
    timeout: float = 90.0,
) -> JupyterLab:
    """Start JupyterLab serving ``root_dir``; returns once it answers HTTP.

    The log goes to ``artifacts_dir / "jupyterlab.log"``. Always pair with
    ``stop_jupyter_lab`` (the ``jupyter_lab`` fixture does).
    """
    root_dir = Path(root_dir).resolve()
    root_dir.mkdir(parents=True, exist_ok=True)
    artifacts_dir = Path(artifacts_dir)
    artifacts_dir.mkdir(parents=True, exist_ok=True)
    home = Path(home) if home else Path(tempfile.mkdtemp(prefix="agn-e2e-jupyter-home-"))
    _prepare_home(home)

    port = free_port()
    token = secrets.token_hex(24)
    log_path = artifacts_dir / "jupyterlab.log"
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
        "--ServerApp.allow_remote_access=False",
        "--ServerApp.allow_root=True",  # CI runs as root
        # safety net if this process is SIGKILLed: the server shuts itself down
        "--ServerApp.shutdown_no_activity_timeout=900",
        "--MappingKernelManager.cull_idle_timeout=900",
        "--LabApp.expose_app_in_browser=True",
        "--LabApp.news_url=None",
        "--LabApp.check_for_updates_class=jupyterlab.handlers.announcements.NeverCheckForUpdate",
        f"--LabApp.user_settings_dir={home / 'settings'}",
        f"--LabApp.workspaces_dir={home / 'workspaces'}",
        "--KernelSpecManager.ensure_native_kernel=False",
        "--LabApp.extension_manager=readonly",  # the default one queries PyPI
    ]
    log_file = open(log_path, "w", encoding="utf-8")  # noqa: SIM115 - closed in stop_jupyter_lab
    log_file.write("$ " + " ".join(cmd).replace(token, "<token>") + "\n")
    log_file.flush()
    proc = subprocess.Popen(
        cmd,
        cwd=str(root_dir),
        env=_lab_env(home, extra_env),
        stdin=subprocess.DEVNULL,
        stdout=log_file,
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )
    lab = JupyterLab(
        base_url=f"http://127.0.0.1:{port}/",
        token=token,
        root_dir=root_dir,
        log_path=log_path,
        home=home,
        proc=proc,
        _log_file=log_file,
    )
    _LIVE.append(lab)
    deadline = time.monotonic() + timeout
    last_err: Exception | None = None
    try:
        while True:
            if proc.poll() is not None:
                raise RuntimeError(
                    f"JupyterLab exited with code {proc.returncode} before answering; "
                    f"log {log_path}:\n{lab.log_text()[-4000:]}"
                )
            try:
                status = lab.api("GET", "status", timeout=2)
                if status is not None:
                    # the /lab page itself must render too (extensions loaded)
                    with urllib.request.urlopen(lab.url("lab"), timeout=5) as resp:
                        if resp.status == 200:
                            return lab
            except (urllib.error.URLError, ConnectionError, OSError, ValueError) as err:
                last_err = err
            if time.monotonic() > deadline:
                raise RuntimeError(
                    f"JupyterLab did not answer within {timeout}s ({last_err!r}); "
                    f"log {log_path}:\n{lab.log_text()[-4000:]}"
                )
            time.sleep(0.2)
    except BaseException:
        stop_jupyter_lab(lab)
        raise


def _pids_using(marker: str) -> list[int]:
    """PIDs whose command line mentions ``marker`` (our private runtime dir)."""
    pids = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if marker in cmdline:
            pids.append(int(entry.name))
    return pids


def stop_jupyter_lab(lab: JupyterLab, timeout: float = 15.0) -> None:
    """Shut JupyterLab down: kernels via the API, SIGTERM, then SIGKILL.

    Also kills any kernel of *this* server still alive afterwards (kernels
    run in their own process groups; they are found by our private runtime
    dir in their command line). Safe to call twice.
    """
    if lab not in _LIVE:
        return
    _LIVE.remove(lab)
    proc = lab.proc
    try:
        if proc.poll() is None:
            lab.shutdown_all_kernels()
            proc.send_signal(signal.SIGTERM)  # jupyter_server: clean shutdown, no prompt
            try:
                proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                try:
                    os.killpg(proc.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                proc.wait(timeout=10)
    finally:
        runtime = str(lab.home / "runtime")
        for pid in _pids_using(runtime):
            if pid != os.getpid():
                try:
                    os.kill(pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
        if lab._log_file is not None:
            lab._log_file.close()
        shutil.rmtree(lab.home, ignore_errors=True)


# --------------------------------------------------------------------------
# browser side (Playwright sync API)
# --------------------------------------------------------------------------

# JS snippets run against window.jupyterapp (exposed by
# --LabApp.expose_app_in_browser=True).
_JS_CURRENT_NOTEBOOK = """
() => {
  const app = window.jupyterapp;
  if (!app || !app.shell) return null;
  const w = app.shell.currentWidget;
  if (!w || !w.content || !w.sessionContext || !w.context) return null;
  const k = w.sessionContext.session && w.sessionContext.session.kernel;
  return {
    path: w.context.path,
    ready: w.context.isReady,
    kernelName: k ? k.name : null,
    kernelStatus: w.sessionContext.kernelDisplayStatus,
    busyPrompts: Array.from(w.content.node.querySelectorAll('.jp-InputArea-prompt'))
        .filter(p => p.textContent.includes('*')).length,
  };
}
"""


# Records every ``error`` message and every stderr stream the kernel sends,
# whatever it answers: an exception in a widget callback (ipywidgets reports it
# as an ``error`` message whose parent is a ``comm_msg``) never reaches a cell,
# only JupyterLab's Log Console.
_JS_HOOK_KERNEL_ERRORS = """
() => {
  const w = window.jupyterapp.shell.currentWidget;
  window.__agnKernelErrors = window.__agnKernelErrors || [];
  if (w.__agnHooked) return;
  w.__agnHooked = true;
  const path = w.context.path;
  w.sessionContext.iopubMessage.connect((_, m) => {
    const t = m.header.msg_type;
    if (t !== 'error' && !(t === 'stream' && m.content.name === 'stderr')) return;
    const raw = t === 'error' ? (m.content.traceback || []).join('\\n') || m.content.evalue : m.content.text;
    window.__agnKernelErrors.push({
      path, type: t,
      parent: (m.parent_header && m.parent_header.msg_type) || null,
      text: String(raw).replace(/\\x1b\\[[0-9;]*[A-Za-z]/g, ''),
    });
  });
}
"""


def kernel_error_messages(page, *, include_cells: bool = True) -> list[dict]:
    """Errors / stderr the current notebook's kernel sent since ``open_notebook``.

    Each item: ``{"path", "type": "error"|"stream", "parent": msg type of the
    request that caused it ("execute_request" for a cell, "comm_msg" for a
    widget callback), "text"}``. stderr chunks are kept only when they look
    like an error (Traceback / *Error).
    """
    items = page.evaluate("() => window.__agnKernelErrors || []")
    out = []
    for it in items:
        if it["type"] == "stream" and not _ERROR_WORDS.search(it["text"]):
            continue
        if not include_cells and it["parent"] == "execute_request":
            continue
        out.append(it)
    return out


def _require_app(page) -> None:
    page.wait_for_function("() => window.jupyterapp && window.jupyterapp.started !== undefined", timeout=60_000)


def open_notebook(page, base_url: str, token: str, name: str, timeout: float = 90_000):
    """Open ``name`` (a path relative to the server root) in JupyterLab.

    Uses ``?reset`` so no earlier workspace is restored. Waits until the
    notebook is the current widget, its kernel ``python3`` is started and
    idle. Returns a Locator of the notebook panel.
    """
    base_url = base_url if base_url.endswith("/") else base_url + "/"
    page.goto(f"{base_url}lab/tree/{quote(name)}?reset&token={token}", wait_until="domcontentloaded")
    _require_app(page)
    page.wait_for_function(
        """([fn, name]) => {
             const s = (eval(fn))();
             return s && s.path === name && s.ready && s.kernelName !== null
                    && s.kernelStatus === 'idle';
           }""",
        arg=[_JS_CURRENT_NOTEBOOK, name],
        timeout=timeout,
        polling=200,
    )
    state = page.evaluate(_JS_CURRENT_NOTEBOOK)
    assert state["kernelName"] == "python3", f"unexpected kernel {state}"
    page.evaluate(_JS_HOOK_KERNEL_ERRORS)
    # more room for the notebook, same layout every time
    page.evaluate("() => window.jupyterapp.shell.collapseLeft()")
    panel = page.locator(".jp-NotebookPanel:not(.lm-mod-hidden)").filter(
        has=page.locator(".jp-Notebook")
    ).first
    panel.wait_for(state="visible", timeout=timeout)
    return panel


def open_and_run(page, lab: JupyterLab, name: str, timeout: float = 180_000):
    """``open_notebook`` + ``run_all_cells`` + ``assert_no_error_outputs``.

    The usual first three lines of a lesson test; returns the notebook panel.
    """
    panel = open_notebook(page, lab.base_url, lab.token, name, timeout=timeout)
    run_all_cells(page, timeout=timeout)
    assert_no_error_outputs(page)
    return panel


def widget_with_text(page, text: str | re.Pattern):
    """Locator of the innermost widget (HTML / Label ...) showing ``text``,
    e.g. ``widget_with_text(page, "accuracy:")``; use with ``expect``."""
    return page.locator(
        ".jupyter-widgets:not(.widget-box):not(.widget-slider):not(.jp-OutputArea-output)", has_text=text
    ).last


def run_all_cells(page, timeout: float = 180_000, check: bool = True) -> bool:
    """JupyterLab's "Run All Cells" on the current notebook, then wait.

    Runs the command ``notebook:run-all-cells`` (what ``Run > Run All Cells``
    does) and waits until every cell has finished and the kernel is idle.
    JupyterLab stops at the first cell that raises: with ``check=True`` that
    raises AssertionError listing the error outputs; with ``check=False`` it
    returns JupyterLab's verdict (False: a cell raised).
    """
    _require_app(page)
    page.evaluate(
        """() => {
             window.__agnRunAll = null;
             window.jupyterapp.commands.execute('notebook:run-all-cells').then(
               ok => { window.__agnRunAll = {done: true, ok: ok !== false}; },
               err => { window.__agnRunAll = {done: true, ok: false, error: String(err)}; });
           }"""
    )
    page.wait_for_function(
        "() => window.__agnRunAll && window.__agnRunAll.done", timeout=timeout, polling=200
    )
    wait_for_kernel_idle(page, timeout=timeout)
    ok = bool(page.evaluate("() => window.__agnRunAll.ok"))
    if check and not ok:
        problems = error_outputs(page)
        raise AssertionError(
            "Run All Cells stopped on an error:\n\n" + ("\n\n".join(problems) or "(no error output found)")
        )
    return ok


def wait_for_kernel_idle(page, timeout: float = 120_000, settle_ms: int = 300) -> None:
    """Wait until the current notebook's kernel is idle and no cell shows ``[*]``.

    The condition must hold for ``settle_ms`` in a row (widget callbacks
    can make the kernel busy again right after an execute reply).
    """
    page.wait_for_function(
        """([fn, settle]) => {
             const s = (eval(fn))();
             const ok = s && s.kernelStatus === 'idle' && s.busyPrompts === 0;
             const now = Date.now();
             if (!ok) { window.__agnIdleSince = null; return false; }
             if (!window.__agnIdleSince) window.__agnIdleSince = now;
             return now - window.__agnIdleSince >= settle;
           }""",
        arg=[_JS_CURRENT_NOTEBOOK, settle_ms],
        timeout=timeout,
        polling=100,
    )
    page.evaluate("() => { window.__agnIdleSince = null; }")


# text/plain repr of a widget == the widget manager did not render it
_WIDGET_REPR = re.compile(r"^\s*[A-Z]\w*\((?:value|children|layout|description|options|index|max|min)=", re.M)
_ERROR_WORDS = re.compile(r"Traceback|\b\w*Error\b")
_WIDGET_FAILURES = ("Error displaying widget", "model not found")


def error_outputs(page) -> list[str]:
    """Every problem visible in the current notebook's outputs (empty == fine)."""
    problems: list[str] = []
    nb = page.locator(".jp-NotebookPanel:not(.lm-mod-hidden) .jp-Notebook").first
    for el in nb.locator('.jp-RenderedText[data-mime-type="application/vnd.jupyter.stderr"]').all():
        text = el.inner_text()
        if _ERROR_WORDS.search(text):
            problems.append("stderr/error output:\n" + text[:3000])
    for el in nb.locator(".jp-OutputArea-output").all():
        text = el.inner_text()
        for needle in _WIDGET_FAILURES:
            if needle in text:
                problems.append(f"widget failure ({needle!r}):\n" + text[:1000])
    for el in nb.locator('.jp-RenderedText[data-mime-type="text/plain"]').all():
        text = el.inner_text()
        if _WIDGET_REPR.search(text):
            problems.append("widget shown as plain text (widget manager missing?):\n" + text[:500])
    # errors that no cell shows: widget callbacks, comm handlers...
    for it in kernel_error_messages(page, include_cells=False):
        problems.append(
            f"kernel {it['type']} outside any cell (in reply to {it['parent']}; "
            f"e.g. a widget callback raised; JupyterLab shows it only in the Log Console):\n" + it["text"][-2000:]
        )
    return problems


def assert_no_error_outputs(page) -> None:
    """Fail if any output shows a traceback / *Error, a widget failed to render,
    or the kernel reported an error outside the cells (a widget callback)."""
    problems = error_outputs(page)
    assert not problems, f"{len(problems)} problem output(s) in the notebook:\n\n" + "\n\n".join(problems)


def find_cell(page, source_contains: str, timeout: float = 30_000):
    """Locator of the first cell whose *source* contains ``source_contains``.

    Looks the text up in the notebook model (not in CodeMirror's DOM, which
    may not render every line), then returns the matching ``.jp-Cell``.
    """
    index = page.evaluate(
        """(needle) => {
             const w = window.jupyterapp.shell.currentWidget;
             const cells = w.content.widgets;
             for (let i = 0; i < cells.length; i++)
               if (cells[i].model.sharedModel.getSource().includes(needle)) return i;
             return -1;
           }""",
        source_contains,
    )
    assert index >= 0, f"no cell contains {source_contains!r}"
    cell = page.locator(
        f'.jp-NotebookPanel:not(.lm-mod-hidden) .jp-Notebook .jp-Cell[data-windowed-list-index="{index}"]'
    )
    cell.wait_for(state="attached", timeout=timeout)
    return cell


def cell_outputs(cell):
    """Locator of the outputs of a cell (from ``find_cell``)."""
    return cell.locator(".jp-OutputArea-output")


def find_slider(page, description: str, timeout: float = 60_000):
    """Locator of the ipywidgets 8 slider whose description label is ``description``.

    ipywidgets 8 renders ``div.widget-slider`` (``.widget-hslider`` /
    ``.widget-vslider``) > ``label.widget-label`` + ``div.slider-container``
    (noUiSlider, handle ``.noUi-handle``) + ``div.widget-readout``. Waits
    until it is visible and asserts it is unique.
    """
    exact = re.compile(rf"^\s*{re.escape(description)}\s*$")
    slider = page.locator(".jupyter-widgets.widget-slider").filter(
        has=page.locator("label.widget-label", has_text=exact)
    )
    slider.first.wait_for(state="visible", timeout=timeout)
    n = slider.count()
    assert n == 1, f"{n} sliders labelled {description!r}"
    slider.locator(".noUi-handle").wait_for(state="visible", timeout=timeout)
    return slider


def slider_readout(slider) -> str:
    """The slider's readout text (formatted by ``readout_format``)."""
    return slider.locator(".widget-readout").inner_text().strip()


def slider_value(slider) -> float:
    """The slider's value as a float (noUiSlider's ``aria-valuetext``; note that
    ``aria-valuenow`` is rounded, e.g. "0.3" for 0.25)."""
    return float(slider.locator(".noUi-handle").get_attribute("aria-valuetext"))


def move_slider(page, slider, steps: int, timeout: float = 30_000) -> str:
    """Move a slider by ``steps`` steps (negative: left) with the keyboard.

    Focuses the noUiSlider handle and presses ArrowRight/ArrowLeft: each press
    fires noUiSlider's ``change``, so ipywidgets 8 sends the new value even with
    ``continuous_update=False``. Waits until the readout shows a new value and
    the kernel is idle again; returns the new readout.
    """
    if steps == 0:
        return slider_readout(slider)
    before = slider_readout(slider)
    handle = slider.locator(".noUi-handle")
    handle.scroll_into_view_if_needed()
    handle.focus()
    key = "ArrowRight" if steps > 0 else "ArrowLeft"
    for _ in range(abs(steps)):
        handle.press(key)
    readout = slider.locator(".widget-readout")
    page.wait_for_function(
        "([el, before]) => el.textContent.trim() !== before",
        arg=[readout.element_handle(), before],
        timeout=timeout,
    )
    wait_for_kernel_idle(page, timeout=timeout)
    return slider_readout(slider)


def set_slider_readout(page, slider, value, timeout: float = 30_000) -> str:
    """Type ``value`` into the slider's editable readout and press Enter."""
    readout = slider.locator(".widget-readout")
    readout.scroll_into_view_if_needed()
    readout.click()
    page.keyboard.press("Control+A")
    page.keyboard.type(str(value))
    page.keyboard.press("Enter")
    wait_for_kernel_idle(page, timeout=timeout)
    return slider_readout(slider)


def screenshot(page, path: str | Path, *, full: bool = True) -> Path:
    """Save a PNG screenshot; relative paths go under ``test-artifacts/``.

    JupyterLab scrolls inside the notebook, not the page, so ``full_page``
    alone only shows the window: with ``full=True`` the viewport is grown
    to the notebook's height for the shot, then restored.
    """
    path = Path(path)
    if not path.is_absolute():
        path = ARTIFACTS_ROOT / path
    path.parent.mkdir(parents=True, exist_ok=True)
    size = page.viewport_size
    if full and size:
        extra = page.evaluate(
            """() => {
                 const w = window.jupyterapp && window.jupyterapp.shell.currentWidget;
                 const nb = w && w.content && w.content.node;
                 const scroller = nb && (nb.querySelector('.jp-WindowedPanel-outer') || nb);
                 const cells = nb ? nb.querySelectorAll('.jp-Cell') : [];
                 if (!scroller || !cells.length) return 0;
                 scroller.scrollTop = 0;
                 const last = cells[cells.length - 1].getBoundingClientRect().bottom;
                 return Math.max(0, Math.ceil(last - scroller.getBoundingClientRect().bottom));
               }"""
        )
        if extra:
            page.set_viewport_size({"width": size["width"], "height": min(size["height"] + extra + 40, 12_000)})
            page.wait_for_timeout(300)
    try:
        page.screenshot(path=str(path), full_page=True)
    finally:
        if full and size and page.viewport_size != size:
            page.set_viewport_size(size)
    return path
