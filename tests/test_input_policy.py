"""One policy for every image the kit reads from a user (agn_lite/images.py): predict, --data folders, the page.

Each bad image gets one line naming the file and what was expected, exit status 2,
before it is decoded, and the same words wherever it is read. Also: --data folders
are searched without their hidden folders, and a sample id found twice is refused.
"""

import hashlib
import json
import shutil
import struct
import zlib

import cv2
import numpy as np
import pytest

from agn_lite.checkpoint import save_checkpoint
from agn_lite.commands import upload
from agn_lite.commands.cli import main
from agn_lite.cornell import find_cornell_samples, load_rgb
from agn_lite.errors import InputError
from agn_lite.models import build_model


def _png(width: int, height: int, rows: bytes | None = None) -> bytes:
    """A grey PNG written by hand: OpenCV refuses to write the extreme sizes tested here.

    ``rows=None`` writes the header only (a file that declares a size it does not hold).
    """

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    header = chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0))  # 8-bit grey
    body = b"" if rows is None else chunk(b"IDAT", zlib.compress(rows, 1)) + chunk(b"IEND", b"")
    return b"\x89PNG\r\n\x1a\n" + header + body


def _grey_png(width: int, height: int) -> bytes:
    return _png(width, height, (b"\x00" + b"\x80" * width) * height)  # each row: filter byte, pixels


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    w = tmp_path_factory.mktemp("policy")
    save_checkpoint(w / "fcn.pt", build_model("fcn"), {"model": "fcn", "input": "rgb"})
    cv2.imwrite(str(w / "tiny.png"), np.full((10, 10, 3), 128, np.uint8))
    cv2.imwrite(str(w / "strip.png"), np.full((1, 5000, 3), 128, np.uint8))
    cv2.imwrite(str(w / "ribbon.png"), np.full((32, 5000, 3), 128, np.uint8))
    (w / "bomb.png").write_bytes(_png(30000, 30000))  # declares 900 megapixels in a few bytes
    (w / "column.png").write_bytes(_grey_png(32, 1_250_000))  # valid: 40 megapixels, 32 px wide
    return w


def snapshot(folder):
    return {str(p): hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.rglob("*")) if p.is_file()}


# (case id, file, what the one line must contain) -- the same for predict, a --data folder and the page
BAD_IMAGES = [
    ("10x10", "tiny.png", ["10 x 10 px: too small", "at least 32 px"]),
    ("1x5000-strip", "strip.png", ["5000 x 1 px: too small"]),
    ("32x5000-ribbon", "ribbon.png", ["5000 x 32 px: too elongated", "at most 20 times"]),
    ("declares-30000x30000", "bomb.png", ["30000 x 30000 px (900 megapixels): too large", "at most 50"]),
    ("32x1250000-valid", "column.png", ["32 x 1250000 px: too elongated"]),
]


@pytest.mark.parametrize("name,needles", [c[1:] for c in BAD_IMAGES], ids=[c[0] for c in BAD_IMAGES])
def test_predict_refuses_before_decoding(world, monkeypatch, capfd, name, needles):
    monkeypatch.chdir(world)
    before = snapshot(world)
    code = main(["predict", name, "--checkpoint", "fcn.pt"])
    out, err = capfd.readouterr()
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and f"'{name}'" in lines[0], err
    assert all(needle in lines[0] for needle in needles) and "damaged" not in lines[0], lines[0]
    assert out == "" and snapshot(world) == before


@pytest.mark.parametrize("name,needles", [c[1:] for c in BAD_IMAGES], ids=[c[0] for c in BAD_IMAGES])
def test_the_page_and_the_readers_say_the_same(world, name, needles):
    content = (world / name).read_bytes()
    with pytest.raises(InputError) as page:
        upload.decode_upload(name, content)
    with pytest.raises(InputError) as reader:
        load_rgb(world / name)
    assert str(page.value) == str(reader.value).replace(str(world / name), name)
    assert all(needle in str(page.value) for needle in needles)


@pytest.mark.parametrize("command", ["evaluate", "train"])
def test_a_data_folder_with_a_pixel_bomb_is_refused_in_one_line(world, tiny_dataset_copy, tmp_path, capfd, command):
    (tiny_dataset_copy / "pcd0100r.png").write_bytes((world / "bomb.png").read_bytes())
    before = snapshot(tiny_dataset_copy)
    argv = (
        ["evaluate", "--checkpoint", str(world / "fcn.pt"), "--subset", "all"]
        if command == "evaluate"
        else ["train", "--model", "fcn", "--epochs", "1", "--batches-per-epoch", "1", "--out", str(tmp_path / "r")]
    )
    code = main([*argv, "--data", str(tiny_dataset_copy)])
    err = capfd.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "pcd0100r.png' is 30000 x 30000 px" in err[0], err
    assert snapshot(tiny_dataset_copy) == before and not (tmp_path / "r" / "last.pt").exists()


def test_a_large_photo_is_shrunk_first_and_says_so(world, tmp_path, capsys):
    photo = np.full((3000, 4000, 3), 90, np.uint8)  # a phone photo
    cv2.rectangle(photo, (1750, 1250), (2250, 1750), (250, 250, 250), -1)
    cv2.imwrite(str(tmp_path / "photo.jpg"), photo)
    code = main(["predict", str(tmp_path / "photo.jpg"), "--checkpoint", str(world / "fcn.pt"), "--n", "3"])
    out = capsys.readouterr().out
    assert code == 0 and "is 4000 x 3000 px: shrunk to 640 x 480 px" in out, out
    code = main(["predict", str(tmp_path / "photo.jpg"), "--checkpoint", str(world / "fcn.pt"), "--json"])
    result = json.loads(capsys.readouterr().out)
    assert result["size"] == [4000, 3000] and result["network_scale"] == 0.16
    assert all(0 <= g["x"] <= 4000 and 0 <= g["y"] <= 3000 for g in result["grasps"])  # the original's pixels


def test_hidden_folders_are_not_searched(tiny_dataset_copy):
    shutil.copytree(tiny_dataset_copy, tiny_dataset_copy / ".leftover-copy")
    shutil.copytree(tiny_dataset_copy / ".leftover-copy", tiny_dataset_copy / "sub" / ".ipynb_checkpoints")
    assert [s.id for s in find_cornell_samples(tiny_dataset_copy)] == [f"{100 + i:04d}" for i in range(12)]


def test_a_sample_id_twice_is_refused_naming_both_files(tiny_dataset_copy, tmp_path, capfd):
    (tiny_dataset_copy / "copy").mkdir()
    for name in ("pcd0105r.png", "pcd0105cpos.txt"):
        shutil.copy(tiny_dataset_copy / name, tiny_dataset_copy / "copy" / name)
    code = main(["train", "--data", str(tiny_dataset_copy), "--model", "fcn", "--out", str(tmp_path / "r")])
    err = capfd.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    assert "sample id 0105 appears twice" in err[0] and "copy/pcd0105cpos.txt" in err[0]
    assert f"'{tiny_dataset_copy / 'pcd0105cpos.txt'}'" in err[0]
