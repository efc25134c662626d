"""The instructor page: ``python -m agn_lite demo`` (a code-free page for the classroom).

The page is the notebook ``agn_lite/pages/instructor.ipynb``, served by Voilà on this
machine (no internet needed). It shows, on the shipped weights,

* **a photo upload**: a photo of an object on a table -> the best grasps and α of both
  gates, for the AGN fine-tuned on real photos (``agn_real_rgb.pt``), the paper-faithful
  AGN (``agn_rgb.pt``) and the α-supervised AGN (``agn_att_rgb.pt``) side by side;
* beside it **a camera tab**: the real-photo AGN live on the browser's camera
  (:mod:`agn_lite.commands.live_camera`);
* the **attention explorer** of notebook 04 and the **metric explorer** of notebook 05,
  on the held-out test images of the shipped runs.

Everything the page computes is here (the camera tab's part in ``live_camera``); its cells
only call these functions. A bad upload (not an image, damaged, too large, too small)
becomes one red line on the page naming the file and what was expected, never a traceback.
"""

from __future__ import annotations

import html
import importlib.util
import os
import socket
import time
from dataclasses import dataclass
from pathlib import Path
from queue import Empty
from types import SimpleNamespace

import cv2
import ipywidgets as widgets
import matplotlib
import numpy as np
import tornado.web
from jupyter_client.asynchronous import AsyncKernelClient
from jupyter_client.channels import AsyncZMQSocketChannel
from traitlets import Type
from traitlets.config import Config

from .. import checks
from ..analysis.alpha import GATES, attention_maps
from ..checkpoint import load_model, pretrained_path, read_checkpoint
from ..data import preprocess
from ..environment import quick
from ..errors import InputError
from ..inference import GraspDetector, network_stride, pad_to_stride
from ..lessons.examples import collect, held_out_dataset
from ..lessons.explorers import attention_explorer, metric_explorer
from ..lessons.figures import draw_ranked_grasps
from ..synthetic import ensure_dataset
from ..training.device import use_threads
from .upload import ACCEPT, MAX_BYTES, MAX_PIXELS, MIN_SIDE, NETWORK_SIDE, decode_upload, shrink_for_network

#: How many grasps are drawn on an uploaded photo (the best ones, best first).
N_GRASPS = 3

#: The shipped AGNs the page compares: page name -> checkpoint name (``weights/<name>_rgb.pt``).
CHECKPOINTS = {"AGN (paper)": "agn", "AGN (α-supervised)": "agn_att"}  # trained on the synthetic set
#: For uploaded photos: the AGN fine-tuned on real Cornell photos first, beside the two synthetic ones.
PHOTO_CHECKPOINTS = {"AGN (fine-tuned on real photos)": "agn_real"} | CHECKPOINTS

PAGE = Path(__file__).parents[1] / "pages" / "instructor.ipynb"
OFFLINE_TEMPLATE = Path(__file__).parents[1] / "pages" / "offline"  # Voilà's page template, minus its CDN links
DEFAULT_PORT = 8866  # Voilà's usual port
#: An upload reaches the kernel as one websocket message, and Tornado refuses messages over
#: 10 MiB by default (the page would just stop answering). With this limit, every file up to
#: it reaches the checks of agn_lite.commands.upload and gets a clear message, including one over MAX_BYTES.
WEBSOCKET_LIMIT = 256 * 2**20
#: Every page load starts a kernel (its memory: the README), shut down when its tab is closed or reloaded
#: (the page's leave request). A tab whose leave request never came (a crashed browser) has its kernel shut
#: down after this many idle seconds; a kernel with its page still open never is.
CLOSED_PAGE_TIMEOUT = 600
#: The most pages (kernels) open at once, by default: what a laptop's memory holds beside the rest (``--max-pages``).
MAX_PAGES = 4
ERROR_COLOUR = "#d62728"

# --- the networks on a photo -------------------------------------------------------------


def load_models(checkpoints: dict = CHECKPOINTS) -> dict:
    """The shipped AGNs of ``checkpoints`` (:data:`CHECKPOINTS` or :data:`PHOTO_CHECKPOINTS`), by page name.

    The page's first work, so it also applies the kit's thread policy in the page's kernel
    (the ``demo`` command's own process applies it to itself only).
    """
    use_threads()
    return {
        name: load_model(pretrained_path(stem, "rgb"), model="agn", input="rgb")[0]
        for name, stem in checkpoints.items()
    }


def photo_alphas(model, image: np.ndarray) -> dict:
    """α of both gates of ``model`` on a whole RGB image of any size: ``{1: α1, 2: α2}``.

    α1 is on a grid 4x coarser than the image, α2 8x. The network needs sides divisible
    by its stride (16), so the input is padded by edge replication, as
    :class:`~agn_lite.inference.GraspDetector` does, and the cells over the padding are
    cut off again.
    """
    height, width = image.shape[:2]
    x = pad_to_stride(preprocess(image), network_stride(model))
    _, alphas = attention_maps(model, x)
    kept = {}
    for gate, alpha in alphas.items():
        cell = x.shape[1] // alpha.shape[0]  # pixels per α cell: 4 or 8
        kept[gate] = alpha[: -(-height // cell), : -(-width // cell)]  # the cells that touch the image
    return kept


@dataclass
class PhotoResult:
    """What the page shows for one uploaded photo (see :func:`analyse_photo`)."""

    name: str
    uploaded_size: tuple  # (width, height) of the file as uploaded
    image: np.ndarray  # the RGB image the networks saw (shrunk to NETWORK_SIDE)
    grasps: dict  # {model name: its best grasps, best first}
    alphas: dict  # {model name: {1: α1, 2: α2}}
    seconds: float  # decoding, shrinking and every network


def analyse_photo(name: str, content: bytes, detectors: dict, n: int = N_GRASPS) -> PhotoResult:
    """Decode an uploaded file, shrink it, and run each of ``detectors`` (``{name: GraspDetector}``) on it.

    Raises :class:`InputError` (see :func:`decode_upload`) for a file that is not a usable photo.
    """
    start = time.perf_counter()
    rgb = decode_upload(name, content)
    image = shrink_for_network(rgb)
    grasps = {model_name: detector(image, n=n) for model_name, detector in detectors.items()}
    alphas = {model_name: photo_alphas(detector.model, image) for model_name, detector in detectors.items()}
    return PhotoResult(name, (rgb.shape[1], rgb.shape[0]), image, grasps, alphas, time.perf_counter() - start)


def alpha_overlay(image: np.ndarray, alpha: np.ndarray, opacity: float = 0.6, stretch: bool = False) -> np.ndarray:
    """α over the image as an RGB uint8 picture in inferno colours (bright = passes most).

    ``stretch=False`` (the page's default): the absolute scale, black at α = 0 (suppressed)
    to yellow at α = 1 (passed), so a dim picture means a gate that passes little.
    ``stretch=True``: colours over α's own range, as notebook 04's explorer can
    (:func:`agn_lite.lessons.figures.overlay_attention`): the pattern shows, but any difference
    looks large. Drawn with numpy: no figure to manage.
    """
    height, width = image.shape[:2]
    resized = cv2.resize(alpha.astype(np.float32), (width, height), interpolation=cv2.INTER_LINEAR)
    low, high = (float(alpha.min()), float(alpha.max())) if stretch else (0.0, 1.0)
    scaled = np.clip((resized - low) / max(high - low, 1e-3), 0, 1)
    colours = matplotlib.colormaps["inferno"](scaled)[..., :3] * 255
    return (image * (1 - opacity) + colours * opacity).round().astype(np.uint8)


def result_images(result: PhotoResult, stretch: bool = False) -> dict:
    """The page's pictures of one photo: ``{model name: {"grasps", "alpha2", "alpha1": RGB uint8 arrays}}``.

    α on the absolute 0-to-1 scale, or stretched to each map's own range (``stretch``, :func:`alpha_overlay`).
    """
    return {
        name: {
            "grasps": draw_ranked_grasps(result.image, result.grasps[name]),
            "alpha2": alpha_overlay(result.image, alphas[2], stretch=stretch),
            "alpha1": alpha_overlay(result.image, alphas[1], stretch=stretch),
        }
        for name, alphas in result.alphas.items()
    }


# --- the page's upload control -----------------------------------------------------------


def _png(rgb: np.ndarray) -> bytes:
    """An RGB image as the bytes of a PNG file (what an ``ipywidgets.Image`` shows)."""
    return cv2.imencode(".png", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))[1].tobytes()


def _picture(rgb: np.ndarray, caption: str, css_class: str) -> widgets.VBox:
    """A caption above an image, as widgets (``css_class`` lets the browser test find the image)."""
    image = widgets.Image(value=_png(rgb), format="png", layout=widgets.Layout(width="400px"))
    image.add_class(css_class)
    return widgets.VBox([widgets.HTML(f"<small>{html.escape(caption)}</small>"), image])


def _alpha_caption(gate: int, alpha: np.ndarray, stretch: bool = False) -> str:
    """What an α picture shows, in words: the gate, its grid, the colour scale and α's range."""
    cells = f"α{gate}, {GATES[gate]}: {alpha.shape[1]} x {alpha.shape[0]} cells"
    if stretch:
        return (
            f"{cells}; STRETCHED to this map's own range: dark = {alpha.min():.2f}, bright = {alpha.max():.2f} "
            f"(not 0 and 1), mean {alpha.mean():.2f}"
        )
    return (
        f"{cells}; absolute scale, black = 0 (suppressed) to yellow = 1 (passed): this map spans "
        f"{alpha.min():.2f} to {alpha.max():.2f}, mean {alpha.mean():.2f}"
    )


#: What the grasp caption adds when a best grasp's quality is above 1 (notebook 04 explains it too).
QUALITY_ABOVE_1 = (
    " (above 1: the quality is the network's raw output, a regression towards the 0-to-1 labels that nothing "
    "bounds; the grasps are still ranked by it)"
)


class UploadView:
    """The photo upload: ``.upload`` (the control), ``.message`` (one line), ``.results`` (the pictures).

    ``.widget`` is what the page displays. :meth:`show` does what an upload does (tests call it
    directly); ``.result`` holds the last good :class:`PhotoResult`, None after a bad upload.
    """

    def __init__(self, models: dict):
        self.detectors = {name: GraspDetector(model, "rgb") for name, model in models.items()}
        self.result = None
        self.upload = widgets.FileUpload(accept=ACCEPT, multiple=False, description="Upload a photo")
        self.message = widgets.HTML()
        self.message.add_class("agn-demo-message")
        self.results = widgets.HBox()
        self.stretch = widgets.Checkbox(
            value=False,
            description="stretch each α picture to its own range (shows the pattern, exaggerates differences)",
            indent=False,
            layout=widgets.Layout(width="auto"),
        )
        self.stretch.observe(lambda change: self._draw(), names="value")
        intro = widgets.HTML(
            f"A photo of one object on a table, seen from above: PNG or JPEG, at most {MAX_BYTES / 1e6:.0f} MB "
            f"and {MAX_PIXELS / 1e6:.0f} megapixels, at least {MIN_SIDE} px a side. Larger photos are shrunk to "
            f"{NETWORK_SIDE} px on their longest side before the networks see them (they were trained on "
            f"{NETWORK_SIDE} x 480 scenes), so the answer is instant on a laptop CPU."
        )
        self.widget = widgets.VBox([intro, self.upload, self.stretch, self.message, self.results])
        self.upload.observe(self._uploaded, names="value")

    def _uploaded(self, change) -> None:
        for file in change["new"]:
            self.show(file["name"], bytes(file["content"]))

    def show(self, name: str, content: bytes) -> None:
        """Analyse one uploaded file and show its grasps and α, or one red line saying what is wrong."""
        try:
            result = analyse_photo(name, content, self.detectors)
        except InputError as e:
            return self._refuse(str(e))
        except Exception as e:  # noqa: BLE001 -- a bug, not the photo: still one line in class, never a traceback
            return self._refuse(f"'{name}': the kit failed on this photo ({type(e).__name__}: {e}); please report it")
        self.result = result
        self._draw()

    def _draw(self) -> None:
        """The pictures of the last good photo, α on the scale the check box asks for, then the message line."""
        result, stretch = self.result, self.stretch.value
        if result is None:
            return
        columns = []
        for model_name, pictures in result_images(result, stretch).items():
            grasps, alphas = result.grasps[model_name], result.alphas[model_name]
            qualities = ", ".join(f"#{rank} {g.quality:.2f}" for rank, g in enumerate(grasps, start=1))
            grasp_caption = f"best grasps by quality: {qualities}" if grasps else "no grasp above the quality threshold"
            if any(g.quality > 1 for g in grasps):
                grasp_caption += QUALITY_ABOVE_1
            columns.append(
                widgets.VBox(
                    [
                        widgets.HTML(f"<b>{html.escape(model_name)}</b>"),
                        _picture(pictures["grasps"], grasp_caption, "agn-demo-grasps"),
                        _picture(pictures["alpha2"], _alpha_caption(2, alphas[2], stretch), "agn-demo-alpha"),
                        _picture(pictures["alpha1"], _alpha_caption(1, alphas[1], stretch), "agn-demo-alpha"),
                    ]
                )
            )
        self.results.children = columns
        (width, height), (w, h) = result.uploaded_size, result.image.shape[1::-1]
        shrunk = f", shrunk to {w} x {h} px for the networks" if (w, h) != (width, height) else ""
        scale = "stretched to each picture's own range" if stretch else "on the absolute scale, 0 black to 1 yellow"
        runtimes = " and ".join(sorted({detector.runtime for detector in self.detectors.values()}))
        self.message.value = (  # last: the line describes what is shown
            f"'{html.escape(result.name, quote=False)}': {width} x {height} px{shrunk}; decoded and answered by "
            f"{len(self.detectors)} AGNs in {result.seconds:.2f} s (run by {runtimes}). In yellow: each AGN's "
            f"best grasps (up to {N_GRASPS}, numbered as in the caption above them, #1 the best and drawn boldest; "
            f"the thick bars are the gripper's jaws). Below them α of each gate, {scale}."
        )

    def _refuse(self, text: str) -> None:
        self.result = None
        self.results.children = ()
        self.message.value = f"<span style='color:{ERROR_COLOUR}'>{html.escape(text, quote=False)}</span>"


def upload_view(models: dict) -> UploadView:
    """The photo upload of the page, for ``models`` (:func:`load_models`). Display ``.widget``."""
    return UploadView(models)


# --- the page's explorers ----------------------------------------------------------------


def explorer_status() -> widgets.HTML:
    """The explorers' status line, in a cell of its own; :func:`explorer_data` replaces it once they are loaded.

    Voilà shows the page only once every cell has run (its spinner says what is loading
    meanwhile, from the page's ``agn_loading`` metadata), so this first text is what a
    front end that shows cells as they run (JupyterLab) displays while the data loads.
    """
    return widgets.HTML(
        "Loading the explorers' test images and running both synthetic AGNs on them. <b>On this machine's "
        "very first start the synthetic data set is generated first</b> (a progress bar in the terminal)."
    )


def _kit_relative(folder) -> str:
    """``folder`` relative to the kit's root when it lies inside it (no machine's absolute path on the page)."""
    folder, root = Path(os.path.abspath(folder)), Path(os.path.abspath(Path(__file__).parents[2]))  # links kept
    try:
        return str(folder.relative_to(root))
    except ValueError:  # the user's own data, e.g. a Cornell download: its folder's name
        return f"$AGN_LITE_DATA = …/{folder.name}" if os.environ.get("AGN_LITE_DATA") else f"…/{folder.name}"


def explorer_data(models: dict, status: widgets.HTML | None = None, folder=None) -> SimpleNamespace:
    """Both AGNs run once on the held-out test images of the shipped runs (see :func:`collect`).

    Both shipped runs were trained with the same split settings, so they share one test
    split (``tests/test_demo.py`` checks it). The images come from ``folder`` (a
    Cornell-format folder), by default the kit's data set
    (:func:`~agn_lite.synthetic.ensure_dataset`, generated on first use). ``status`` (from
    :func:`explorer_status`) says when the explorers are ready. Quick mode: 8 images.
    """
    start = time.perf_counter()
    config = read_checkpoint(pretrained_path("agn", "rgb"))["config"]
    data_dir = folder or ensure_dataset(progress=False)  # a progress bar would only show once the cell is done
    test = held_out_dataset(config, data=data_dir)
    data = collect(models, test, indices=range(min(quick(len(test), 8), len(test))))
    if status is not None:
        status.value = (
            f"The explorers below use {len(data.images)} held-out test images of the shipped runs "
            f"({html.escape(_kit_relative(data_dir))}), loaded in {time.perf_counter() - start:.1f} s."
        )
    return data


def attention_view(models: dict, data: SimpleNamespace) -> widgets.Tab:
    """Notebook 04's attention explorer, one tab per model: α of each gate, and gates switched off."""
    tab = widgets.Tab([attention_explorer(model, data, name).widget for name, model in models.items()])
    tab.titles = tuple(models)
    return tab


def metric_view(data: SimpleNamespace) -> widgets.VBox:
    """Notebook 05's metric explorer: the Jaccard threshold and angle tolerance, and the accuracy they give."""
    return metric_explorer(data).widget


# --- the server ----------------------------------------------------------------------------


def require_voila():
    """Voilà's application class, or an :class:`InputError` saying how to install it (or anywidget)."""
    try:  # imported here, not at the top: Voilà is optional, only this page needs it
        from voila.app import Voila
    except ImportError:
        raise InputError(
            "the instructor page needs Voilà, which is not installed: python -m pip install voila==0.5.13"
        ) from None
    if importlib.util.find_spec("anywidget") is None:  # the page's kernel would fail on it: say so before serving
        raise InputError(
            "the instructor page's camera tab needs anywidget, which is not installed: "
            "python -m pip install anywidget==0.11.0"
        )
    return Voila


def choose_port(port: int | None = None) -> int:
    """``port`` if it is free on this machine (else an InputError); without one 8866, or any free port.

    Probed as the server binds it (with ``SO_REUSEADDR``, as Tornado does), so the port of a
    demo just stopped, whose closed connections the system still remembers, is free at once.
    """
    if port is not None:
        checks.count(port, "--port", minimum=1, maximum=65535)
    for candidate in [port] if port is not None else [DEFAULT_PORT, 0]:  # 0: the system picks a free one
        with socket.socket() as s:
            s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            try:
                s.bind(("127.0.0.1", candidate))
            except OSError:
                continue
            return s.getsockname()[1]
    raise InputError(
        f"--port {port}: that port is in use on this machine (another demo still running?): "
        f"pick another one, or leave --port out"
    )


class PatientChannel(AsyncZMQSocketChannel):
    """A kernel channel that looks at its socket again every second while it waits for a message.

    Why: with this kit's pinned pyzmq / jupyter_client, an asyncio wait on a kernel socket
    sometimes misses the wake-up of a message that has already arrived. Voilà then waits
    forever for the reply to one of the page's cells (in practice the last), and the page
    never finishes loading (measured on a busy 2-core machine: 2 to 5 page loads in 10;
    with this channel, none in 32). Waiting in 1-second slices checks the socket again, so
    a missed wake-up costs at most a second.
    """

    slice_s = 1.0  # how long one look at the socket waits

    async def get_msg(self, timeout: float | None = None) -> dict:
        """The next message, waiting at most ``timeout`` seconds (None: as long as it takes)."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            wait = self.slice_s if deadline is None else min(self.slice_s, max(0.0, deadline - time.monotonic()))
            if await self.socket.poll(int(wait * 1000)):
                return await self._recv()
            if deadline is not None and time.monotonic() >= deadline:
                raise Empty


class PatientKernelClient(AsyncKernelClient):
    """The kernel client Voilà runs the page's cells with: :class:`PatientChannel` for replies and outputs."""

    shell_channel_class = Type(PatientChannel)
    iopub_channel_class = Type(PatientChannel)


def page_guard(max_pages: int):
    """Voilà's prelaunch hook, run on each page load before its kernel starts (see :func:`serve`).

    It refuses the load (HTTP 503, saying why) once ``max_pages`` kernels run, and sets
    the page's ``_xsrf`` cookie: Voilà sends the page before anything else sets it, and the
    page's leave request (which shuts its kernel down) is refused without it.
    """

    def guard(request, notebook, cwd):
        running = len(request.kernel_manager.list_kernel_ids())
        if running >= max_pages:
            raise tornado.web.HTTPError(
                503,
                reason=f"The instructor page is open in {running} tab{'s' if running != 1 else ''}, the most this "
                f"server allows (demo --max-pages {max_pages}): close one, then reload this one",
            )
        request.xsrf_token  # noqa: B018 -- reading it sets the cookie, while the response's headers are still open

    return guard


def serve(port: int | None = None, open_browser: bool = True, max_pages: int = MAX_PAGES) -> None:
    """Serve the instructor page with Voilà at ``http://127.0.0.1:PORT/`` until Ctrl+C.

    The data set is made ready first (generated on this machine's first start, about a
    minute, with a progress bar here), so the page itself opens in seconds. At most
    ``max_pages`` pages are open at once (a kernel each); a request whose ``Host`` is not
    this machine's (``localhost`` or a loopback address) is refused, so a web page on the
    internet cannot reach the server through DNS rebinding.
    """
    max_pages = checks.count(max_pages, "--max-pages")
    voila = require_voila()
    port = choose_port(port)
    print("checking the data set (on this machine's first start it is generated, with a progress bar)", flush=True)
    print(f"data: {ensure_dataset()}", flush=True)
    print(f"instructor page: http://127.0.0.1:{port}/  (Ctrl+C stops it)", flush=True)
    config = Config()
    config.Voila.tornado_settings = {
        "websocket_max_message_size": WEBSOCKET_LIMIT,
        # Voilà turns Jupyter's Host check off; on again, every handler answers only a local Host with 403 otherwise
        "allow_remote_access": False,
        "local_hostnames": ["localhost"],
    }
    config.VoilaConfiguration.prelaunch_hook = page_guard(max_pages)
    config.MappingKernelManager.cull_idle_timeout = CLOSED_PAGE_TIMEOUT
    config.MappingKernelManager.cull_interval = 60
    config.AsyncKernelManager.client_class = f"{__name__}.PatientKernelClient"
    argv = [str(PAGE), f"--port={port}", "--Voila.ip=127.0.0.1", "--show_tracebacks=False"]
    app = voila.instance(config=config)
    app.initialize(argv + ([] if open_browser else ["--no-browser"]))
    app.template_paths.insert(0, str(OFFLINE_TEMPLATE))  # found before Voilà's own page template
    app.start()
