"""``lashgen capture`` and ``lashgen render``: files, formats and truth."""

import json

import numpy as np
import pytest
from scipy.ndimage import binary_dilation

from lashgen.capture import Capture
from lashgen.cli import main
from lashgen.eye import load_eye
from lashgen.model import read_strands
from lashgen.camera import Camera
from lashgen.image import read_exr, read_png
from lashgen.synth.sample import read_meta


def test_capture_writes_views_geometry_and_truth(tmp_path):
    out = tmp_path / "cap"
    assert main(["capture", "--out", str(out), "--seed", "3", "--resolution", "96x72", "--spp", "2",
                 "--views", "cam00", "cam05", "--lash-model", "diffuse"]) == 0
    cap = json.loads((out / "capture.json").read_text())
    assert [v["name"] for v in cap["views"]] == ["cam00", "cam05"] and cap["lash_model"] == "diffuse"
    for v in cap["views"]:
        cam = Camera.from_dict(v)
        assert read_png(out / v["image"]).shape == (72, 96, 3)
        assert read_exr(out / v["image_linear"])["RGB"].shape == (72, 96, 3)
        assert np.allclose(cam.intrinsics(), v["K"]) and cam.aperture_radius > 0
    geo, truth = read_strands(out / "strands.json"), read_strands(out / "truth.json")
    assert len(geo) == len(truth) == cap["lashes"]
    assert geo.lashes[0].radius is None and truth.lashes[0].radius is not None
    assert np.allclose(geo.lashes[7].points, truth.lashes[7].points)
    # the lashes are in view and the registered eye reloads
    cam = Camera.from_dict(cap["views"][1])
    uv, z = cam.project(np.concatenate([s.points for s in geo.lashes]))
    assert (z > 0).all() and ((uv >= 0) & (uv < [96, 72])).all(axis=1).mean() > 0.9
    assert len(load_eye(out / cap["eye_registered"]).implantation) == 2
    # the label pass's truth matte and instance ids per view, readable through Capture
    from lashgen.capture.format import Capture

    c = Capture.read(out)
    for v in c.views:
        matte = c.truth_matte(v)
        inst = read_png(out / v.truth_instances_file)
        assert matte.shape == inst.shape == (72, 96) and inst.dtype == np.uint16
        assert matte.max() > 0.5 and inst.max() <= len(truth)
        assert ((inst > 0) <= (matte > 0)).all()  # ids only where there is lash coverage


def test_render_one_image_with_labels(tmp_path):
    """``lashgen render``: the default person on the studio rig; labels agree with each
    other and with the camera in meta.json."""
    out = tmp_path / "r"
    assert main(["render", "--out", str(out), "--width", "80", "--height", "60", "--spp", "2"]) == 0
    image, matte = read_png(out / "image.png"), read_png(out / "matte.png")
    ids, classes = read_png(out / "instances.png"), read_png(out / "classes.png")
    depth = read_exr(out / "depth.exr")["Z"]
    meta = read_meta(out / "meta.json.gz")
    assert image.shape == (60, 80, 3) and matte.shape == ids.shape == classes.shape == depth.shape == (60, 80)
    assert len(meta["lashes"]) == 215  # the default person
    assert ids.max() <= 215 and (ids > 0).sum() > 20
    assert ((ids > 0) <= (matte > 0)).all()  # an instance only where the matte has coverage
    lid = {x["id"]: x["eyelid"] for x in meta["lashes"]}
    has = ids > 0
    assert [{"upper": 1, "lower": 2}[lid[i]] for i in ids[has]] == classes[has].tolist()
    # depth of lash pixels: about the camera's distance to the eye (studio camera at 175 mm)
    cam = Camera.from_dict(meta["camera"])
    assert np.allclose(meta["camera"]["K"], cam.intrinsics())
    assert 140 < np.median(depth[has]) < 175
    # the meta's 2D keypoints and depths are the camera's projection of the 3D centre lines
    for lash in meta["lashes"][::20]:
        uv, z = cam.project(np.array(lash["centerline"]["points_mm"]))
        assert np.allclose(lash["centerline"]["xy"], uv, atol=0.006)  # stored to 0.01 px
        assert np.allclose(lash["root"]["xy"], uv[0], atol=0.006) and lash["root"]["depth"] == pytest.approx(z[0], rel=1e-5)


def test_capture_views_show_skin_hair_that_no_label_holds(tmp_path):
    """A view from below that reaches the brow, captured with and without the skin's hair:
    the brows are in the scene (truth.json counts them, culled to the rendered view), but
    the truth matte and instances hold no label the hair-free capture lacks (a hair may
    hide a lash), and the strands are the same."""
    from lashgen.camera import in_frustum
    from lashgen.capture.run import capture_hairs, capture_individual
    from lashgen.render.rigs import load_rig

    out = {}
    for name, flag in (("hair", []), ("bare", ["--no-skin-hair"])):
        out[name] = tmp_path / name
        assert main(["capture", "--out", str(out[name]), "--seed", "0", "--resolution", "96x72", "--spp", "2",
                     "--views", "cam08", "--lash-model", "diffuse", *flag]) == 0
    t = json.loads((out["hair"] / "truth.json").read_text())
    assert "skin_hair" not in json.loads((out["bare"] / "truth.json").read_text())
    _, region, lashes = capture_individual(0)
    cam = load_rig("capture12").cameras_at(96, 72, names=["cam08"])
    _, every = capture_hairs(0, region, lashes, None)
    brow = every.kinds["brow"]["points"]
    assert in_frustum(brow, **cam[0].view()).any(axis=1).sum() > 50  # the view reaches the brow
    # at 96x72 a pixel is ~0.5 mm at the eye: no view resolves a vellus hair, so none is built
    assert 50 < t["skin_hair"]["brow"] <= len(brow) and t["skin_hair"]["vellus"] == 0
    assert len(every.kinds["vellus"]["points"]) > 100
    for kind in ("matte", "instances"):
        a, b = (read_png(out[n] / "truth" / f"{kind}_cam08.png") for n in ("hair", "bare"))
        assert a.max() > 0 and (a[b == 0] == 0).all(), kind  # no label where the hair-free truth has none
        assert np.abs(a.astype(float) - b).mean() < 0.01 * max(b.mean(), 1), kind
    assert json.loads((out["hair"] / "strands.json").read_text()) == json.loads((out["bare"] / "strands.json")
                                                                                .read_text())


@pytest.fixture(scope="module")
def sharp_capture(tmp_path_factory):
    """Two views at 640x480 (lashes ~1 px wide), 16 spp, with their lash-free backgrounds."""
    out = tmp_path_factory.mktemp("truth") / "cap"
    assert main(["capture", "--out", str(out), "--seed", "5", "--resolution", "640x480", "--spp", "16",
                 "--views", "cam05", "cam06", "--lash-model", "diffuse", "--backgrounds"]) == 0
    return out


@pytest.mark.slow
def test_capture_files_agree_with_their_truth(sharp_capture):
    """The capture's files parsed with the capture reader and checked against truth.json:
    OpenCV K [R|t] reproduce the cameras, the truth strands land on dark lash pixels of the
    photos (and not elsewhere), and the truth's radii and parameters are the lashes'."""
    out = sharp_capture
    cap = Capture.read(out)
    truth = read_strands(out / "truth.json")
    geo = read_strands(out / "strands.json")
    assert len(truth) == len(geo) == cap.lashes and cap.lash_model == "diffuse" and cap.spp == 16
    pts = np.stack([s.points for s in truth.lashes])
    assert np.allclose(pts, np.stack([s.points for s in geo.lashes]))
    raw = json.loads(cap.file.read_text())
    for view, row in zip(cap.load_views(), raw["views"]):
        cam = view.camera
        # OpenCV intrinsics and extrinsics reproduce Mitsuba's to_world projection
        k, rt = np.asarray(row["K"]), np.asarray(row["world_to_camera"])
        c = pts.reshape(-1, 3) @ rt[:, :3].T + rt[:, 3]
        h = c @ k.T
        uv, z = cam.project(pts.reshape(-1, 3))
        assert np.allclose(h[:, :2] / h[:, 2:], uv, atol=1e-6) and np.allclose(c[:, 2], z)
        assert np.allclose(np.asarray(row["to_world"])[:3, 3], cam.origin)
        # the photo is darker than the lash-free background where truth lashes project (their
        # in-focus middle third), and equal to it away from every lash
        background = read_exr(out / "truth" / f"background_{view.name}.exr")["RGB"]
        lum = view.image.mean(axis=2)
        bg = background.mean(axis=2)
        mid = pts[:, 5:11].reshape(-1, 3)
        uv, z = cam.project(mid)
        inside = (uv >= 0).all(axis=1) & (uv[:, 0] < cam.width) & (uv[:, 1] < cam.height) & (z > 0)
        x, y = np.floor(uv[inside]).astype(int).T
        ratio = lum[y, x] / bg[y, x]
        assert inside.sum() > 500
        assert np.median(ratio) < 0.8  # dark lashes over the skin and eye
        lashes_px = np.zeros(lum.shape, bool)
        all_uv, _ = cam.project(pts.reshape(-1, 3))
        ok = (all_uv >= 0).all(axis=1) & (all_uv[:, 0] < cam.width) & (all_uv[:, 1] < cam.height)
        ax, ay = np.floor(all_uv[ok]).astype(int).T
        lashes_px[ay, ax] = True
        far = ~binary_dilation(lashes_px, iterations=12) & (bg > 0.05)
        assert far.sum() > 10000
        assert np.median(lum[far] / bg[far]) == pytest.approx(1.0, abs=0.02)
    # truth radii and parameters are the lashes' own: tapering, within the prior's thickness
    # profiles, lengths the polylines' lengths
    for s in truth.lashes:
        assert (np.diff(s.radius) <= 1e-9).all() and 0.003 < s.radius[0] < 0.1
        length = np.linalg.norm(np.diff(s.points, axis=0), axis=1).sum()
        assert length == pytest.approx(s.params["length"], rel=0.01)
    t = json.loads((out / "truth.json").read_text())
    assert t["lash_model"] == "diffuse" and t["look"]["iris_colour"] == cap.look["iris_colour"]
