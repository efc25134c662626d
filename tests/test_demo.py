"""The instructor page's logic (agn_lite/commands/demo.py): uploads to grasps and α, bad uploads to one clear line."""

import asyncio
import concurrent.futures
import datetime
import shutil
import socket
import struct
import subprocess
import sys
from queue import Empty

import cv2
import jinja2
import numpy as np
import pytest
import zmq
import zmq.asyncio
from jupyter_client.session import Session

from agn_lite.checkpoint import pretrained_path, read_checkpoint
from agn_lite.commands import demo, upload
from agn_lite.commands.cli import main
from agn_lite.errors import InputError
from agn_lite.grasp import Grasp
from agn_lite.inference import GraspDetector
from agn_lite.synthetic import render_scene

from .test_notebooks import read as read_notebook  # as JSON: nbformat takes 3 s to import


def encode(rgb: np.ndarray, suffix: str = ".png", params=()) -> bytes:
    """An RGB image as the bytes of an image file (what a browser uploads)."""
    ok, data = cv2.imencode(suffix, cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), list(params))
    assert ok
    return data.tobytes()


@pytest.fixture(scope="module")
def models():
    return demo.load_models()


@pytest.fixture(scope="module")
def detectors(models):
    return {name: GraspDetector(model, "rgb") for name, model in models.items()}


@pytest.fixture(scope="module")
def scene() -> np.ndarray:
    return render_scene(3).rgb  # a synthetic 640 x 480 photo of an object on a table


def test_good_png_gives_grasps_and_alphas_of_both_models(detectors, scene):
    result = demo.analyse_photo("scene.png", encode(scene), detectors)
    assert result.uploaded_size == (640, 480)
    assert result.image.shape == (480, 640, 3) and result.image.dtype == np.uint8
    assert set(result.grasps) == set(result.alphas) == set(demo.CHECKPOINTS)
    for name in demo.CHECKPOINTS:
        grasps = result.grasps[name]
        assert 1 <= len(grasps) <= demo.N_GRASPS and all(isinstance(g, Grasp) for g in grasps)
        assert [g.quality for g in grasps] == sorted((g.quality for g in grasps), reverse=True)  # best first
        assert result.alphas[name][1].shape == (120, 160)  # gate 1: 4x coarser than the image
        assert result.alphas[name][2].shape == (60, 80)  # gate 2: 8x
        assert all(0 <= a.min() and a.max() <= 1 for a in result.alphas[name].values())
    pictures = demo.result_images(result)
    for name in demo.CHECKPOINTS:
        assert set(pictures[name]) == {"grasps", "alpha1", "alpha2"}
        for picture in pictures[name].values():
            assert picture.shape == (480, 640, 3) and picture.dtype == np.uint8
        assert not np.array_equal(pictures[name]["grasps"], scene)  # the grasps are drawn on it


def test_large_jpeg_is_shrunk_to_640_and_any_size_works(detectors, scene):
    photo = cv2.resize(scene, (1999, 1111))  # sides that are no multiple of the network's stride (16)
    result = demo.analyse_photo("phone photo.jpg", encode(photo, ".jpg"), detectors)
    assert result.uploaded_size == (1999, 1111)
    assert result.image.shape == (356, 640, 3)  # longest side 640, aspect kept
    for alphas in result.alphas.values():  # the α cells over the padding are cut off
        assert alphas[1].shape == (89, 160) and alphas[2].shape == (45, 80)
    small = demo.analyse_photo("small.png", encode(scene[:200, :300]), detectors)
    assert small.image.shape == (200, 300, 3)  # small photos are not enlarged


def test_grayscale_16_bit_and_transparent_pngs_become_rgb():
    gray16 = np.arange(64 * 48, dtype=np.uint16).reshape(48, 64) * 20
    rgba = np.zeros((48, 64, 4), np.uint8)
    for image in (gray16, rgba):
        decoded = upload.decode_upload("odd.png", cv2.imencode(".png", image)[1].tobytes())
        assert decoded.shape == (48, 64, 3) and decoded.dtype == np.uint8


def test_header_sizes_are_read_without_decoding(scene):
    image = scene[:100, :150]
    assert upload.image_size(encode(image)) == (150, 100)
    assert upload.image_size(encode(image, ".jpg")) == (150, 100)
    assert upload.image_size(encode(image, ".jpg", (cv2.IMWRITE_JPEG_PROGRESSIVE, 1))) == (150, 100)
    assert upload.image_size(b"GIF89a...") is None


@pytest.mark.parametrize(
    "name, content, expected",
    [
        (
            "notes.png",
            b"this is a text file, not a photo",
            ["'notes.png'", "not a PNG or JPEG image", "expected a photo saved as .png or .jpg"],
        ),
        ("empty.jpg", b"", ["'empty.jpg'", "empty (0 bytes)", "expected a PNG or JPEG photo"]),
        (
            "header.png",
            b"\x89PNG\r\n\x1a\n\x00\x00",
            ["'header.png'", "damaged PNG", "expected a complete PNG or JPEG"],
        ),
    ],
)
def test_corrupt_bytes_name_the_file_and_what_was_expected(name, content, expected):
    with pytest.raises(InputError) as error:
        upload.decode_upload(name, content)
    for text in expected:
        assert text in str(error.value)


@pytest.mark.parametrize("suffix, fmt", [(".png", "PNG"), (".jpg", "JPEG")])
def test_truncated_files_are_damaged(scene, suffix, fmt):
    data = encode(scene, suffix)
    with pytest.raises(InputError, match=f"'cut{suffix}' is a damaged {fmt} file .*expected a complete PNG or JPEG"):
        upload.decode_upload(f"cut{suffix}", data[: len(data) // 3])


def test_tiny_images_are_refused(scene):
    with pytest.raises(InputError) as error:
        upload.decode_upload("icon.png", encode(scene[:31, :20]))
    assert str(error.value) == "'icon.png' is 20 x 31 px: too small, expected at least 32 px on each side"
    assert upload.decode_upload("just.png", encode(scene[:32, :32])).shape == (32, 32, 3)


def test_huge_files_are_refused_before_decoding(scene):
    too_many_bytes = b"\x89PNG\r\n\x1a\n" + bytes(upload.MAX_BYTES)
    with pytest.raises(InputError) as error:
        upload.decode_upload("scan.png", too_many_bytes)
    assert str(error.value).startswith("'scan.png' is 20.0 MB: too large, expected a PNG or JPEG of at most 20 MB")
    # a small file whose header says 10000 x 6000 px: refused from the header, never decoded
    data = bytearray(encode(scene[:40, :40]))
    data[16:24] = struct.pack(">II", 10000, 6000)
    with pytest.raises(InputError) as error:
        upload.decode_upload("panorama.png", bytes(data))
    assert str(error.value) == (
        "'panorama.png' is 10000 x 6000 px (60 megapixels): too large, expected at most 50 megapixels"
    )


def test_upload_view_shows_pictures_or_one_red_line(models, scene):
    view = demo.upload_view(models)
    upload = {
        "name": "table.png",
        "type": "image/png",
        "size": 0,
        "content": memoryview(encode(scene)),
        "last_modified": datetime.datetime.now(),
    }
    view.upload.value = (upload,)  # what the browser does
    assert view.result is not None and "'table.png': 640 x 480 px" in view.message.value
    assert len(view.results.children) == 2  # one column per AGN
    pictures = [w for column in view.results.children for box in column.children[1:] for w in box.children[1:]]
    classes = sorted(c for picture in pictures for c in picture._dom_classes)
    assert classes == ["agn-demo-alpha"] * 4 + ["agn-demo-grasps"] * 2
    assert all(bytes(picture.value).startswith(b"\x89PNG") for picture in pictures)

    view.show("broken.jpg", b"\xff\xd8\xff garbage")
    assert view.result is None and view.results.children == ()
    assert "color:" + demo.ERROR_COLOUR in view.message.value and "broken.jpg" in view.message.value
    assert "expected a complete PNG or JPEG" in view.message.value and "<br" not in view.message.value


def test_a_bug_is_still_one_line(models, monkeypatch, scene):
    view = demo.upload_view(models)
    monkeypatch.setattr(demo, "photo_alphas", lambda model, image: 1 / 0)
    view.show("table.png", encode(scene))
    assert "'table.png': the kit failed on this photo (ZeroDivisionError" in view.message.value


def test_shipped_runs_share_one_test_split():
    configs = [read_checkpoint(pretrained_path(stem, "rgb"))["config"] for stem in demo.CHECKPOINTS.values()]
    keys = ("data", "split", "split_seed", "seed", "test_fraction", "val_fraction", "folds", "fold", "max_images")
    assert [{k: c.get(k) for k in keys} for c in configs[1:]] == [{k: configs[0].get(k) for k in keys}]


def test_explorers_on_a_small_folder(models, tiny_dataset, monkeypatch):
    monkeypatch.setenv("AGN_LITE_QUICK", "1")
    status = demo.explorer_status()
    assert "running both synthetic AGNs" in status.value and "very first start" in status.value
    data = demo.explorer_data(models, status, folder=tiny_dataset)
    assert set(data.grasps) == set(demo.CHECKPOINTS) and 1 <= len(data.images) <= 8
    assert "held-out test images" in status.value
    assert f"(…/{tiny_dataset.name})" in status.value and str(tiny_dataset.parent) not in status.value
    tab = demo.attention_view(models, data)
    assert tab.titles == tuple(demo.CHECKPOINTS) and len(tab.children) == 2
    assert demo.metric_view(data) is not None


def test_patient_channel_waits_returns_and_times_out():
    """The server's kernel channel (see demo.PatientChannel) keeps get_msg's contract."""
    context = zmq.asyncio.Context()
    receiver, sender = context.socket(zmq.PAIR), zmq.Context.instance().socket(zmq.PAIR)
    sender.connect(f"tcp://127.0.0.1:{receiver.bind_to_random_port('tcp://127.0.0.1')}")
    session = Session()
    channel = demo.PatientChannel(receiver, session)
    channel.slice_s = 0.1  # the server's 1-second slices, shortened so that the test waits less

    async def exchange():
        with pytest.raises(Empty):
            await channel.get_msg(timeout=0.25)  # more than one slice, then no message: Empty
        asyncio.get_running_loop().call_later(0.35, session.send, sender, "status", {"execution_state": "idle"})
        return await channel.get_msg()  # no timeout: waits over more than one slice

    try:
        # In a thread of its own: after the browser tests, Playwright's event loop runs in this one.
        with concurrent.futures.ThreadPoolExecutor(1) as pool:
            assert pool.submit(asyncio.run, exchange()).result()["content"] == {"execution_state": "idle"}
    finally:
        receiver.close(linger=0)
        sender.close(linger=0)
        context.term()


def test_demo_without_voila_says_how_to_install_it(capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "voila", None)  # what an environment without voila does on import
    monkeypatch.setitem(sys.modules, "voila.app", None)
    assert main(["demo", "--no-browser"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "pip install voila" in err and "Traceback" not in err


def test_ports(monkeypatch):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        with pytest.raises(InputError, match=f"--port {port}: that port is in use"):
            demo.choose_port(port)
        monkeypatch.setattr(demo, "DEFAULT_PORT", port)  # the default taken: any free one
        assert demo.choose_port() not in (port, 0)
    with pytest.raises(InputError, match="--port: expected a whole number from 1 to 65535"):
        demo.choose_port(70000)


def test_uploads_are_answered_by_the_real_photo_agn_too(scene):
    photo_models = demo.load_models(demo.PHOTO_CHECKPOINTS)
    assert list(photo_models)[0] == "AGN (fine-tuned on real photos)" and set(demo.CHECKPOINTS) < set(photo_models)
    view = demo.upload_view(photo_models)
    view.show("table.png", encode(scene))
    assert "answered by 3 AGNs" in view.message.value


def test_alpha_pictures_are_absolute_unless_stretched_and_say_so(models, scene):
    image = np.zeros((32, 32, 3), np.uint8)
    dim = np.full((4, 4), 0.2, np.float32)
    dim[0, 0] = 0.3
    absolute = demo.alpha_overlay(image, dim, opacity=1.0)
    stretched = demo.alpha_overlay(image, dim, opacity=1.0, stretch=True)
    assert absolute.max() < 120  # α 0.2-0.3 of 1: dark on the absolute scale
    assert stretched.max() > 200 and stretched.min() < 10  # its own range: the full colour scale
    view = demo.upload_view(models)
    assert view.stretch.value is False  # the absolute scale by default
    view.show("table.png", encode(scene))
    captions = [box.children[0].value for column in view.results.children for box in column.children[2:]]
    assert len(captions) == 4 and all("absolute scale, black = 0 (suppressed) to yellow = 1" in c for c in captions)
    assert "on the absolute scale, 0 black to 1 yellow" in view.message.value
    before = [bytes(box.children[1].value) for column in view.results.children for box in column.children[2:]]
    view.stretch.value = True  # the check box redraws the last photo, no network runs again
    captions = [box.children[0].value for column in view.results.children for box in column.children[2:]]
    assert all("STRETCHED to this map" in c and "(not 0 and 1)" in c for c in captions)
    assert "stretched to each picture's own range" in view.message.value and "'table.png'" in view.message.value
    after = [bytes(box.children[1].value) for column in view.results.children for box in column.children[2:]]
    assert before != after


def test_quality_above_1_is_explained_where_it_shows(models, scene, monkeypatch):
    view = demo.upload_view(models)
    high = [Grasp(320, 240, 0.0, 40, 20, quality=1.3)]
    monkeypatch.setattr(demo.GraspDetector, "__call__", lambda self, image, n=demo.N_GRASPS: high)
    view.show("table.png", encode(scene))
    grasp_captions = [column.children[1].children[0].value for column in view.results.children]
    assert all("1.30" in c and "nothing bounds" in c for c in grasp_captions)
    page = demo.PAGE.read_text()
    assert "Quality above 1?" in page and "has seen real" in page


def test_the_page_says_what_it_is_loading():
    page = read_notebook(demo.PAGE)
    assert "appears all at once" in page["metadata"]["agn_loading"]
    steps = {c.get("id"): c["metadata"].get("agn_loading", "") for c in page["cells"]}
    assert "three AGNs" in steps["photo"] and "50 held-out test images" in steps["explorer-data"]
    template = (demo.OFFLINE_TEMPLATE / "index.html.j2").read_text()
    assert "window.voila_process" in template and 'metadata.get("agn_loading"' in template


@pytest.mark.skipif(shutil.which("node") is None, reason="needs node to run the page's loading script")
def test_the_loading_text_never_counts_past_the_last_step():
    template = (demo.OFFLINE_TEMPLATE / "index.html.j2").read_text()
    script = template.split("<script>")[1].split("</script>")[0]
    page = read_notebook(demo.PAGE)
    script = jinja2.Environment().from_string(script).render(nb=page)
    total = len(page["cells"])
    calls = "".join(f"voila_process({index}, {total}); console.log(text.textContent);" for index in (1, total))
    fake_page = (
        "const text = {textContent: ''}; const document = {getElementById: () => text}; const window = globalThis;"
    )
    shown = subprocess.run(
        ["node", "-e", fake_page + script + calls], capture_output=True, text=True, check=True
    ).stdout.splitlines()
    assert shown[0].endswith(f"(step 2 of {total})")
    assert f"step {total + 1}" not in shown[1] and str(total) in shown[1]
