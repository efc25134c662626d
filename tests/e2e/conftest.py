"""Fixtures for the browser tests: pytest-playwright's ``page``, plus a JupyterLab server.

pytest-playwright provides ``page`` (a fresh browser context and page for each test)
and keeps a screenshot of every failed test in ``test-artifacts/e2e/<test>/``. Here
it is told to use Debian's Chromium, and ``jupyter_lab`` adds the server to open
the notebooks in (see ``jupyter_harness.py``).
"""

import shutil
from pathlib import Path

import pytest
from jupyter_harness import REPO_ROOT, start_jupyter_lab, stop_jupyter_lab

# Debian's Chromium (installed by .ci/install_browser.sh): Playwright cannot download
# a browser of its own here, there is no internet.
CHROMIUM = Path("/usr/bin/chromium")
ARTIFACTS = REPO_ROOT / "test-artifacts" / "e2e"


# The lessons test_lessons.py runs top to bottom in JupyterLab, by the test that does it.
LESSONS_RUN_IN_THE_BROWSER = {
    "04_attention_maps": "test_04_attention_maps_view_shows_and_redraws",
    "05_evaluation": "test_05_evaluation_jaccard_slider_changes_accuracy",
}


@pytest.hookimpl(trylast=True)  # after -m and -k have deselected what they deselect
def pytest_collection_modifyitems(config, items):
    """Each lesson runs once per session: where the browser will run lesson 04 or 05 top to
    bottom (Chromium installed, its test selected), nbclient does not run it a second time.

    Without Chromium, or with the browser tests deselected, nbclient runs every lesson.
    """
    if not CHROMIUM.exists():
        return
    selected = {item.originalname for item in items if "e2e" in item.keywords}
    for item in items:
        lesson = getattr(item, "callspec", None) and item.callspec.id
        by = LESSONS_RUN_IN_THE_BROWSER.get(lesson)
        if item.originalname == "test_runs_top_to_bottom_in_quick_mode" and by in selected:
            item.add_marker(pytest.mark.skip(reason=f"run top to bottom in JupyterLab by test_lessons.py::{by}"))


def pytest_configure(config):
    """Screenshots of failed tests go to ``test-artifacts/e2e/`` (unless ``--output`` /
    ``--screenshot`` were given; ``--screenshot on`` keeps one of every test).

    Set here rather than in pyproject.toml's ``addopts``: pytest-playwright empties its
    ``--output`` folder at the start of every run, so runs without browser tests would
    wipe the last failure's screenshots, and every run would break where the plugin
    is not installed.
    """
    if config.option.output == "test-results":  # pytest-playwright's default
        config.option.output = str(ARTIFACTS)
    if config.option.screenshot == "off":  # its default
        config.option.screenshot = "only-on-failure"


@pytest.fixture(scope="session")
def browser_type_launch_args(browser_type_launch_args):
    """pytest-playwright's browser launch options (headless unless ``--headed``), with
    Debian's Chromium; skips the browser tests when it is not installed."""
    if not CHROMIUM.exists():
        pytest.skip(f"{CHROMIUM} not found, browser tests skipped (install it: bash .ci/install_browser.sh)")
    # /dev/shm is tiny in many containers, and Chromium's tabs crash when it is full
    return {**browser_type_launch_args, "executable_path": str(CHROMIUM), "args": ["--disable-dev-shm-usage"]}


@pytest.fixture(scope="session")
def browser_context_args(browser_context_args):
    """Every page is 1280 x 900 px, as before: the lessons' check for cut-off widget labels depends on the width."""
    return {**browser_context_args, "viewport": {"width": 1280, "height": 900}}


@pytest.fixture(scope="session")
def base_url():
    """None: no base URL, the pages go to the JupyterLab address chosen at run time.

    (Defined here because pytest-playwright's own stand-in for it, used when the
    pytest-base-url plugin is not installed, makes pytest 9 warn of a deprecation.)
    """


@pytest.fixture(scope="session")
def jupyter_server(pytestconfig, tmp_path_factory):
    """One JupyterLab for the whole run, serving a temporary folder with a copy of
    ``notebooks/`` (the committed notebooks are never opened, so never changed).

    Its log is ``test-artifacts/e2e/jupyterlab.log`` (pytest-playwright empties that
    folder before: autouse fixtures run first).
    """
    root = tmp_path_factory.mktemp("lab-root")
    # The kernel still finds data/ and the weights in the checkout: agn_lite knows where it lives.
    shutil.copytree(REPO_ROOT / "notebooks", root / "notebooks", ignore=shutil.ignore_patterns(".ipynb_checkpoints"))
    log_path = Path(pytestconfig.option.output) / "jupyterlab.log"
    lab = start_jupyter_lab(root, home=tmp_path_factory.mktemp("lab-home"), log_path=log_path)
    yield lab
    stop_jupyter_lab(lab)


@pytest.fixture
def jupyter_lab(jupyter_server):
    """The JupyterLab server, with no kernel left from an earlier test.

    (Shut down before the test rather than after it: a failed test's screenshot is
    taken when its page closes, which can come after this fixture's teardown, and
    should show the notebook as it failed, kernel alive.)
    """
    jupyter_server.shutdown_all_kernels()
    return jupyter_server
