"""The instructor page's camera tab: the browser's camera, live through the real-photo AGN.

The browser asks for the camera (``getUserMedia``), shrinks each frame to
:data:`CAMERA_SIDE` px on its longest side and sends its pixels to the page's kernel as
they are (RGBA bytes: nothing to encode in the browser, nothing to decode in the kernel).
The kernel runs the same :class:`~agn_lite.inference.GraspDetector` as the photo upload,
draws the best grasps and α of both gates, and answers with one JPEG of the three
pictures side by side. The browser sends the next frame only once the last one is answered,
so on a slow machine the frame rate falls instead of a queue growing, and it shows the
frames per second from camera to drawn answer.

The widget is an ``anywidget``: its browser side is the ES module :data:`ESM` below, sent to
the page by the kernel (no build step, nothing from the internet).
"""

from __future__ import annotations

import html
from dataclasses import dataclass

import anywidget
import cv2
import ipywidgets as widgets
import numpy as np
import traitlets

from ..images import NETWORK_SIDE
from ..lessons.figures import draw_ranked_grasps
from .demo import ERROR_COLOUR, PHOTO_CHECKPOINTS, UploadView, alpha_overlay, photo_alphas

#: The longest side of a frame, in px, as the browser sends it: half the photo upload's
#: NETWORK_SIDE, a quarter of its pixels, so the kernel answers while the object is still
#: where it was (the frame rate is what the class sees).
CAMERA_SIDE = NETWORK_SIDE // 2
#: How many grasps are drawn on each frame (the best ones, best first).
N_GRASPS = 3
JPEG_QUALITY = 85  # of the answer: small enough to travel fast, no visible blocks


@dataclass
class FrameResult:
    """One camera frame analysed: the frame (RGB), its best grasps, best first, and α of both gates."""

    image: np.ndarray
    grasps: list
    alphas: dict  # {1: α1, 2: α2}


def frame_image(pixels: bytes, width: int, height: int) -> np.ndarray:
    """A frame's RGBA bytes from the browser (a canvas's ``ImageData``) as an RGB uint8 image.

    Raises ValueError when their number is not ``width x height x 4``: the browser made them, so that is a bug.
    """
    if len(pixels) != width * height * 4:
        raise ValueError(f"a camera frame of {len(pixels)} bytes is not {width} x {height} RGBA pixels")
    return np.frombuffer(pixels, np.uint8).reshape(height, width, 4)[..., :3].copy()


def analyse_frame(detector, image: np.ndarray, n: int = N_GRASPS) -> FrameResult:
    """Run ``detector`` (a GraspDetector) on one RGB frame: its best grasps, and α of both gates."""
    return FrameResult(image, detector(image, n=n), photo_alphas(detector.model, image))


def frame_picture(result: FrameResult) -> np.ndarray:
    """The answer's picture: the best grasps, α2 and α1 (absolute scale) side by side, RGB uint8."""
    image = result.image
    return np.hstack(
        [
            draw_ranked_grasps(image, result.grasps),
            alpha_overlay(image, result.alphas[2]),
            alpha_overlay(image, result.alphas[1]),
        ]
    )


def frame_caption(result: FrameResult) -> str:
    """The line under the picture: each drawn grasp's quality and centre, best first."""
    if not result.grasps:
        return "no grasp above the quality threshold"
    return "best grasps: " + ", ".join(
        f"#{rank} quality {g.quality:.2f} at ({g.x:.0f}, {g.y:.0f}) px" for rank, g in enumerate(result.grasps, start=1)
    )


ESM = """
const NO_CAMERA = {
  NotAllowedError: "the browser was not allowed to use the camera (allow it in the address bar and press Start again)",
  NotFoundError: "no camera found on this computer",
  NotReadableError: "the camera is in use by another program, or the system refused it",
};

function render({ model, el }) {
  const button = document.createElement("button");
  button.className = "jupyter-button agn-camera-start";
  const line = document.createElement("div");  // what the camera is doing, or why it cannot
  line.className = "agn-camera-line";
  const picture = document.createElement("img");
  picture.className = "agn-camera-picture";
  const caption = document.createElement("div");
  caption.className = "agn-camera-caption";
  el.append(button, line, picture, caption);
  const video = document.createElement("video");  // not shown: the answer is the picture
  video.muted = true;
  video.playsInline = true;
  const canvas = document.createElement("canvas");
  let stream = null, waiting = false, timer = null, answers = [], size = "", pictureUrl = null;

  const say = (text, error = false) => {
    line.textContent = text;
    line.style.color = error ? model.get("error_colour") : "";
  };
  const idle = () => {
    stream?.getTracks().forEach((track) => track.stop());
    stream = null;
    button.textContent = "Start the camera";
  };
  const refuse = (text) => {
    idle();
    say(text + ": the upload tab still works", true);
  };
  idle();
  say("Press Start: the browser asks for the camera, then the grasps follow what it sees.");

  async function start() {
    if (!navigator.mediaDevices?.getUserMedia) {
      return refuse("this browser gives this page no camera (it needs http://127.0.0.1 or https)");
    }
    try {
      stream = await navigator.mediaDevices.getUserMedia({ video: true, audio: false });
      video.srcObject = stream;
      await video.play();
    } catch (e) {
      return refuse(NO_CAMERA[e.name] ?? `the camera did not start (${e.name}: ${e.message})`);
    }
    stream.getVideoTracks()[0].addEventListener("ended", () => refuse("the camera stopped"));
    button.textContent = "Stop the camera";
    answers = [];
    say("waiting for the first answer from the kernel");
    send();
  }

  // One frame, shrunk here to the size the network needs, to the kernel as RGBA pixels:
  // only while none is waiting for its answer (so a Stop and Start never runs two loops).
  function send() {
    clearTimeout(timer);
    if (!stream || waiting) return;
    if (!el.isConnected) return idle();  // the page or the widget is gone
    if (el.offsetParent === null || !video.videoWidth) {  // its tab is hidden, or no picture yet: look again soon
      timer = setTimeout(send, 250);
      return;
    }
    const scale = Math.min(1, model.get("side") / Math.max(video.videoWidth, video.videoHeight));
    canvas.width = Math.round(video.videoWidth * scale);
    canvas.height = Math.round(video.videoHeight * scale);
    const context = canvas.getContext("2d", { willReadFrequently: true });
    context.drawImage(video, 0, 0, canvas.width, canvas.height);
    size = `${canvas.width} x ${canvas.height} px`;
    const pixels = context.getImageData(0, 0, canvas.width, canvas.height).data.buffer;
    waiting = true;
    model.send({ type: "frame", width: canvas.width, height: canvas.height }, undefined, [pixels]);
  }

  model.on("msg:custom", (msg, buffers) => {
    waiting = false;
    if (msg.type === "error") return refuse(msg.text);
    if (msg.type !== "answer" || !stream) return;
    if (pictureUrl) URL.revokeObjectURL(pictureUrl);
    pictureUrl = URL.createObjectURL(new Blob([buffers[0]], { type: "image/jpeg" }));
    picture.src = pictureUrl;
    caption.textContent = msg.caption;
    const now = performance.now();
    answers = answers.filter((t) => now - t < 2000).concat([now]);  // the last 2 seconds
    if (answers.length > 1) {
      const rate = (answers.length - 1) / ((now - answers[0]) / 1000);
      say(`${rate.toFixed(1)} frames per second, camera to drawn answer (frames of ${size})`);
    }
    send();  // only now: the kernel has answered the last frame
  });

  button.addEventListener("click", () => (stream ? idle() : start()));
  return () => {
    clearTimeout(timer);
    idle();
    if (pictureUrl) URL.revokeObjectURL(pictureUrl);
  };
}
export default { render };
"""


class LiveCamera(anywidget.AnyWidget):
    """The camera tab's widget, for one ``detector`` (a GraspDetector): frames in, drawn grasps out."""

    _esm = ESM
    side = traitlets.Int(CAMERA_SIDE).tag(sync=True)  # the longest side of a frame, px
    error_colour = traitlets.Unicode().tag(sync=True)

    def __init__(self, detector, error_colour: str, n: int = N_GRASPS):
        super().__init__(error_colour=error_colour)
        self.detector, self.n = detector, n
        self.on_msg(self._received)

    def _received(self, widget, content: dict, buffers: list) -> None:
        """Answer one frame: the picture and its caption, or one line saying what failed. Always answers."""
        if content.get("type") != "frame":
            return
        try:
            image = frame_image(buffers[0], content["width"], content["height"])
            result = analyse_frame(self.detector, image, self.n)
            picture = cv2.cvtColor(frame_picture(result), cv2.COLOR_RGB2BGR)
            jpeg = cv2.imencode(".jpg", picture, [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])[1].tobytes()
        except Exception as e:  # noqa: BLE001 -- a bug, not the instructor's: one line in class, never a traceback
            self.send(
                {
                    "type": "error",
                    "text": f"the kit failed on a camera frame ({type(e).__name__}: {e}); please report it",
                }
            )
            return
        self.send({"type": "answer", "caption": frame_caption(result)}, [jpeg])


def photo_tabs(upload: UploadView) -> widgets.Tab:
    """The page's first section as two tabs: the photo ``upload`` (from ``demo.upload_view``) and the camera.

    The camera uses the upload's detector for the AGN fine-tuned on real photos: one network in memory, not two.
    """
    name = next(name for name, stem in PHOTO_CHECKPOINTS.items() if stem == "agn_real")
    detector = upload.detectors[name]
    intro = widgets.HTML(
        f"Hold one object in front of this computer's camera: each frame, shrunk to {CAMERA_SIDE} px on its "
        f"longest side, goes through the {html.escape(name)} (run by {detector.runtime}). From left to right: "
        f"its best grasps (up to {N_GRASPS}, #1 the best and drawn boldest), then α of gate 2 and of gate 1 on the "
        "absolute scale, black = 0 (suppressed) to yellow = 1 (passed)."
    )
    camera = widgets.VBox([intro, LiveCamera(detector, ERROR_COLOUR)])
    tabs = widgets.Tab([upload.widget, camera])
    tabs.titles = ("upload a photo", "camera")
    return tabs
