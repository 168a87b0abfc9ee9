"""Photos and masks of a capture folder as users bring them: 16-bit, palette, CMYK, EXIF-rotated,
grey; and oversized, truncated, empty and non-image files, each one line naming the file."""

import json
import struct
import zlib

import cv2
import numpy as np
import pytest
from PIL import Image

from lashgen.capture.format import Capture
from lashgen.cli import main
from lashgen.errors import LashgenError
from lashgen.image import srgb_encode


def huge_png():
    """A valid PNG header claiming 40000x40000, with a tiny body: its size alone refuses it."""
    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", 40000, 40000, 8, 2, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(b"\x00" * 100)) + chunk(b"IEND", b""))


HOSTILE = {"huge.png": (huge_png, "more than the 150 MP"), "empty.png": (lambda: b"", "empty file"),
           "notes.png": (lambda: b"these are notes, not a photo", "not an image file"),
           "cut.png": (None, "damaged or truncated")}


@pytest.fixture
def user_capture(capture_output, copy_of):
    """A copy of a real capture whose first view has only its sRGB photo (no linear EXR), as a
    user's own capture: (folder, view name, the photo as uint8 RGB)."""
    folder = copy_of(capture_output)
    meta = json.loads((folder / "capture.json").read_text())
    view = meta["views"][0]
    (folder / view.pop("image_linear")).unlink()
    (folder / "capture.json").write_text(json.dumps(meta))
    rgb = cv2.imread(str(folder / view["image"]), cv2.IMREAD_UNCHANGED)[..., ::-1]
    rgb8 = (rgb // 257).astype(np.uint8) if rgb.dtype == np.uint16 else rgb
    return folder, view["name"], rgb8


def point_image_at(folder, name, file_name):
    meta = json.loads((folder / "capture.json").read_text())
    next(v for v in meta["views"] if v["name"] == name)["image"] = file_name
    (folder / "capture.json").write_text(json.dumps(meta))


def load(folder, name):
    cap = Capture.read(folder)
    return cap.load_view(cap.view(name)).image


def test_photos_of_every_depth_and_kind_load_as_the_same_view(user_capture):
    folder, name, rgb = user_capture
    truth = load(folder, name)
    variants = {}
    cv2.imwrite(str(folder / "p16.png"), rgb[..., ::-1].astype(np.uint16) * 257)
    variants["p16.png"] = 0.0
    Image.fromarray(rgb).convert("P", palette=Image.ADAPTIVE).save(folder / "pal.png")
    variants["pal.png"] = 0.03
    Image.fromarray(rgb).convert("CMYK").save(folder / "cmyk.jpg", quality=95)
    variants["cmyk.jpg"] = 0.03
    exif = Image.Exif()
    exif[0x0112] = 6  # a camera held sideways: the stored pixels are turned, the tag turns them back
    Image.fromarray(np.rot90(rgb, 1).copy()).save(folder / "sideways.png", exif=exif)
    variants["sideways.png"] = 0.0
    for file_name, tolerance in variants.items():
        point_image_at(folder, name, file_name)
        got = load(folder, name)
        assert got.shape == truth.shape, file_name
        assert np.abs(srgb_encode(got) - srgb_encode(truth)).mean() <= tolerance + 1e-6, file_name


def test_a_sixteen_bit_photo_keeps_its_sixteen_bits(user_capture):
    folder, name, rgb = user_capture
    deep = rgb[..., ::-1].astype(np.uint16) * 257 + 100  # values no 8-bit photo can hold
    cv2.imwrite(str(folder / "deep.png"), deep)
    point_image_at(folder, name, "deep.png")
    got = srgb_encode(load(folder, name))
    np.testing.assert_allclose(got, deep[..., ::-1] / 65535.0, atol=2e-5)


@pytest.mark.parametrize("file_name", sorted(HOSTILE))
def test_a_hostile_photo_is_one_line_naming_it(user_capture, file_name):
    folder, name, rgb = user_capture
    make, what = HOSTILE[file_name]
    good = (folder / json.loads((folder / "capture.json").read_text())["views"][0]["image"]).read_bytes()
    (folder / file_name).write_bytes(good[:len(good) // 3] if make is None else make())
    point_image_at(folder, name, file_name)
    with pytest.raises(LashgenError, match=what) as e:
        load(folder, name)
    assert "\n" not in str(e.value) and file_name in str(e.value)


def test_a_damaged_linear_photo_is_one_line(capture_output, copy_of):
    folder = copy_of(capture_output)
    view = json.loads((folder / "capture.json").read_text())["views"][1]
    exr = folder / view["image_linear"]
    exr.write_bytes(exr.read_bytes()[:200])
    with pytest.raises(LashgenError, match="cannot read EXR") as e:
        load(folder, view["name"])
    assert "\n" not in str(e.value) and exr.name in str(e.value)


@pytest.mark.parametrize("file_name", sorted(HOSTILE))
def test_reconstruct_with_a_hostile_mask_says_so_in_one_line_and_writes_nothing(capture_output, tmp_path, capsys,
                                                                                file_name):
    views = Capture.read(capture_output).views
    masks = tmp_path / "masks"
    masks.mkdir()
    for v in views:
        cv2.imwrite(str(masks / f"{v.name}.png"), np.zeros((v.camera.height, v.camera.width), np.uint8))
    bad = masks / f"{views[1].name}.png"
    make, what = HOSTILE[file_name]
    bad.write_bytes(bad.read_bytes()[:40] if make is None else make())
    out = tmp_path / "strands.json"
    assert main(["reconstruct", str(capture_output), "--masks", str(masks), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and bad.name in err[0] and "mask" in err[0], err
    assert not out.exists()


def test_masks_of_every_kind_are_read_at_their_depth(capture_output, tmp_path):
    from lashgen.reconstruct.maps import read_mask_png

    cam = Capture.read(capture_output).views[0].camera
    ramp = np.tile(np.linspace(0, 1, cam.width), (cam.height, 1))
    cv2.imwrite(str(tmp_path / "m16.png"), np.round(ramp * 65535).astype(np.uint16))
    cv2.imwrite(str(tmp_path / "m8.png"), np.round(ramp * 255).astype(np.uint8))
    Image.fromarray(np.repeat(np.round(ramp * 255).astype(np.uint8)[..., None], 3, 2)).convert(
        "P", palette=Image.ADAPTIVE).save(tmp_path / "mpal.png")
    np.testing.assert_allclose(read_mask_png(tmp_path / "m16.png", cam), ramp, atol=1e-5)
    np.testing.assert_allclose(read_mask_png(tmp_path / "m8.png", cam), ramp, atol=1 / 255)
    np.testing.assert_allclose(read_mask_png(tmp_path / "mpal.png", cam), ramp, atol=3 / 255)
