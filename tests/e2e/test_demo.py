"""The instructor page in a real browser: ``python -m agn_lite demo`` served by Voilà, driven by headless Chromium.

Self-contained: this file starts its own server (a subprocess on a free port, quick
mode, private Jupyter folders) and its own browser, with a fake camera playing a film made
here, and uses nothing from the JupyterLab harness (only pytest-playwright's Playwright, when
the JupyterLab tests already started it: its sync API cannot run twice in one process). It
checks what a teacher would see: the widgets render, an uploaded photo gets its grasp overlays
and α images, a bad upload gets one red line instead of a traceback, the camera tab's grasps
follow the object, and a closed page's kernel is shut down. Skips with one line when Chromium
or Voilà is missing.
"""

import asyncio
import importlib.util
import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import cv2
import numpy as np
import psutil
import pytest
from playwright.sync_api import expect, sync_playwright

from agn_lite.commands.live_camera import CAMERA_SIDE
from agn_lite.synthetic import render_scene

pytestmark = [pytest.mark.e2e, pytest.mark.slow]  # browser tests: the slow stage

REPO = Path(__file__).resolve().parents[2]
ARTIFACTS = REPO / "test-artifacts" / "e2e" / "test_demo"
CHROMIUM = os.environ.get("AGN_LITE_CHROMIUM", "/usr/bin/chromium")
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--no-first-run"]
#: On a fresh clone the demo command generates the synthetic set before it serves (about a minute).
START_TIMEOUT = 240
#: The first page load starts a kernel and runs the page's cells: seconds, but a busy machine can take a minute.
PAGE_TIMEOUT = 180
ERROR_RGB = "rgb(214, 39, 40)"  # demo.ERROR_COLOUR, as the browser reports it


def _missing() -> str | None:
    """Why this file cannot run here (one line), or None."""
    if not os.path.exists(CHROMIUM):
        return f"{CHROMIUM} is missing (apt-get install -y chromium): the instructor page's browser test is skipped"
    if importlib.util.find_spec("voila") is None:
        return "voila is not installed (python -m pip install voila==0.5.13): the instructor page's test is skipped"
    return None


def _free_port() -> int:
    """A TCP port nobody listens on right now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _png(rgb) -> bytes:
    """An RGB image as the bytes of a PNG file."""
    return cv2.imencode(".png", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))[1].tobytes()


@pytest.fixture(scope="module")
def demo_server(tmp_path_factory, request):
    """``python -m agn_lite demo --no-browser`` on a free port (the synthetic set generated
    first, by ``synthetic_data``); stopped (with its kernels) afterwards."""
    reason = _missing()
    if reason:
        pytest.skip(reason)
    request.getfixturevalue("synthetic_data")
    home = tmp_path_factory.mktemp("demo-home")
    port = _free_port()
    env = {
        **os.environ,
        "AGN_LITE_QUICK": "1",  # the explorers on 8 images
        "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]),  # this checkout's package
        # private Jupyter folders: a user's own Jupyter or IPython settings cannot change the page
        "JUPYTER_CONFIG_DIR": str(home / "config"),
        "JUPYTER_DATA_DIR": str(home / "data"),
        "JUPYTER_RUNTIME_DIR": str(home / "runtime"),
        "IPYTHONDIR": str(home / "ipython"),
    }
    log_path = home / "demo.log"
    with open(log_path, "w") as log:
        # its own process group: the teardown stops the command and every kernel it started
        server = subprocess.Popen(
            [sys.executable, "-m", "agn_lite", "demo", "--no-browser", "--port", str(port)],
            stdout=log, stderr=subprocess.STDOUT, env=env, start_new_session=True,
        )  # fmt: skip
    try:
        deadline = time.monotonic() + START_TIMEOUT
        while True:
            if server.poll() is not None:
                pytest.fail(f"the demo command exited with {server.returncode}:\n{log_path.read_text()[-3000:]}")
            if time.monotonic() > deadline:
                pytest.fail(f"the demo server did not listen within {START_TIMEOUT} s:\n{log_path.read_text()[-3000:]}")
            try:
                socket.create_connection(("127.0.0.1", port), timeout=1).close()
                break
            except OSError:
                time.sleep(0.3)
        assert f"instructor page: http://127.0.0.1:{port}/" in log_path.read_text()
        yield SimpleNamespace(url=f"http://127.0.0.1:{port}/", log=log_path, pid=server.pid)
    finally:
        os.killpg(server.pid, signal.SIGTERM)  # Voilà shuts its kernels down on SIGTERM
        try:
            server.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(server.pid, signal.SIGKILL)
            server.wait()


@pytest.fixture(scope="module")
def chromium(request, fake_camera):
    """Headless Debian Chromium, driven by Playwright's sync API, its camera the video ``fake_camera``."""
    args = CHROMIUM_ARGS + [
        "--use-fake-ui-for-media-stream",  # the camera is allowed without asking
        "--use-fake-device-for-media-stream",
        f"--use-file-for-fake-video-capture={fake_camera}",
    ]
    try:
        asyncio.get_running_loop()
    except RuntimeError:  # no Playwright running yet in this process: start one for this file
        with sync_playwright() as playwright:
            browser = playwright.chromium.launch(executable_path=CHROMIUM, headless=True, args=args)
            yield browser
            browser.close()
        return
    # Playwright's sync API cannot start twice in one process: the JupyterLab tests' Playwright is
    # already running (they ran first), so this browser is launched from it.
    browser = request.getfixturevalue("playwright").chromium.launch(executable_path=CHROMIUM, headless=True, args=args)
    yield browser
    browser.close()


#: The fake camera's film: synthetic scene FILMED (640 x 480, larger than the camera tab's frames, so the
#: browser must shrink it), shifted right by 0 and then SHIFT px, each for one second. In scene 10 the
#: real-photo AGN's best grasp is on the object.
FILMED, SHIFT, FPS = 10, 120, 10
#: The frames the browser sends, shrunk to CAMERA_SIDE on their longest side (live_camera.CAMERA_SIDE).
FRAME_WIDTH, FRAME_HEIGHT = CAMERA_SIDE, CAMERA_SIDE * 3 // 4


@pytest.fixture(scope="module")
def fake_camera(tmp_path_factory) -> Path:
    """A YUV4MPEG2 video (what Chromium's fake camera plays, in a loop) of an object that moves."""
    rgb = render_scene(FILMED).rgb
    height, width = rgb.shape[:2]
    path = tmp_path_factory.mktemp("camera") / "moving.y4m"
    with open(path, "wb") as film:
        film.write(f"YUV4MPEG2 W{width} H{height} F{FPS}:1 Ip A1:1 C420jpeg\n".encode())
        for shift in (0, SHIFT):
            moved = cv2.warpAffine(
                rgb, np.float32([[1, 0, shift], [0, 1, 0]]), (width, height), borderMode=cv2.BORDER_REPLICATE
            )
            planes = cv2.cvtColor(moved, cv2.COLOR_RGB2YUV_I420).tobytes()  # Y, then U and V at half size
            film.write((b"FRAME\n" + planes) * FPS)
    return path


def _loading_texts(page) -> list[str]:
    """Every text of Voilà's spinner line, in order, until the page shows its upload control."""
    seen, deadline = [], time.monotonic() + PAGE_TIMEOUT
    while time.monotonic() < deadline:
        try:
            if page.locator(".widget-upload").is_visible():
                break
            text = page.evaluate("() => document.getElementById('loading_text')?.textContent ?? null")
        except Exception:  # noqa: BLE001 -- the document is still arriving: look again
            text = None
        if text and (not seen or seen[-1] != text):
            seen.append(text)
        time.sleep(0.1)
    return seen


def open_page(chromium, server, init_script: str | None = None):
    """A new browser tab (in a context of its own) on the instructor page, every widget rendered.

    ``init_script`` runs in the page before its own scripts (to take the camera away, say).
    """
    context = chromium.new_context(viewport={"width": 1300, "height": 1000})
    if init_script:
        context.add_init_script(init_script)
    page = context.new_page()
    page.outside_requests = []  # the page must work without internet: anything not from the server is listed
    page.on(
        "request",
        lambda r: None if r.url.startswith((server.url, "data:", "blob:")) else page.outside_requests.append(r.url),
    )
    page.set_default_timeout(60_000)
    page.server = server
    try:
        page.goto(server.url, wait_until="commit")  # Voilà streams the page cell by cell
        page.loading_texts = _loading_texts(page)  # what the spinner said while the cells ran
        page.locator(".widget-upload").wait_for(timeout=PAGE_TIMEOUT * 1000)
        metric = page.get_by_text(re.compile(r"accuracy \d+\.\d% \(\d+ of \d+ images\)")).first
        metric.wait_for(timeout=PAGE_TIMEOUT * 1000)
    except Exception:
        _keep_evidence(page, "page-did-not-load")
        context.close()
        raise
    return page


@pytest.fixture(scope="module")
def demo_page(demo_server, chromium):
    """The instructor page open in a browser tab, every widget rendered."""
    page = open_page(chromium, demo_server)
    yield page
    page.context.close()


@pytest.fixture
def instructor(demo_page, request):
    """``demo_page`` for one test; a failure leaves a screenshot and the server's log in test-artifacts/."""
    failed = request.session.testsfailed
    yield demo_page
    if request.session.testsfailed > failed:
        _keep_evidence(demo_page, request.node.name)


def _keep_evidence(page, name: str) -> None:
    """A screenshot of the page and the server's log, in test-artifacts/e2e/test_demo/."""
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / f"{name}.png"))
    (ARTIFACTS / "demo.log").write_text(page.server.log.read_text())


def upload(page, name: str, content: bytes, mime: str = "image/png"):
    """Click the page's upload button and choose one file, as a teacher would.

    Returns the page's message line once it names the file (the kernel has answered).
    """
    with page.expect_file_chooser() as chooser:
        page.locator(".widget-upload").click()
    chooser.value.set_files({"name": name, "mimeType": mime, "buffer": content})
    shown = page.locator(".agn-demo-message").filter(has_text=f"'{name}'")
    shown.wait_for()
    return shown


def test_page_shows_upload_and_both_explorers(instructor):
    assert "Upload a photo" in instructor.locator(".widget-upload").inner_text()
    tabs = instructor.locator(".lm-TabBar-tab").all_inner_texts()
    assert "AGN (paper)" in tabs and "AGN (α-supervised)" in tabs  # one attention explorer per AGN
    assert instructor.get_by_text(re.compile(r"^alpha1 \(\d+x\d+\): mean")).first.is_visible()
    text = instructor.locator("body").inner_text()
    assert "8 held-out test images" in text  # quick mode
    assert "Traceback" not in text and "There was an error when executing cell" not in text


def test_page_needs_no_internet(instructor):
    assert instructor.outside_requests == []


def test_uploaded_photo_gets_grasps_and_alphas(instructor):
    shown = upload(instructor, "table.png", _png(render_scene(5).rgb))
    assert shown.inner_text().startswith("'table.png': 640 x 480 px; decoded and answered by 3 AGNs in")
    expect(instructor.locator("img.agn-demo-grasps")).to_have_count(3)  # one per AGN: real-photo, paper, α-supervised
    expect(instructor.locator("img.agn-demo-alpha")).to_have_count(6)  # α2 and α1 of each
    widths = instructor.eval_on_selector_all(
        "img.agn-demo-grasps, img.agn-demo-alpha", "images => images.map(i => i.complete && i.naturalWidth)"
    )
    assert widths == [640] * 9  # decoded by the browser, at the photo's size
    body = instructor.locator("body").inner_text()
    assert "Traceback" not in body
    assert body.count("absolute scale, black = 0 (suppressed) to yellow = 1") == 6  # the default: α's true scale
    assert "stretch each α picture to its own range" in body  # the option, a check box


def test_page_says_what_it_is_loading(instructor):
    texts = instructor.loading_texts
    assert texts, "the spinner's line was never seen"
    assert not [t for t in texts if t.startswith("Executing")], texts  # Voilà's bare "Executing N of 9"
    assert any(("Starting the page" in t or "three AGNs" in t or "test images" in t) for t in texts), texts
    assert "data/synthetic" in instructor.locator("body").inner_text()  # the data path relative to the kit


@pytest.mark.parametrize(
    "name, content, expected",
    [
        ("broken.png", b"\x89PNG\r\n\x1a\n not really a PNG", "'broken.png' is a damaged PNG file"),
        # 12 MB: more than Tornado lets through a websocket by default (10 MiB); the server raises that limit
        ("big.jpg", b"\xff\xd8\xff" + bytes(12_000_000), "'big.jpg' is a damaged JPEG file"),
    ],
)
def test_bad_upload_gets_one_red_line(instructor, name, content, expected):
    upload(instructor, "first.png", _png(render_scene(6).rgb))  # a good result first: the bad one must replace it
    expect(instructor.locator("img.agn-demo-grasps")).to_have_count(3)
    line = upload(instructor, name, content).locator("span")
    assert line.inner_text().startswith(expected) and "expected" in line.inner_text()
    assert "\n" not in line.inner_text()  # one line
    assert line.evaluate("span => getComputedStyle(span).color") == ERROR_RGB
    expect(instructor.locator("img.agn-demo-grasps, img.agn-demo-alpha")).to_have_count(0)  # the old ones are gone
    assert "Traceback" not in instructor.locator("body").inner_text()


#: How long a closed page's kernel may take to be shut down (the page asks for it as it closes).
KERNEL_SHUTDOWN_TIMEOUT = 30
#: How long the fake camera is watched: three passes of its film, left and right.
WATCH_SECONDS = 6


def _kernels(server) -> int:
    """How many kernels the demo server runs now: its child processes that are ipykernels."""
    count = 0
    for process in psutil.Process(server.pid).children(recursive=True):
        try:
            count += "ipykernel_launcher" in " ".join(process.cmdline())
        except psutil.NoSuchProcess:  # it ended while being looked at
            pass
    return count


def _camera_tab(page):
    """Open the page's camera tab and press its Start button."""
    page.locator(".lm-TabBar-tab", has_text="camera").click()
    page.locator(".agn-camera-start").click()
    return page.locator(".agn-camera-line")


def test_camera_tab_draws_grasps_that_follow_the_object(demo_server, chromium):
    before = _kernels(demo_server)
    page = open_page(chromium, demo_server)
    try:
        assert _kernels(demo_server) == before + 1  # this page's kernel
        line = _camera_tab(page)
        expect(line).to_contain_text("frames per second", timeout=PAGE_TIMEOUT * 1000)
        caption, xs, rates = page.locator(".agn-camera-caption"), set(), []
        deadline = time.monotonic() + WATCH_SECONDS
        while time.monotonic() < deadline:  # the best grasp's centre, as the kernel answers frame after frame
            xs.add(int(re.match(r"best grasps: #1 quality -?\d+\.\d\d at \((\d+), \d+\) px", caption.inner_text())[1]))
            rates.append(float(re.match(r"(\d+\.\d) frames per second, camera to drawn answer", line.inner_text())[1]))
            time.sleep(0.1)
        assert max(xs) - min(xs) > SHIFT * FRAME_WIDTH / 640 / 2, xs  # the grasp moved with the object
        assert max(rates) > 0
        print(f"camera tab: {sum(rates) / len(rates):.1f} frames per second on average, at most {max(rates):.1f}")
        assert f"frames of {FRAME_WIDTH} x {FRAME_HEIGHT} px" in line.inner_text()  # shrunk by the browser
        width = page.eval_on_selector(".agn-camera-picture", "image => image.complete && image.naturalWidth")
        assert width == 3 * FRAME_WIDTH  # the grasps, α2 and α1 side by side
        assert page.outside_requests == [] and "Traceback" not in page.locator("body").inner_text()
        page.locator(".lm-TabBar-tab", has_text="upload a photo").click()
        time.sleep(0.5)  # the frame on its way is answered
        seen = set()
        for _ in range(10):  # 2.5 s: the film moves the object every second, the rate would change too
            seen.add((caption.text_content(), line.text_content()))
            time.sleep(0.25)
        assert len(seen) == 1, seen  # a hidden camera tab sends no frames
    except Exception:
        _keep_evidence(page, "camera")
        page.context.close()
        raise
    page.close(run_before_unload=True)  # as closing its browser tab does: the page asks for its kernel's shutdown
    deadline = time.monotonic() + KERNEL_SHUTDOWN_TIMEOUT
    while _kernels(demo_server) > before and time.monotonic() < deadline:
        time.sleep(0.5)
    page.context.close()
    assert _kernels(demo_server) == before, f"the closed page's kernel still runs {KERNEL_SHUTDOWN_TIMEOUT} s later"


#: Run in the page before its own scripts: a computer without a camera, as the browser reports it.
NO_CAMERA = """
navigator.mediaDevices.getUserMedia = async () => {
  throw new DOMException("Requested device not found", "NotFoundError");
};
"""


def test_without_a_camera_one_red_line_and_the_upload_still_works(demo_server, chromium):
    page = open_page(chromium, demo_server, init_script=NO_CAMERA)
    try:
        line = _camera_tab(page)
        expect(line).to_have_text("no camera found on this computer: the upload tab still works")
        assert line.evaluate("line => getComputedStyle(line).color") == ERROR_RGB
        page.locator(".lm-TabBar-tab", has_text="upload a photo").click()
        upload(page, "table.png", _png(render_scene(5).rgb))
        expect(page.locator("img.agn-demo-grasps")).to_have_count(3)
    except Exception:
        _keep_evidence(page, "no-camera")
        raise
    finally:
        page.context.close()
