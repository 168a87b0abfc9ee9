"""``lashgen capture`` and ``lashgen render``: files, formats and truth."""

import json

import numpy as np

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
    out = tmp_path / "r"
    assert main(["render", "--out", str(out), "--width", "80", "--height", "60", "--spp", "2"]) == 0
    for name in ("image.png", "matte.png", "instances.png", "classes.png", "depth.exr", "meta.json.gz"):
        assert (out / name).exists(), name
    meta = read_meta(out / "meta.json.gz")
    assert len(meta["lashes"]) == 215  # the default person
