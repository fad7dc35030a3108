"""The pixel limit of image files: checked on the header of a PNG, JPEG or TIFF before
anything is decoded, set by LENSDIST_MAX_IMAGE_PIXELS, a failure of that image alone in a
batch; Pillow's own decompression-bomb check neither runs nor is changed."""

from __future__ import annotations

import io
import struct
import warnings
import zlib
from pathlib import Path

import numpy as np
import pytest
import tifffile
from PIL import Image, ImageFile

import lensdist as ld
from lensdist.cli import main
from lensdist.cli.undistort_images import EXIT_FAILED_IMAGES
from lensdist.image import files

W, H = 64, 48
CAM = ld.Camera((W, H), 60.0, 60.0, 31.5, 23.5, model=ld.Brown(k=[-0.2]), name="small")
#: The size the crafted headers claim: 144 MP, the fuzzer's case (below the default limit,
#: which admits medium-format cameras: the tests lower the limit through the variable).
BIG = 12000
#: A limit between a real test image and the crafted claim.
LOWERED = 10**8
ENV = files.MAX_PIXELS_ENV


def png_header(width: int, height: int) -> bytes:
    """A PNG that claims ``width`` × ``height`` RGB and holds a few bytes of pixels."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        crc = zlib.crc32(kind + data)
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", crc)

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    idat = zlib.compress(b"\0" * 64)
    return files.PNG_SIGNATURE + chunk(b"IHDR", ihdr) + chunk(b"IDAT", idat) + chunk(b"IEND", b"")


def jpeg_header(width: int, height: int) -> bytes:
    """A real small JPEG whose start-of-frame is made to claim ``width`` × ``height``."""
    buf = io.BytesIO()
    Image.fromarray(np.zeros((8, 8, 3), np.uint8)).save(buf, format="JPEG")
    data = bytearray(buf.getvalue())
    sof = data.index(b"\xff\xc0")  # baseline: length (2), precision (1), height, width
    data[sof + 5 : sof + 9] = struct.pack(">HH", height, width)
    return bytes(data)


def tiff_header(width: int, height: int) -> bytes:
    """A little-endian TIFF whose one IFD claims ``width`` × ``height`` grey in one strip
    that the file does not hold."""
    short, long_ = 3, 4
    tags = [
        (256, long_, width),  # ImageWidth
        (257, long_, height),  # ImageLength
        (258, short, 8),  # BitsPerSample
        (259, short, 1),  # Compression: none
        (262, short, 1),  # Photometric: min is black
        (273, long_, 0),  # StripOffsets, filled in below
        (277, short, 1),  # SamplesPerPixel
        (278, long_, height),  # RowsPerStrip
        (279, long_, width * height),  # StripByteCounts
    ]
    data_offset = 8 + 2 + 12 * len(tags) + 4
    ifd = struct.pack("<H", len(tags))
    for tag, kind, value in tags:
        value = data_offset if tag == 273 else value
        packed = struct.pack("<HI", value, 0)[:4] if kind == short else struct.pack("<I", value)
        ifd += struct.pack("<HHI", tag, kind, 1) + packed
    return b"II*\0" + struct.pack("<I", 8) + ifd + struct.pack("<I", 0) + b"\0" * 64


CRAFTED = {"big.png": png_header, "big.jpg": jpeg_header, "big.tif": tiff_header}


def _refuse(*args, **kwargs):
    raise AssertionError("decoded an image that its header should have refused")


@pytest.mark.parametrize("name", sorted(CRAFTED))
def test_a_header_past_the_limit_is_refused_before_decoding(tmp_path, monkeypatch, name):
    path = tmp_path / name
    path.write_bytes(CRAFTED[name](BIG, BIG))
    assert path.stat().st_size < 1000  # nothing like 144 MP of pixels in it
    monkeypatch.setenv(ENV, str(LOWERED))
    # The crafted headers are what the readers see: the claim, read without decoding.
    if name.endswith(".tif"):
        with tifffile.TiffFile(path) as tif:
            assert tif.pages[0].shape == (BIG, BIG)
    else:
        with files.open_pillow(path, files.sniff(path)) as im:
            assert im.size == (BIG, BIG)
    # Any decode fails the test: Pillow's load and tifffile's asarray raise.
    monkeypatch.setattr(ImageFile.ImageFile, "load", _refuse)
    monkeypatch.setattr(tifffile.TiffPage, "asarray", _refuse)
    with pytest.raises(ld.ImageFileError) as e:
        ld.read_image(path)
    assert str(e.value) == (
        f"{path}: 12000 × 12000 = 144,000,000 pixels, past the limit of 100,000,000 pixels "
        "per image (its header says so; nothing was decoded): set LENSDIST_MAX_IMAGE_PIXELS "
        "to a larger number of pixels to read it"
    )
    assert isinstance(e.value, ValueError) and e.value.path == str(path)


def test_the_default_limit_refuses_a_600_mp_claim_and_admits_medium_format(tmp_path, monkeypatch):
    monkeypatch.delenv(ENV, raising=False)
    assert files.max_image_pixels() == files.MAX_IMAGE_PIXELS == 2**29
    # 400 MP multi-shot (Fujifilm GFX100 II pixel shift) is under it; 30000 × 20000 is not.
    files.check_pixels("gfx.tif", 23296, 17472)
    path = tmp_path / "huge.png"
    path.write_bytes(png_header(30000, 20000))
    monkeypatch.setattr(ImageFile.ImageFile, "load", _refuse)
    with pytest.raises(
        ld.ImageFileError, match=r"600,000,000 pixels, past the limit of 536,870,912"
    ):
        ld.read_image(path)


@pytest.mark.parametrize("ext", [".png", ".jpg", ".tif"])
def test_the_limit_is_inclusive(tmp_path, monkeypatch, ext):
    path = tmp_path / f"small{ext}"
    ld.write_image(path, np.full((H, W, 3), 128, np.uint8))
    monkeypatch.setenv(ENV, str(W * H))
    image, _ = ld.read_image(path)
    assert image.shape == (H, W, 3)
    monkeypatch.setenv(ENV, str(W * H - 1))
    with pytest.raises(ld.ImageFileError, match="64 × 48 = 3,072 pixels, past the limit of 3,071"):
        ld.read_image(path)


@pytest.mark.parametrize("value", ["many", "0", "-5", "1e9"])
def test_a_bad_limit_names_the_variable(tmp_path, monkeypatch, value):
    path = tmp_path / "small.png"
    ld.write_image(path, np.zeros((H, W), np.uint8))
    monkeypatch.setenv(ENV, value)
    with pytest.raises(
        ValueError, match=f"LENSDIST_MAX_IMAGE_PIXELS='{value}': expected a positive"
    ):
        ld.read_image(path)


@pytest.mark.parametrize(
    ("ext", "image"),
    [
        (".png", np.full((H, W, 3), 7, np.uint8)),
        (".jpg", np.full((H, W), 200, np.uint8)),
        (".png", np.full((H, W, 3), 4000, np.uint16)),  # the 16-bit colour path (OpenCV)
    ],
)
def test_pillows_own_limit_neither_warns_nor_is_changed(tmp_path, monkeypatch, ext, image):
    # Pillow's limit lowered far under the image: Image.open would raise
    # DecompressionBombError (past twice the limit); lensdist's reader does not run it.
    path = tmp_path / f"img{ext}"
    ld.write_image(path, image)
    monkeypatch.setattr(Image, "MAX_IMAGE_PIXELS", 100)
    with pytest.raises(Image.DecompressionBombError):
        Image.open(path)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a DecompressionBombWarning would fail here
        got, _ = ld.read_image(path)
    assert got.shape == image.shape and got.dtype == image.dtype
    # JPEG of a flat grey is exact too: its one DC level survives quantization.
    assert np.array_equal(got, image)
    assert Image.MAX_IMAGE_PIXELS == 100


def _batch_inputs(folder: Path) -> list[str]:
    folder.mkdir()
    for i in range(2):
        ld.write_image(folder / f"good{i}.png", np.full((H, W, 3), 40 * (i + 1), np.uint8))
    for name, make in CRAFTED.items():
        (folder / name).write_bytes(make(BIG, BIG))
    return sorted(CRAFTED)


def test_a_batch_lists_refused_images_and_goes_on(tmp_path, monkeypatch):
    crafted = _batch_inputs(tmp_path / "in")
    monkeypatch.setenv(ENV, str(LOWERED))
    r = ld.undistort_images(tmp_path / "in", CAM, tmp_path / "out", jobs=2)
    assert sorted(Path(p).name for p in r.written) == ["good0.png", "good1.png"]
    assert sorted(Path(p).name for p, _ in r.failed) == crafted
    for source, why in r.failed:
        assert why.startswith(f"{source}: 12000 × 12000 = 144,000,000 pixels, past the limit")
        assert "LENSDIST_MAX_IMAGE_PIXELS" in why
    assert "written 2, skipped 0, failed 3 of 5" in r.summary()
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == [
        "camera.yml",
        "good0.png",
        "good1.png",
    ]


def test_the_command_lists_refused_images_and_exits_3(tmp_path, monkeypatch, capsys):
    _batch_inputs(tmp_path / "in")
    ld.write(CAM, tmp_path / "cam.yml")
    monkeypatch.setenv(ENV, str(LOWERED))
    args = ["undistort-images", str(tmp_path / "cam.yml"), str(tmp_path / "in")]
    assert main([*args, "-o", str(tmp_path / "out")]) == EXIT_FAILED_IMAGES
    err = capsys.readouterr().err
    failed = [line for line in err.splitlines() if ": failed: " in line]
    assert len(failed) == 3 and all("144,000,000 pixels" in line for line in failed)
    assert "DecompressionBomb" not in err and "Traceback" not in err
    assert "written 2, skipped 0, failed 3 of 5" in err


def test_a_jpeg_too_short_for_its_header_is_refused_under_the_limit(tmp_path, monkeypatch):
    # Under the limit, libjpeg would fill the 144 MP that a scan ended early on a marker
    # leaves out and say nothing: a 600-byte file read as a whole grey frame (7 s, 1 GB).
    monkeypatch.delenv(ENV, raising=False)
    path = tmp_path / "short.jpg"
    path.write_bytes(jpeg_header(BIG, BIG))
    monkeypatch.setattr(ImageFile.ImageFile, "load", _refuse)
    with pytest.raises(ld.ImageFileError) as e:
        ld.read_image(path)
    assert str(e.value) == (
        f"{path}: its header claims 12000 × 12000 pixels, which takes at least 281,250 bytes "
        f"of JPEG data, but the file holds {path.stat().st_size:,}: truncated or damaged"
    )


@pytest.mark.parametrize(
    ("mode", "options", "bits"),
    [
        ("L", {"optimize": True}, 2),
        # 4:2:0: four luma blocks and two chroma blocks at 2 bits per four luma blocks.
        ("RGB", {"optimize": True, "progressive": True}, 3),
    ],
)
def test_the_smallest_real_jpegs_pass_the_length_check(tmp_path, mode, options, bits):
    # A flat frame with optimized Huffman tables is the least a JPEG spends per block:
    # 2 bits (a 1-bit DC code and a 1-bit end of block), twice the bound.
    path = tmp_path / "flat.jpg"
    Image.new(mode, (1600, 1200), 90 if mode == "L" else (90, 90, 90)).save(path, "JPEG", **options)
    blocks = (1600 // 8) * (1200 // 8)
    assert bits * blocks < path.stat().st_size * 8 < 1.1 * bits * blocks  # and the headers
    image, _ = ld.read_image(path)
    assert image.shape[:2] == (1200, 1600) and int(image.min()) == int(image.max()) == 90


def test_image_size_reads_the_header_alone(tmp_path, monkeypatch):
    for name, make in CRAFTED.items():
        (tmp_path / name).write_bytes(make(BIG, 9000))
    for ext in (".png", ".jpg", ".tif"):
        ld.write_image(tmp_path / f"real{ext}", np.zeros((H, W, 3), np.uint8))
    (tmp_path / "cut.png").write_bytes(files.PNG_SIGNATURE + b"\0\0\0\rIHDR")
    monkeypatch.setattr(ImageFile.ImageFile, "load", _refuse)
    monkeypatch.setattr(tifffile.TiffPage, "asarray", _refuse)
    for name in CRAFTED:
        assert files.image_size(tmp_path / name) == (BIG, 9000)
    for ext in (".png", ".jpg", ".tif"):
        assert files.image_size(tmp_path / f"real{ext}") == (W, H)
    with pytest.raises(ld.ImageFileError, match=r"cut\.png: cannot read its header"):
        files.image_size(tmp_path / "cut.png")


def test_a_batch_refuses_an_image_of_another_size_from_its_header(tmp_path, monkeypatch):
    # Under the default limit a 144 MP claim is a legitimate image: given to a 64 × 48
    # camera it is refused on its header's size, before 432 MB are decoded.
    monkeypatch.delenv(ENV, raising=False)
    (tmp_path / "in").mkdir()
    (tmp_path / "in" / "big.png").write_bytes(png_header(BIG, BIG))
    monkeypatch.setattr(files, "read_image", _refuse)
    monkeypatch.setattr(ld.image._task, "read_image", _refuse)  # the batch's task (issue #22)
    r = ld.undistort_images(tmp_path / "in", CAM, tmp_path / "out")
    [(source, why)] = r.failed
    assert why == f"{source}: the image is 12000 × 12000 pixels but the camera is {W} × {H}"
