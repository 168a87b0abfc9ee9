"""Light and camera rigs (lashgen/render/rigs.py): the built-in rigs' cameras look at their
targets and focus on them, names select cameras, and bad rig files are one-line errors."""

import json

import numpy as np
import pytest

from lashgen.errors import LashgenError
from lashgen.render.rigs import load_rig, rigs_dir


@pytest.mark.parametrize("name,cameras", [("studio", 1), ("capture12", 12)])
def test_built_in_cameras_look_at_and_focus_on_the_target(name, cameras):
    rig = load_rig(name)
    cams = rig.cameras_at(320, 240)
    assert len(cams) == cameras == len({c.name for c in cams})
    for raw, cam in zip(rig.cameras, cams):
        target = np.asarray(raw.get("target", rig.target), dtype=float)
        uv, z = cam.project(target)
        assert np.allclose(uv, [160, 120], atol=1e-9)  # the target is at the image centre
        assert z == pytest.approx(np.linalg.norm(target - raw["position"]))  # straight ahead
        assert np.allclose(cam.origin, raw["position"]) and cam.fov == raw["fov"]
        if raw.get("focus", "target") == "target":
            assert cam.focus_distance == pytest.approx(z)
        # 'up' stays up: a point above the target is above the image centre (smaller row)
        assert cam.project(target + [0, 1.0, 0])[0][1] < 120
    # every area light is in front of the face (it lights the eye region, not the back of the head)
    rects = [light for light in rig.lights if light["type"] == "rectangle"]
    assert rects and all(light["position"][2] > rig.target[2] and light["radiance"] > 0 for light in rects)


def test_capture_rig_surrounds_the_eye():
    cams = load_rig("capture12").cameras_at(64, 48)
    dirs = np.array([c.forward for c in cams])
    assert (dirs[:, 2] < 0).all()  # every camera is in front of the face, looking back at it
    # the views spread over a wide cone (what multi-view reconstruction needs)
    angles = np.degrees(np.arccos(np.clip(dirs @ dirs.T, -1, 1)))
    assert angles.max() > 60


def test_names_select_cameras_in_rig_order():
    rig = load_rig("capture12")
    picked = rig.cameras_at(64, 48, names=["cam07", "cam02"])
    assert [c.name for c in picked] == ["cam02", "cam07"]
    with pytest.raises(LashgenError, match=r"rig capture12: no camera named 'cam99'"):
        rig.cameras_at(64, 48, names=["cam02", "cam99"])


def test_a_rig_file_path_works_and_a_numeric_focus_is_kept(tmp_path):
    d = json.loads((rigs_dir() / "studio.json").read_text())
    d["cameras"][0]["focus"] = 120.0
    d["cameras"][0]["aperture_radius"] = 0.0
    (tmp_path / "mine.json").write_text(json.dumps(d))
    cam = load_rig(str(tmp_path / "mine.json")).cameras_at(100, 80)[0]
    assert cam.focus_distance == 120.0 and cam.aperture_radius == 0.0


def write_rig(tmp_path, edit):
    d = json.loads((rigs_dir() / "studio.json").read_text())
    edit(d)
    p = tmp_path / "bad.json"
    p.write_text(json.dumps(d))
    return str(p)


@pytest.mark.parametrize("edit,message", [
    (lambda d: d.update(version=2), r"bad.json: version: must be 1"),
    (lambda d: d["lights"][1].update(type="spot"), r"bad.json: lights\[1\].type: 'spot' is not rectangle or environment"),
    (lambda d: d["lights"][0].pop("radiance"), r"bad.json: lights\[0\].radiance: missing"),
    (lambda d: d["cameras"][0].pop("fov"), r"bad.json: cameras\[0\].fov: missing"),
])
def test_bad_rig_files_name_the_field(tmp_path, edit, message):
    with pytest.raises(LashgenError, match=message) as err:
        load_rig(write_rig(tmp_path, edit))
    assert "\n" not in str(err.value)


def test_unknown_rigs_list_the_built_in_ones(tmp_path):
    with pytest.raises(LashgenError, match=r"rig 'nope': not found \(built-in rigs: capture12, studio; or give"):
        load_rig("nope")
    with pytest.raises(LashgenError, match=r"missing.json: rig file not found"):
        load_rig(str(tmp_path / "missing.json"))
