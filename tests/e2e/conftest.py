"""Fixtures for the JupyterLab + Chromium end-to-end tests (see jupyter_harness.py).

* ``jupyter_lab`` (module scope): a running JupyterLab (``JupyterLab`` object)
  serving an empty temporary folder. A test module may set
  ``E2E_COPY = ["notebooks", "data"]`` (paths relative to the repo root) to have
  those copied in, layout kept, before the server starts; tests can also call
  ``jupyter_lab.copy_notebooks(...)`` / ``copy_in(...)`` / ``write_notebook(...)``.
  Always shut down, whatever happens; the log is kept in
  ``test-artifacts/e2e/<module>/jupyterlab.log``.
* ``browser`` (session scope): headless Debian Chromium; SKIPS loudly when
  /usr/bin/chromium is missing (FAILS when AGN_LITE_E2E_REQUIRE_BROWSER=1).
* ``page`` (function scope): a fresh browser context/page; its console goes
  to ``test-artifacts/e2e/<test>/console.log`` and a screenshot
  ``FAILED.png`` is taken when the test fails. After the test every kernel of
  the server is shut down.
* ``e2e_artifacts``: ``test-artifacts/e2e/<test>/`` for the test's own files.
"""

from __future__ import annotations

import os
import re
import shutil
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from jupyter_harness import (  # noqa: E402
    ARTIFACTS_ROOT,
    CHROMIUM_ARGS,
    CHROMIUM_MISSING_REASON,
    CHROMIUM_PATH,
    REPO_ROOT,
    copy_notebooks,
    screenshot,
    set_python3_kernelspec,
    start_jupyter_lab,
    stop_jupyter_lab,
)

E2E_ARTIFACTS = ARTIFACTS_ROOT / "e2e"


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("_")[:120]


@pytest.hookimpl(tryfirst=True, hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    rep = outcome.get_result()
    setattr(item, f"rep_{rep.when}", rep)


@pytest.fixture
def e2e_artifacts(request) -> Path:
    path = E2E_ARTIFACTS / _safe(request.node.nodeid.split("::", 1)[-1])
    shutil.rmtree(path, ignore_errors=True)  # no stale FAILED.png from an earlier run
    path.mkdir(parents=True, exist_ok=True)
    return path


@pytest.fixture(scope="module")
def jupyter_lab(request, tmp_path_factory):
    root = tmp_path_factory.mktemp("lab-root")
    for rel in getattr(request.module, "E2E_COPY", ()):
        src = REPO_ROOT / rel
        if src.is_dir():  # notebooks get kernelspec python3 (copies only)
            copy_notebooks(src, root / rel)
        elif src.is_file():
            (root / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, root / rel)
            if src.suffix == ".ipynb":
                set_python3_kernelspec(root / rel)
        else:
            raise FileNotFoundError(f"E2E_COPY: {src} does not exist")
    worker = os.environ.get("PYTEST_XDIST_WORKER", "")
    artifacts = E2E_ARTIFACTS / _safe(Path(request.module.__file__).stem + (f"-{worker}" if worker else ""))
    artifacts.mkdir(parents=True, exist_ok=True)
    lab = start_jupyter_lab(root, artifacts, home=tmp_path_factory.mktemp("lab-home"))
    try:
        yield lab
    finally:
        stop_jupyter_lab(lab)


@pytest.fixture(scope="session")
def browser():
    if not os.path.exists(CHROMIUM_PATH):
        if os.environ.get("AGN_LITE_E2E_REQUIRE_BROWSER") == "1":
            pytest.fail(CHROMIUM_MISSING_REASON, pytrace=False)
        sys.stderr.write(f"\n\n!!!!! {CHROMIUM_MISSING_REASON} !!!!!\n\n")
        pytest.skip(CHROMIUM_MISSING_REASON)
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM_PATH, args=CHROMIUM_ARGS, headless=True)
        try:
            yield b
        finally:
            b.close()


@pytest.fixture
def page(request, browser, jupyter_lab, e2e_artifacts):
    context = browser.new_context(viewport={"width": 1280, "height": 900}, device_scale_factor=1)
    pg = context.new_page()
    pg.set_default_timeout(30_000)
    console: list[str] = []
    pg.on("console", lambda m: console.append(f"[{m.type}] {m.text}"))
    pg.on("pageerror", lambda e: console.append(f"[pageerror] {e}"))
    pg.agn_console = console  # for tests that want to inspect it
    try:
        yield pg
    finally:
        rep = getattr(request.node, "rep_call", None)
        if rep is not None and rep.failed:
            try:
                screenshot(pg, e2e_artifacts / "FAILED.png")
            except Exception as err:  # noqa: BLE001
                console.append(f"[harness] failure screenshot failed: {err!r}")
            sys.stderr.write(
                f"\n[e2e] artifacts in {e2e_artifacts}; JupyterLab log {jupyter_lab.log_path}; "
                f"last log lines:\n{jupyter_lab.log_text()[-2500:]}\n"
            )
        (e2e_artifacts / "console.log").write_text("\n".join(console) + "\n", encoding="utf-8")
        context.close()
        jupyter_lab.shutdown_all_kernels()
