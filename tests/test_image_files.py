"""Image files: ld.read_image / ld.write_image keep pixels exactly (PNG, TIFF) and carry
EXIF, ICC and XMP through JPEG, PNG and TIFF; errors name the file; writes are atomic."""

from __future__ import annotations

import functools
import os
import re
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
import tifffile
from PIL import Image, ImageCms, JpegImagePlugin

import lensdist as ld
from lensdist.image.files import DEFAULT_JPEG_QUALITY, ImageFileError

H, W = 24, 32
#: JPEG is lossy: a q95 re-encoding of smooth content moves a sample by a few levels.
JPEG_TOL = 12
#: PNG's pHYs holds pixels per metre, so 300 dpi reads back as 299.9994.
DPI_TOL = 1e-3

XMP = (
    b'<?xpacket begin="\xef\xbb\xbf" id="W5M0MpCehiHzreSzNTczkc9d"?>'
    b'<x:xmpmeta xmlns:x="adobe:ns:meta/"><rdf:RDF '
    b'xmlns:rdf="http://www.w3.org/1999/02/22-rdf-syntax-ns#"><rdf:Description rdf:about="" '
    b'xmlns:dc="http://purl.org/dc/elements/1.1/"><dc:creator>lensdist test</dc:creator>'
    b'</rdf:Description></rdf:RDF></x:xmpmeta><?xpacket end="w"?>'
)


@functools.cache
def icc() -> bytes:
    # Once: LittleCMS stamps a new profile with the time, so two makings can differ.
    return ImageCms.ImageCmsProfile(ImageCms.createProfile("sRGB")).tobytes()


def exif_block() -> bytes:
    ex = Image.Exif()
    ex[271] = "Canon"  # Make
    ex[272] = "EOS 5D Mark IV"  # Model
    ex[306] = "2024:05:06 07:08:09"  # DateTime
    ex[274] = 6  # Orientation: rotate 90° CW to view
    sub = ex.get_ifd(0x8769)
    sub[0x9003] = "2024:05:06 07:08:09"  # DateTimeOriginal
    sub[0xA434] = "EF24-70mm f/2.8L II USM"  # LensModel
    gps = ex.get_ifd(0x8825)
    gps[1] = "N"  # GPSLatitudeRef
    return ex.tobytes()


def meta(fmt: str = "png") -> ld.ImageMeta:
    return ld.ImageMeta(fmt, exif=exif_block(), icc_profile=icc(), xmp=XMP, dpi=(300.0, 300.0))


def smooth(shape: tuple[int, ...], dtype: type) -> np.ndarray:
    """A smooth image (JPEG-friendly) spanning most of the type's range."""
    y, x = np.mgrid[0:H, 0:W]
    base = 0.5 + 0.4 * np.sin(x / 5.0) * np.cos(y / 7.0)
    planes = [np.roll(base, 3 * c, axis=1) for c in range(shape[2] if len(shape) == 3 else 1)]
    v = np.stack(planes, -1) if len(shape) == 3 else planes[0]
    if dtype == np.float32:
        return v.astype(np.float32)
    return np.round(v * np.iinfo(dtype).max).astype(dtype)


def noise(shape: tuple[int, ...], dtype: type, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    if dtype == np.float32:
        return (rng.standard_normal(shape) * 100).astype(np.float32)
    return rng.integers(0, np.iinfo(dtype).max, shape, endpoint=True).astype(dtype)


def exif_tags(block: bytes | None) -> tuple[dict, dict, dict]:
    assert block is not None
    ex = Image.Exif()
    ex.load(block)
    ifd0 = {t: ex[t] for t in (271, 272, 274, 306) if t in ex}
    return ifd0, dict(ex.get_ifd(0x8769)), dict(ex.get_ifd(0x8825))


EXPECTED_IFD0 = {271: "Canon", 272: "EOS 5D Mark IV", 274: 6, 306: "2024:05:06 07:08:09"}


@pytest.mark.parametrize(
    ("name", "shape", "dtype"),
    [
        ("a.jpg", (H, W, 3), np.uint8),
        ("a.jpeg", (H, W), np.uint8),
        ("a.png", (H, W, 3), np.uint8),
        ("a16.png", (H, W), np.uint16),
        ("rgb16.png", (H, W, 3), np.uint16),
        ("a.tif", (H, W, 3), np.uint8),
        ("a16.tiff", (H, W, 4), np.uint16),
        ("f.tif", (H, W), np.float32),
    ],
)
def test_metadata_survives_a_round_trip(name, shape, dtype, tmp_path):
    a = smooth(shape, dtype)
    path = tmp_path / name
    ld.write_image(path, a, meta())
    b, m = ld.read_image(path)
    assert b.shape == a.shape and b.dtype == a.dtype
    if name.endswith(("jpg", "jpeg")):
        assert np.abs(b.astype(int) - a.astype(int)).max() <= JPEG_TOL
    else:
        assert np.array_equal(b, a)
    ifd0, sub, gps = exif_tags(m.exif)
    assert ifd0 == EXPECTED_IFD0
    assert sub[0x9003] == "2024:05:06 07:08:09" and sub[0xA434] == "EF24-70mm f/2.8L II USM"
    assert gps[1] == "N"
    assert m.orientation == 6
    assert m.icc_profile == icc()
    assert m.xmp == XMP
    assert m.dpi == pytest.approx((300.0, 300.0), abs=DPI_TOL)
    # A second generation writes the same metadata again.
    again = tmp_path / f"again-{name}"
    ld.write_image(again, b, m)
    _, m2 = ld.read_image(again)
    assert (m2.icc_profile, m2.xmp, exif_tags(m2.exif)) == (m.icc_profile, m.xmp, exif_tags(m.exif))


def test_tiff_exif_is_read_by_other_readers(tmp_path):
    """The Exif and GPS sub-IFDs lensdist appends to a TIFF are where tifffile, Pillow and
    libtiff look for them."""
    path = tmp_path / "a.tif"
    ld.write_image(path, smooth((H, W, 3), np.uint8), meta())
    with tifffile.TiffFile(path) as t:
        tags = t.pages[0].tags
        assert tags["Make"].value == "Canon" and tags["Orientation"].value == 6
        assert tags["ExifTag"].value["DateTimeOriginal"] == "2024:05:06 07:08:09"
        assert tags["GPSTag"].value["GPSLatitudeRef"] == "N"
        assert tags["InterColorProfile"].value == icc() and tags["XMP"].value == XMP
    with Image.open(path) as im:
        im.load()
        assert im.getexif().get_ifd(0x8769)[0xA434] == "EF24-70mm f/2.8L II USM"


def test_orientation_is_kept_not_applied(tmp_path):
    a = noise((H, W, 3), np.uint8)
    ld.write_image(tmp_path / "o.png", a, meta())
    b, m = ld.read_image(tmp_path / "o.png")
    assert b.shape == (H, W, 3) and m.orientation == 6


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16, np.float32])
@pytest.mark.parametrize("channels", [1, 3, 4])
@pytest.mark.parametrize("compression", ["zlib", "none"])
def test_tiff_exact_round_trip(dtype, channels, compression, tmp_path):
    shape = (H, W) if channels == 1 else (H, W, channels)
    a = noise(shape, dtype)
    m = ld.ImageMeta("tiff", compression=compression)
    ld.write_image(tmp_path / "x.tif", a, m)
    b, got = ld.read_image(tmp_path / "x.tif")
    assert b.dtype == a.dtype and np.array_equal(b, a)
    assert got.compression == compression
    # tifffile reads the same samples: nothing lensdist-specific about the file.
    assert np.array_equal(tifffile.imread(tmp_path / "x.tif"), a)


@pytest.mark.parametrize("decoder", ["imagecodecs", "fallback"])
def test_tiff_planar_and_foreign_compressions_read(decoder, tmp_path, request):
    if decoder == "fallback":
        request.getfixturevalue("without_imagecodecs")
    a = noise((H, W, 3), np.uint16)
    tifffile.imwrite(
        tmp_path / "planar.tif", np.moveaxis(a, -1, 0), planarconfig="separate", photometric="rgb"
    )
    assert np.array_equal(ld.read_image(tmp_path / "planar.tif")[0], a)
    # OpenCV writes LZW, which tifffile decodes only with imagecodecs; without it the
    # fallbacks read it exactly (Pillow for 8 bits, OpenCV for 16-bit colour, which Pillow
    # would truncate).
    for arr in (noise((H, W, 3), np.uint8), a, noise((H, W), np.uint16)):
        bgr = arr[..., ::-1] if arr.ndim == 3 else arr
        cv2.imwrite(str(tmp_path / "lzw.tif"), np.ascontiguousarray(bgr))
        b, m = ld.read_image(tmp_path / "lzw.tif")
        assert b.dtype == arr.dtype and np.array_equal(b, arr)
        assert m.compression == "lzw"
        # Written back Deflate: lzw is not one tifffile encodes without imagecodecs.
        ld.write_image(tmp_path / "back.tif", b, m)
        assert ld.read_image(tmp_path / "back.tif")[1].compression == "zlib"


@pytest.mark.parametrize(
    ("shape", "dtype"),
    [
        ((H, W), np.uint8),
        ((H, W, 2), np.uint8),
        ((H, W, 4), np.uint8),
        ((H, W), np.uint16),
        ((H, W, 2), np.uint16),
        ((H, W, 3), np.uint16),
        ((H, W, 4), np.uint16),
    ],
)
def test_png_exact_round_trip(shape, dtype, tmp_path):
    a = noise(shape, dtype)
    ld.write_image(tmp_path / "x.png", a)
    b, _ = ld.read_image(tmp_path / "x.png")
    assert b.dtype == a.dtype and np.array_equal(b, a)
    if dtype == np.uint16 and len(shape) == 3 and shape[2] >= 3:
        # lensdist's 16-bit colour encoder writes a PNG OpenCV reads as the same samples.
        c = cv2.imread(str(tmp_path / "x.png"), cv2.IMREAD_UNCHANGED)
        assert np.array_equal(c[..., [2, 1, 0, 3][: shape[2]]], a)


def test_palette_png_reads_as_its_colours(tmp_path):
    im = Image.fromarray(noise((H, W, 3), np.uint8)).quantize(16)
    im.save(tmp_path / "p.png")
    a, _ = ld.read_image(tmp_path / "p.png")
    assert a.shape == (H, W, 3) and np.array_equal(a, np.asarray(im.convert("RGB")))


def test_jpeg_quality_keeps_the_input_tables(tmp_path):
    src = tmp_path / "in.jpg"
    Image.fromarray(smooth((H, W, 3), np.uint8)).save(src, quality=70, subsampling=1)
    a, m = ld.read_image(src)
    assert m.jpeg is not None and m.jpeg.subsampling == 1
    ld.write_image(tmp_path / "kept.jpg", a, m)  # quality None: keep
    ld.write_image(tmp_path / "q95.jpg", a, ld.ImageMeta("png"))
    ld.write_image(tmp_path / "q50.jpg", a, m, quality=50)
    with Image.open(src) as i0, Image.open(tmp_path / "kept.jpg") as i1:
        assert i1.quantization == i0.quantization
        assert JpegImagePlugin.get_sampling(i1) == 1
    with Image.open(tmp_path / "q95.jpg") as i2:
        ref = tmp_path / "ref95.jpg"
        Image.fromarray(a).save(ref, quality=DEFAULT_JPEG_QUALITY)
        with Image.open(ref) as i3:
            assert i2.quantization == i3.quantization
    with Image.open(tmp_path / "q50.jpg") as i4:
        assert i4.quantization != i0.quantization
    with pytest.raises(ImageFileError, match="keep"):
        ld.write_image(tmp_path / "k.jpg", a, ld.ImageMeta("png"), quality="keep")


def test_cross_format_metadata(tmp_path):
    """A JPEG's EXIF into a TIFF and back into a PNG keeps the tags."""
    ld.write_image(tmp_path / "a.jpg", smooth((H, W, 3), np.uint8), meta("jpeg"))
    a, m = ld.read_image(tmp_path / "a.jpg")
    ld.write_image(tmp_path / "b.tif", a, m)
    b, m2 = ld.read_image(tmp_path / "b.tif")
    ld.write_image(tmp_path / "c.png", b, m2)
    _, m3 = ld.read_image(tmp_path / "c.png")
    assert exif_tags(m3.exif) == exif_tags(m.exif) and m3.icc_profile == icc()
    assert m3.xmp == XMP


def test_read_errors_name_the_file(tmp_path):
    good = tmp_path / "good.jpg"
    ld.write_image(good, smooth((H, W, 3), np.uint8))
    cut = tmp_path / "cut.jpg"
    cut.write_bytes(good.read_bytes()[: len(good.read_bytes()) // 2])
    (tmp_path / "text.png").write_text("not an image")
    (tmp_path / "empty.tif").write_bytes(b"")
    cases = [
        (cut, "cannot decode"),
        (tmp_path / "text.png", "not a JPEG, PNG or TIFF"),
        (tmp_path / "empty.tif", "empty"),
        (tmp_path / "missing.png", "No such file"),
        (tmp_path, "directory"),
    ]
    for path, match in cases:
        with pytest.raises(ImageFileError, match=match) as e:
            ld.read_image(path)
        assert str(path) in str(e.value) and "\n" not in str(e.value)


def test_write_errors_name_the_file_and_leave_the_old_one(tmp_path):
    target = tmp_path / "keep.png"
    ld.write_image(target, noise((H, W), np.uint8))
    before = target.read_bytes()
    cases = [
        (target, noise((H, W), np.float32), "float32"),
        (tmp_path / "a.jpg", noise((H, W, 4), np.uint8), "JPEG holds"),
        (tmp_path / "a.jpg", noise((H, W), np.uint16), "JPEG holds"),
        (tmp_path / "a.bmp", noise((H, W), np.uint8), "format"),
        (target, noise((H, W, 5), np.uint8), "expected an"),
        (target, noise((H, W), np.int16), "int16"),
    ]
    for path, a, match in cases:
        with pytest.raises(ImageFileError, match=match) as e:
            ld.write_image(path, a)
        assert str(path) in str(e.value)
    assert target.read_bytes() == before
    assert sorted(os.listdir(tmp_path)) == ["keep.png"]  # no temporary file left behind


def test_write_is_atomic_on_an_encoder_failure(tmp_path, monkeypatch):
    target = tmp_path / "x.tif"
    ld.write_image(target, noise((H, W), np.uint8))
    before = target.read_bytes()

    def boom(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(tifffile.TiffWriter, "write", boom)
    with pytest.raises(OSError, match="No space left") as e:
        ld.write_image(target, noise((H, W), np.uint8, seed=1))
    assert str(target) in str(e.value)
    assert target.read_bytes() == before and sorted(os.listdir(tmp_path)) == ["x.tif"]


def test_sixteen_bit_colour_png_without_opencv_is_refused(tmp_path, monkeypatch):
    import lensdist.image.files as files

    a = noise((H, W, 3), np.uint16)
    ld.write_image(tmp_path / "x.png", a)
    monkeypatch.setattr(files, "_cv2", lambda: None)
    with pytest.raises(ImageFileError, match="16-bit colour PNG") as e:
        ld.read_image(tmp_path / "x.png")
    assert str(tmp_path / "x.png") in str(e.value)


def test_paths_are_str_or_pathlike(tmp_path):
    a = noise((H, W, 3), np.uint8)
    ld.write_image(str(tmp_path / "s.png"), a)
    assert np.array_equal(ld.read_image(Path(tmp_path / "s.png"))[0], a)


# --- TIFF: the stored pixels, whatever the compression, orientation and decoder --------

#: TIFF compressions tifffile writes (with imagecodecs); "jpeg" is lossy.
TIFF_WRITE_COMPRESSIONS = [None, "lzw", "adobe_deflate", "packbits", "jpeg", "lzma"]
ORIENTATIONS = range(1, 9)


def gradient(shape: tuple[int, ...] = (H, W, 3)) -> np.ndarray:
    """Smooth (JPEG keeps it within JPEG_TOL) and asymmetric along both axes: any flip or
    turn moves a sample by far more than JPEG_TOL (from 6 to 217 levels), and a turn by
    90° changes the shape."""
    y, x = np.mgrid[0 : shape[0], 0 : shape[1]]
    planes = [x * 7, y * 9, 255 - x * 5 - y * 2, 40 + x * 3 + y * 4][: shape[2]]
    return np.stack(planes, -1).astype(np.uint8)


def oriented_tiff(path, a, orientation, compression, **kw):
    tifffile.imwrite(
        path,
        a,
        photometric=kw.pop("photometric", "rgb"),
        compression=compression,
        extratags=[(274, 3, 1, orientation, True)],  # Orientation
        **kw,
    )


@pytest.fixture
def without_imagecodecs(monkeypatch):
    """tifffile as it is where imagecodecs is not installed: its own pure-Python codecs
    (zlib, LZMA, PackBits, the predictors) and nothing else; LZW and JPEG then raise
    "requires the 'imagecodecs' package", as tifffile does without it."""
    import tifffile._imagecodecs as pure
    import tifffile.tifffile as tt

    monkeypatch.setattr(tt, "imagecodecs", pure)
    for codecs in (tifffile.TIFF.DECOMPRESSORS, tifffile.TIFF.UNPREDICTORS):
        monkeypatch.setattr(codecs, "_codecs", {1: tt.identityfunc})


def assert_stored(path, a, orientation, compression):
    b, m = ld.read_image(path)
    assert b.shape == a.shape and b.dtype == a.dtype
    if compression == "jpeg":
        assert np.abs(b.astype(int) - a.astype(int)).max() <= JPEG_TOL
    else:
        assert np.array_equal(b, a)
    assert m.orientation == orientation  # kept as a tag, for viewers
    return b, m


@pytest.mark.parametrize("decoder", ["imagecodecs", "fallback"])
@pytest.mark.parametrize("compression", TIFF_WRITE_COMPRESSIONS)
@pytest.mark.parametrize("orientation", ORIENTATIONS)
def test_tiff_reads_the_stored_pixels_at_every_orientation(
    orientation, compression, decoder, tmp_path, request
):
    """Pillow's TIFF reader (the fallback for LZW and JPEG without imagecodecs) applies
    the Orientation tag on load; lensdist undoes it: the pixels are the stored ones with
    every decoder, the tag is kept, and a viewer that applies it shows the output as it
    showed the input (it turns once, not twice)."""
    if decoder == "fallback":
        request.getfixturevalue("without_imagecodecs")
    a = gradient()
    src = tmp_path / "in.tif"
    oriented_tiff(src, a, orientation, compression)
    b, m = assert_stored(src, a, orientation, compression)
    out = tmp_path / "out.tif"
    ld.write_image(out, b, m)
    with Image.open(src) as i0, Image.open(out) as i1:  # Pillow shows them oriented
        i0.load()
        i1.load()
        shown_in, shown_out = np.asarray(i0), np.asarray(i1)
    assert shown_in.shape == shown_out.shape
    assert np.abs(shown_in.astype(int) - shown_out.astype(int)).max() <= JPEG_TOL


@pytest.mark.parametrize("orientation", ORIENTATIONS)
def test_tiff_fallback_uses_opencv_only_where_it_keeps_the_stored_pixels(
    orientation, tmp_path, without_imagecodecs
):
    """16-bit colour LZW: Pillow truncates it, OpenCV reads it — but OpenCV 5.1 turns
    Orientation 2-4 and fails on 5-8, so those are refused naming imagecodecs."""
    a = gradient().astype(np.uint16) * 257
    src = tmp_path / "in16.tif"
    oriented_tiff(src, a, orientation, "lzw")
    if orientation == 1:
        assert_stored(src, a, orientation, "lzw")
        return
    with pytest.raises(ImageFileError, match=f"Orientation {orientation}.*imagecodecs") as e:
        ld.read_image(src)
    assert str(src) in str(e.value)


#: The TIFF compressions Pillow (libtiff) writes.
PILLOW_TIFF_COMPRESSIONS = ["raw", "tiff_lzw", "tiff_adobe_deflate", "packbits", "jpeg"]


@pytest.mark.parametrize("decoder", ["imagecodecs", "fallback"])
@pytest.mark.parametrize("compression", PILLOW_TIFF_COMPRESSIONS)
@pytest.mark.parametrize("orientation", ORIENTATIONS)
def test_pillow_written_tiff_reads_stored(orientation, compression, decoder, tmp_path, request):
    """Files as another tool writes them: Pillow's own TIFFs with an Orientation tag."""
    if decoder == "fallback":
        request.getfixturevalue("without_imagecodecs")
    a = gradient()
    ex = Image.Exif()
    ex[274] = orientation
    Image.fromarray(a).save(tmp_path / "p.tif", compression=compression, exif=ex)
    assert_stored(tmp_path / "p.tif", a, orientation, "jpeg" if compression == "jpeg" else None)


# --- CMYK --------------------------------------------------------------------------------

#: OpenCV converts CMYK to BGR as (255 − C)(255 − K)/255 with a shift by 8 bits for the
#: division: up to 2 levels below the exact product, on top of JPEG_TOL.
CMYK_TO_RGB_TOL = JPEG_TOL + 2


def cmyk_jpeg(path, a, **kw):
    h, w = a.shape[:2]
    Image.frombuffer("CMYK", (w, h), np.ascontiguousarray(a), "raw", "CMYK", 0, 1).save(
        path, quality=95, **kw
    )


def test_cmyk_jpeg_reads_as_inks_and_writes_back_as_cmyk(tmp_path):
    a = gradient((H, W, 4))
    src = tmp_path / "cmyk.jpg"
    cmyk_jpeg(src, a, icc_profile=b"not-a-real-cmyk-profile")
    b, m = ld.read_image(src)
    assert m.cmyk and b.shape == (H, W, 4) and b.dtype == np.uint8
    assert np.abs(b.astype(int) - a).max() <= JPEG_TOL
    assert m.icc_profile == b"not-a-real-cmyk-profile"
    out = tmp_path / "out.jpg"
    ld.write_image(out, b, m)
    with Image.open(out) as im:
        assert im.mode == "CMYK" and im.info["adobe"]  # Adobe's APP14, as Photoshop writes
        assert np.abs(np.asarray(im).astype(int) - a).max() <= JPEG_TOL
    # Another decoder (OpenCV's libjpeg) sees the same colours: the inks are not inverted.
    bgr = cv2.imread(str(out)).astype(int)
    c = a.astype(int)
    rgb = (255 - c[..., :3]) * (255 - c[..., 3:]) / 255
    assert np.abs(bgr[..., ::-1] - rgb).max() <= CMYK_TO_RGB_TOL
    # TIFF holds CMYK too (photometric SEPARATED), exactly; PNG has no such colour type.
    ld.write_image(tmp_path / "out.tif", b, m)
    with tifffile.TiffFile(tmp_path / "out.tif") as t:
        assert t.pages[0].photometric.name == "SEPARATED"
    c2, m2 = ld.read_image(tmp_path / "out.tif")
    assert np.array_equal(c2, b) and m2.cmyk
    with pytest.raises(ImageFileError, match="PNG holds no CMYK"):
        ld.write_image(tmp_path / "out.png", b, m)
    with pytest.raises(ImageFileError, match=r"CMYK \(4 channels\), the image has 3"):
        ld.write_image(tmp_path / "x.jpg", b[..., :3], m)
    assert not (tmp_path / "out.png").exists() and not (tmp_path / "x.jpg").exists()


def test_cmyk_tiff_lzw_reads_without_imagecodecs(tmp_path, without_imagecodecs):
    a = gradient((H, W, 4))
    oriented_tiff(tmp_path / "c.tif", a, 3, "lzw", photometric="separated")
    _, m = assert_stored(tmp_path / "c.tif", a, 3, "lzw")
    assert m.cmyk


def test_cmyk_jpeg_is_undistorted_per_channel(tmp_path):
    """A batch undistorts a CMYK JPEG into a CMYK JPEG: each ink channel resampled as a
    grey image of its own would be."""
    cam = ld.Camera((W, H), 30.0, 30.0, 15.5, 11.5, model=ld.Brown(k=[-0.2]))
    a = gradient((H, W, 4))
    (tmp_path / "in").mkdir()
    cmyk_jpeg(tmp_path / "in" / "c.jpg", a)
    r = ld.undistort_images(tmp_path / "in", cam, tmp_path / "out")
    assert r.ok and len(r.written) == 1
    img, _ = ld.read_image(tmp_path / "in" / "c.jpg")
    ideal = ld.undistort_image(img, cam)
    per_channel = np.stack([ld.undistort_image(img[..., c], cam) for c in range(4)], -1)
    assert np.array_equal(ideal, per_channel)
    got, m = ld.read_image(tmp_path / "out" / "c.jpg")
    assert m.cmyk and got.shape == (H, W, 4)
    assert np.abs(got.astype(int) - ideal.astype(int)).max() <= JPEG_TOL


# --- a killed write's temporary file -----------------------------------------------------

#: A writer that dies (SIGKILL) inside ``atomic_path``, as a killed batch does in the
#: middle of encoding: it leaves its temporary file.
KILLED_WRITER = """
import os, signal, sys
from lensdist._atomic import atomic_path
with atomic_path(sys.argv[1]) as tmp:
    with open(tmp, "wb") as f:
        f.write(b"half an image")
    os.kill(os.getpid(), signal.SIGKILL)
"""
#: A writer that stops inside ``atomic_path`` until told to go on (a live, slow write).
SLOW_WRITER = """
import sys
from lensdist._atomic import atomic_path
with atomic_path(sys.argv[1]) as tmp:
    with open(tmp, "wb") as f:
        f.write(b"the slow writer's")
    print(tmp, flush=True)
    sys.stdin.readline()
"""
ENV = dict(os.environ, PYTHONPATH=str(Path(ld.__file__).resolve().parent.parent))


def temporaries(folder: Path, name: str) -> list[str]:
    pat = re.compile(rf"\.{re.escape(name)}\.[a-z0-9_]{{8}}\.tmp{re.escape(Path(name).suffix)}")
    return sorted(n for n in os.listdir(folder) if pat.fullmatch(n))


def kill_a_writer(target: Path) -> str:
    r = subprocess.run([sys.executable, "-c", KILLED_WRITER, str(target)], env=ENV)
    assert r.returncode == -9
    (left,) = temporaries(target.parent, target.name)
    return left


def test_the_next_write_removes_a_killed_writes_temporary_file_and_nothing_else(tmp_path):
    target = tmp_path / "a.jpg"
    left = kill_a_writer(target)
    assert not target.exists()
    # Names that are not a temporary file of a.jpg, or not a file: all kept.
    decoys = [
        ".b.jpg.abcdefgh.tmp.jpg",  # another output's
        ".a.jpg.abc.tmp.jpg",  # not mkstemp's eight characters
        ".a.jpg.ABCDEFGH.tmp.jpg",  # not mkstemp's alphabet
        ".a.jpg.abcdefgh.tmp.png",  # another suffix
        "a.jpg.abcdefgh.tmp.jpg",  # not hidden
        ".a.jpg.abcdefgh.tmp.jpg.bak",
    ]
    for d in decoys:
        (tmp_path / d).write_bytes(b"someone's")
    (tmp_path / ".a.jpg.linklink.tmp.jpg").symlink_to(tmp_path / decoys[0])
    (tmp_path / ".a.jpg.folderxx.tmp.jpg").mkdir()
    ld.write_image(target, smooth((H, W, 3), np.uint8))
    assert not (tmp_path / left).exists()
    assert sorted(os.listdir(tmp_path)) == sorted(
        [*decoys, ".a.jpg.linklink.tmp.jpg", ".a.jpg.folderxx.tmp.jpg", "a.jpg"]
    )
    assert all((tmp_path / d).read_bytes() == b"someone's" for d in decoys)


def test_a_rerun_batch_removes_what_a_killed_batch_left(tmp_path):
    cam = ld.Camera((W, H), 30.0, 30.0, 15.5, 11.5, model=ld.Brown(k=[-0.2]))
    (tmp_path / "in").mkdir()
    (tmp_path / "out").mkdir()
    for name in ("0.png", "1.png"):
        ld.write_image(tmp_path / "in" / name, smooth((H, W, 3), np.uint8))
    left = kill_a_writer(tmp_path / "out" / "1.png")
    r = ld.undistort_images(tmp_path / "in", cam, tmp_path / "out")
    assert r.ok and len(r.written) == 2
    assert not (tmp_path / "out" / left).exists()
    assert sorted(os.listdir(tmp_path / "out")) == ["0.png", "1.png", "camera.yml"]


def test_a_live_writers_temporary_file_is_left_alone(tmp_path):
    """Two processes writing one target: the second does not remove the first's
    temporary file (it holds its lock), and both renames succeed."""
    target = tmp_path / "a.png"
    slow = subprocess.Popen(
        [sys.executable, "-c", SLOW_WRITER, str(target)],
        env=ENV,
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert slow.stdout is not None and slow.stdin is not None
        theirs = Path(slow.stdout.readline().strip())
        ld.write_image(target, smooth((H, W), np.uint8))
        assert theirs.read_bytes() == b"the slow writer's"
        slow.stdin.write("go on\n")
        slow.stdin.flush()
        assert slow.wait(timeout=60) == 0
    finally:
        slow.kill()
    assert target.read_bytes() == b"the slow writer's" and os.listdir(tmp_path) == ["a.png"]


def test_reading_holds_the_pixels_once_beside_pillow(tmp_path):
    """``np.array(pillow_image)`` goes through a whole ``bytes`` copy: read_image copies a
    band of rows at a time instead, so the NumPy-side peak is the array and a band or two
    (tracemalloc sees NumPy's and Python's allocations, not Pillow's own)."""
    import tracemalloc

    from lensdist.image.files import BAND_BYTES

    a = np.random.default_rng(0).integers(0, 256, (1500, 2000, 3), dtype=np.uint8)
    ld.write_image(tmp_path / "big.jpg", a)
    ld.write_image(tmp_path / "big.png", a)
    for name in ("big.jpg", "big.png"):
        tracemalloc.start()
        try:
            b, _ = ld.read_image(tmp_path / name)
            _, peak = tracemalloc.get_traced_memory()
        finally:
            tracemalloc.stop()
        assert b.shape == a.shape
        # The array, plus one band twice (Pillow's tobytes joins its chunks) and slack for
        # the bookkeeping; np.array(image) would add a whole second copy (2.0x).
        assert peak <= b.nbytes + 3 * BAND_BYTES, (name, peak / b.nbytes)


def test_writes_go_on_where_the_file_system_has_no_flock(tmp_path, monkeypatch):
    """Some network and FUSE file systems refuse flock: writing still works (unguarded),
    and no temporary file is removed, since a live writer cannot be told from a dead one."""
    from lensdist import _atomic

    left = kill_a_writer(tmp_path / "a.png")

    def no_locks(fd, op):
        raise OSError(38, "Function not implemented")

    monkeypatch.setattr(_atomic.fcntl, "flock", no_locks)
    a = smooth((H, W), np.uint8)
    ld.write_image(tmp_path / "a.png", a)
    assert np.array_equal(ld.read_image(tmp_path / "a.png")[0], a)
    assert sorted(os.listdir(tmp_path)) == sorted([left, "a.png"])
