"""The instructor page's camera tab, kernel side (agn_lite/commands/live_camera.py): frames in, drawn grasps out.

The browser side (the camera, the frame rate, back-pressure) is tested in Chromium with a
fake camera: tests/e2e/test_demo.py.
"""

import importlib.util
import re

import cv2
import numpy as np
import pytest

from agn_lite.commands import demo, live_camera
from agn_lite.errors import InputError
from agn_lite.synthetic import render_scene


@pytest.fixture(scope="module")
def upload():
    return demo.upload_view(demo.load_models(demo.PHOTO_CHECKPOINTS))


@pytest.fixture(scope="module")
def frame() -> np.ndarray:
    """A synthetic table scene as the browser sends it: shrunk to CAMERA_SIDE on its longest side.

    Scene 10: the real-photo AGN's best grasp is on the object (a box), clearly above those it
    finds on the rig's borders, so where the object moves, the best grasp moves with it.
    """
    return cv2.resize(render_scene(10).rgb, (live_camera.CAMERA_SIDE, live_camera.CAMERA_SIDE * 3 // 4))


def answer(camera, rgb: np.ndarray, size=None):
    """What the kernel sends back for one frame sent as the browser does (RGBA bytes): ``(message, buffers)``."""
    sent = []
    camera.send = lambda message, buffers=None: sent.append((message, buffers))
    height, width = size or rgb.shape[:2]
    rgba = cv2.cvtColor(rgb, cv2.COLOR_RGB2RGBA)
    camera._received(camera, {"type": "frame", "width": width, "height": height}, [memoryview(rgba.tobytes())])
    assert len(sent) == 1  # every frame is answered once: the browser waits for it before the next
    return sent[0]


def best_centre(message) -> tuple:
    x, y = re.match(r"best grasps: #1 quality -?\d+\.\d\d at \((\d+), (\d+)\) px", message["caption"]).groups()
    return int(x), int(y)


def test_photo_tabs_hold_the_upload_and_the_camera_on_the_real_photo_agn(upload):
    tabs = live_camera.photo_tabs(upload)
    assert tabs.titles == ("upload a photo", "camera")
    assert tabs.children[0] is upload.widget
    camera = tabs.children[1].children[1]
    assert camera.detector is upload.detectors["AGN (fine-tuned on real photos)"]  # the upload's, not a second copy
    assert camera.side == live_camera.CAMERA_SIDE
    assert f"(run by {camera.detector.runtime})" in tabs.children[1].children[0].value


def test_a_frame_is_answered_with_its_grasps_and_alphas_drawn(upload, frame):
    camera = live_camera.LiveCamera(upload.detectors["AGN (fine-tuned on real photos)"], demo.ERROR_COLOUR)
    message, buffers = answer(camera, frame)
    assert message["type"] == "answer"
    assert message["caption"].count(" quality ") == live_camera.N_GRASPS
    picture = cv2.imdecode(np.frombuffer(buffers[0], np.uint8), cv2.IMREAD_COLOR)
    height, width = frame.shape[:2]
    assert picture.shape == (height, 3 * width, 3)  # the grasps, α2 and α1 side by side
    grasps, alpha2, alpha1 = np.split(picture.astype(int), 3, axis=1)
    assert np.abs(grasps - cv2.cvtColor(frame, cv2.COLOR_RGB2BGR)).max() > 100  # something drawn on the frame
    assert np.abs(alpha2 - alpha1).mean() > 1  # two different maps


def test_the_grasps_follow_the_object(upload, frame):
    camera = live_camera.LiveCamera(upload.detectors["AGN (fine-tuned on real photos)"], demo.ERROR_COLOUR)
    shift = 40
    moved = cv2.warpAffine(
        frame, np.float32([[1, 0, shift], [0, 1, 0]]), frame.shape[1::-1], borderMode=cv2.BORDER_REPLICATE
    )
    (x0, y0), (x1, y1) = best_centre(answer(camera, frame)[0]), best_centre(answer(camera, moved)[0])
    # moved with the box, give or take a few px: the quality's peak can settle on another spot of the same box
    assert abs(x1 - x0 - shift) <= 12 and abs(y1 - y0) <= 12


def test_a_frame_of_the_wrong_size_gets_one_line_not_an_exception(upload, frame):
    camera = live_camera.LiveCamera(upload.detectors["AGN (fine-tuned on real photos)"], demo.ERROR_COLOUR)
    message, buffers = answer(camera, frame, size=(240, 321))  # one column more than the bytes hold
    assert message["type"] == "error" and not buffers
    assert "a camera frame of 307200 bytes is not 321 x 240 RGBA pixels" in message["text"]
    assert "\n" not in message["text"]


def test_the_demo_command_says_when_anywidget_is_missing(monkeypatch):
    find_spec = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util, "find_spec", lambda name, *a: None if name == "anywidget" else find_spec(name, *a)
    )
    with pytest.raises(InputError, match=r"camera tab needs anywidget, .*pip install anywidget==0\.11\.0$"):
        demo.require_voila()
