"""The capture format (lashgen/capture/format.py): Capture / View write and read back,
cameras from Mitsuba or OpenCV rows alone, photos loaded as linear RGB, and bad rows as
one-line errors naming the field. No renderer: the photos here are written directly."""

import json

import numpy as np
import pytest

from lashgen.camera import Camera, look_at
from lashgen.capture import CAPTURE_VERSION, Capture, View, strands_in_views
from lashgen.errors import LashgenError
from lashgen.image import srgb_decode, srgb_encode, write_exr, write_png

W, H = 40, 30
TARGET = np.array([0.0, 1.5, 11.0])


def cameras():
    return [Camera(W, H, 14.0, look_at([x, 8.0, 160.0], TARGET, [0, 1, 0]), 1.2, 150.0, name)
            for x, name in ((-30.0, "left"), (0.0, "front"), (30.0, "right"))]


def photo(i):
    """A linear RGB photo with a different ramp per view, values in (0, 1)."""
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float32)
    return np.stack([0.1 + 0.8 * xx / W, 0.1 + 0.8 * yy / H, np.full((H, W), 0.2 + 0.2 * i, np.float32)], -1)


@pytest.fixture
def capture(tmp_path):
    """Three views: EXR + PNG photos, a second shot of the first, a truth matte on the last."""
    (tmp_path / "views").mkdir()
    views = []
    for i, cam in enumerate(cameras()):
        write_exr(tmp_path / "views" / f"{cam.name}.exr", {"RGB": photo(i)})
        write_png(tmp_path / "views" / f"{cam.name}.png", np.round(srgb_encode(photo(i)) * 255).astype(np.uint8))
        views.append(View(cam.name, cam, image_file=f"views/{cam.name}.png", linear_file=f"views/{cam.name}.exr"))
    write_exr(tmp_path / "views" / "left.repeat.exr", {"RGB": photo(0) + 0.01})
    views[0].repeat_file = "views/left.repeat.exr"
    matte = np.zeros((H, W), np.uint16)
    matte[10:20, 5:25] = 65535
    matte[10:20, 25] = 32768
    write_png(tmp_path / "views" / "right.matte.png", matte)
    views[2].truth_matte_file = "views/right.matte.png"
    cap = Capture(root=tmp_path, views=views, eye_mesh="eye.obj", lights=[{"type": "environment", "top": 1.0,
                                                                          "bottom": 0.5}],
                  light_target=TARGET.tolist(), exposure_scale=2.5, lash_model="diffuse",
                  look={"skin_tone": [0.4, 0.3, 0.2], "lash_azimuthal_roughness": 0.3}, rig="test", seed=7, spp=4,
                  lashes=12)
    cap.write()
    return cap


def rewrite(cap, edit):
    d = json.loads(cap.file.read_text())
    edit(d)
    cap.file.write_text(json.dumps(d))
    return cap.root


def test_written_capture_reads_back_the_same(capture):
    back = Capture.read(capture.root)
    assert back.to_dict() == json.loads(capture.file.read_text()) == capture.to_dict()
    assert back.version == CAPTURE_VERSION and [v.name for v in back.views] == ["left", "front", "right"]
    assert back.exposure_scale == 2.5 and back.lash_model == "diffuse" and back.look == capture.look
    pts = np.random.default_rng(0).normal(0, 4, (50, 3)) + TARGET
    for a, b in zip(capture.views, back.views):
        assert (b.image_file, b.linear_file, b.repeat_file) == (a.image_file, a.linear_file, a.repeat_file)
        assert np.allclose(b.camera.project(pts)[0], a.camera.project(pts)[0], atol=1e-9)
        assert (b.camera.aperture_radius, b.camera.focus_distance) == (1.2, 150.0)
    # the row holds both conventions, and they agree
    row = capture.views[1].to_row()
    cam = capture.views[1].camera
    assert np.allclose(row["K"], cam.intrinsics()) and np.allclose(row["world_to_camera"], cam.world_to_camera())


def test_opencv_rows_alone_rebuild_the_camera_exactly(capture):
    root = rewrite(capture, lambda d: [(v.pop("to_world"), v.pop("fov")) for v in d["views"]])
    back = Capture.read(root)
    pts = np.random.default_rng(1).normal(0, 6, (80, 3)) + TARGET
    for a, b in zip(capture.views, back.views):
        assert b.camera.fov == pytest.approx(a.camera.fov, rel=1e-12)
        assert np.allclose(b.camera.to_world, a.camera.to_world, atol=1e-9)
        uv_a, z_a = a.camera.project(pts)
        uv_b, z_b = b.camera.project(pts)
        assert np.allclose(uv_a, uv_b, atol=1e-8) and np.allclose(z_a, z_b, atol=1e-9)


def test_photos_load_as_linear_rgb(capture):
    views = Capture.read(capture.root).load_views()
    for i, v in enumerate(views):
        assert v.image.dtype == np.float32 and np.array_equal(v.image, photo(i))  # EXR preferred, exact
        assert v.path.endswith(f"{v.name}.exr")
    assert np.allclose(views[0].repeat, photo(0) + 0.01) and views[1].repeat is None
    assert Capture.read(capture.root).load_views(["left"], repeats=False)[0].repeat is None
    # without the EXR the sRGB PNG is decoded: within 8-bit quantisation of the photo
    (capture.root / "views" / "front.exr").unlink()
    front = Capture.read(capture.root).load_views(["front"])[0]
    step = srgb_decode(np.clip(srgb_encode(photo(1)) + 0.5 / 255, 0, 1)) - photo(1)
    assert (np.abs(front.image - photo(1)) <= step + 1e-6).all() and front.path.endswith("front.png")


def test_truth_matte_is_a_fraction_and_absent_without_a_file(capture):
    cap = Capture.read(capture.root)
    a = cap.truth_matte(cap.view("right"))
    assert a.shape == (H, W) and a[12, 10] == 1.0 and a[0, 0] == 0.0
    assert a[12, 25] == pytest.approx(0.5, abs=1e-4)
    assert cap.truth_matte(cap.view("front")) is None
    assert cap.truth_path is None  # no truth.json in this capture


def test_select_keeps_capture_order_and_rejects_unknown_names(capture):
    cap = Capture.read(capture.root)
    assert [v.name for v in cap.select(["right", "left"])] == ["left", "right"]
    with pytest.raises(LashgenError, match=r"capture.json: no view named 'top'"):
        cap.select(["front", "top"])
    with pytest.raises(LashgenError, match=r"no view named 'top' \(has left, front, right\)"):
        cap.view("top")


def test_resized_view_keeps_the_projection_scaled():
    cam = cameras()[1]
    v = View("front", cam, image=photo(0))
    small = v.resized(20, 15)
    pts = np.random.default_rng(2).normal(0, 3, (20, 3)) + TARGET
    assert np.allclose(small.camera.project(pts)[0], cam.project(pts)[0] / 2, atol=1e-9)
    assert small.image.shape == (15, 20, 3)
    assert np.allclose(small.image, photo(0).reshape(15, 2, 20, 2, 3).mean(axis=(1, 3)), atol=1e-6)  # area mean
    assert v.resized(W, H) is v


def test_strands_in_views_counts_points_in_front_and_inside():
    cams = cameras()
    views = [View(c.name, c) for c in cams]
    inside = np.repeat(TARGET[None, None], 4, axis=1)  # (1, 4, 3): all points at the target
    behind = np.repeat(np.array([[[0.0, 8.0, 400.0]]]), 4, axis=1)  # behind every camera
    half = np.concatenate([inside[:, :2], behind[:, :2]], axis=1)
    seen = strands_in_views(np.concatenate([inside, behind, half]), views)
    assert seen.shape == (3, 3)
    assert seen[:, 0].all() and not seen[:, 1].any() and seen[:, 2].all()  # half of its points: >= 0.5
    assert not strands_in_views(half, views, min_fraction=0.75).any()


@pytest.mark.parametrize("edit,message", [
    (lambda d: d.update(version=2), r"capture.json: version: 2 is not supported"),
    (lambda d: d.update(views=[]), r"capture.json: views: must be a non-empty list"),
    (lambda d: d["views"][1].pop("width"), r"capture.json: views\[1\]: width: missing"),
    (lambda d: [d["views"][0].pop(k) for k in ("to_world", "K", "world_to_camera")],
     r"capture.json: views\[0\]: to_world: missing \(a view needs width, height, fov and to_world, or K and "),
    (lambda d: [d["views"][2].pop("to_world"), d["views"][2].update(K=[[1, 0], [0, 1]])],
     r"views\[2\]: K must be 3x3 and world_to_camera 3x4"),
    (lambda d: [d["views"][2].pop("to_world"), d["views"][2].update(K=[["a", 0, 0]] * 3)],
     r"views\[2\]: K and world_to_camera must be matrices of numbers"),
    (lambda d: [d["views"][0].pop("to_world"), d["views"][0]["K"][0].__setitem__(0, -5.0)],
     r"views\[0\]: world_to_camera is singular or K has no positive focal length"),
    (lambda d: d["views"][1].update(to_world=[[1, 0, 0], [0, 1, 0]]),
     r"views\[1\]: to_world: must be a 4x4 matrix of numbers, got shape \(2, 3\)"),
    (lambda d: d["views"][0].update(fov="wide"),
     r"views\[0\]: fov: must be a number in \[0.1, 170.0\] deg, found a string \('wide'\)"),
    (lambda d: d["views"][1].update(image_linear=3), r"views\[1\]: image_linear: must be a relative file path"),
    (lambda d: d["views"][2].update(name="left"), r"capture.json: views: names must be unique"),
    (lambda d: d.update(lash_model="fur"), r"capture.json: lash_model: 'fur' is not one of hair, diffuse"),
    (lambda d: d.update(look=[1]), r"capture.json: look: must be an object"),
    (lambda d: d.update(exposure_scale="bright"), r"capture.json: exposure_scale: must be a number"),
    (lambda d: d.update(lights={}), r"capture.json: lights: must be a list"),
    (lambda d: d.update(strands=5), r"capture.json: strands: must be a relative file path"),
])
def test_bad_rows_are_one_line_errors_naming_the_field(capture, edit, message):
    root = rewrite(capture, edit)
    with pytest.raises(LashgenError, match=message) as err:
        Capture.read(root).load_views()
    assert "\n" not in str(err.value)


def test_missing_or_wrong_photos_are_one_line_errors(capture):
    root = capture.root
    (root / "views" / "left.repeat.exr").unlink()
    with pytest.raises(LashgenError, match=r"views\[0\]: image_repeat: .*left.repeat.exr not found"):
        Capture.read(root).load_views()
    assert Capture.read(root).load_views(repeats=False)[0].repeat is None
    for f in ("front.exr", "front.png"):
        (root / "views" / f).unlink()
    with pytest.raises(LashgenError, match=r"views\[1\]: image: .*front.png not found"):
        Capture.read(root).load_views(["front"])
    write_exr(root / "views" / "right.exr", {"RGB": np.zeros((H, W + 1, 3), np.float32)})
    with pytest.raises(LashgenError, match=rf"right.exr: image is {W + 1}x{H} but the view says {W}x{H}"):
        Capture.read(root).load_views(["right"])
    with pytest.raises(LashgenError, match="capture file not found"):
        Capture.read(root / "nowhere")
    (root / "capture.json").write_text("{")
    with pytest.raises(LashgenError, match="capture.json: not valid JSON"):
        Capture.read(root)
