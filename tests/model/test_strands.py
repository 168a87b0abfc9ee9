"""The strands file (JSON) and polyline exports (PLY, OBJ): round trips and validation."""

import json

import numpy as np
import pytest

from lashgen.errors import LashgenError
from lashgen.model import Strands, default_params, read_strands, sample_lashes, write_strands


@pytest.fixture(scope="module")
def strands():
    return Strands.from_lashset(sample_lashes(default_params(), None, 4), samples=12)


@pytest.mark.parametrize("ext", ["json", "ply", "obj"])
def test_round_trip(tmp_path, strands, ext):
    path = tmp_path / f"s.{ext}"
    write_strands(strands, path)
    back = read_strands(path)
    assert len(back) == len(strands)
    for a, b in zip(strands.lashes, back.lashes):
        assert a.eyelid == b.eyelid
        assert np.abs(a.points - b.points).max() < 1e-5
        assert np.allclose(a.radius, b.radius, rtol=1e-5)
    if ext == "json":
        assert back.lashes[0].params["length"] == pytest.approx(strands.lashes[0].params["length"])
        assert np.allclose(back.lashes[3].albedo, strands.lashes[3].albedo, rtol=1e-5)


def test_json_layout_is_the_documented_one(tmp_path, strands):
    write_strands(strands, tmp_path / "s.json")
    d = json.loads((tmp_path / "s.json").read_text())
    assert d["version"] == 1 and d["units"] == "mm"
    lash = d["lashes"][0]
    assert set(lash) == {"eyelid", "points", "radius", "albedo", "melanin", "params"}
    assert len(lash["points"]) == len(lash["radius"]) == len(lash["albedo"]) == 12
    assert set(lash["params"]) >= {"u", "v", "length", "curvature", "yaw", "pitch", "roll", "thickness"}


def test_geometry_only(tmp_path, strands):
    write_strands(strands.without_appearance(), tmp_path / "g.json")
    back = read_strands(tmp_path / "g.json")
    assert back.lashes[0].radius is None and back.lashes[0].params is None


@pytest.mark.parametrize("lash,message", [
    ({"eyelid": "middle", "points": [[0, 0, 0], [1, 0, 0]]}, r"lashes\[0\].eyelid: 'middle' is not one of"),
    ({"eyelid": "upper", "points": [[0, 0], [1, 0]]}, r"lashes\[0\].points: must be \[\[x, y, z\], ...\]"),
    # NaN (which json.dumps writes as NaN) is refused by the JSON reader itself
    ({"eyelid": "upper", "points": [[0, 0, float("nan")]]}, r"bad.json: not valid JSON \(NaN is not a number JSON"),
    ({"eyelid": "upper", "points": [[0, 0, 0], [1, 0, 0]], "radius": [0.01]}, r"lashes\[0\].radius: must be 2"),
    ({"eyelid": "upper", "points": [[0, 0, 0], [1, 0, 0]], "radius": [0.01, -1]}, r"radii must be > 0"),
    ({"eyelid": "upper", "points": [[0, 0, 0]], "albedo": [[2, 0, 0]]}, r"albedo: values must lie in \[0, 1\]"),
])
def test_bad_strands_are_rejected_with_the_field(tmp_path, lash, message):
    path = tmp_path / "bad.json"
    path.write_text(json.dumps({"version": 1, "units": "mm", "lashes": [lash]}))
    with pytest.raises(LashgenError, match=message):
        read_strands(path)


def test_bad_files(tmp_path):
    (tmp_path / "s.json").write_text(json.dumps({"version": 1, "units": "cm", "lashes": []}))
    with pytest.raises(LashgenError, match=r"units: 'cm' is not supported"):
        read_strands(tmp_path / "s.json")
    (tmp_path / "s.ply").write_text("ply\nformat binary_little_endian 1.0\nend_header\n")
    with pytest.raises(LashgenError, match="only ASCII PLY"):
        read_strands(tmp_path / "s.ply")
    (tmp_path / "t.ply").write_text("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
                                    "property float y\nproperty float z\nend_header\n0 0 0\n")
    with pytest.raises(LashgenError, match=r"file ends inside element 'vertex' \(1 of 3 rows\)"):
        read_strands(tmp_path / "t.ply")
    (tmp_path / "s.obj").write_text("v 0 0 x\n")
    with pytest.raises(LashgenError, match="line 1: malformed 'v'"):
        read_strands(tmp_path / "s.obj")
    with pytest.raises(LashgenError, match="unknown strands format"):
        read_strands(tmp_path / "s.txt")


def test_ply_without_strand_property_uses_edges(tmp_path):
    text = ("ply\nformat ascii 1.0\nelement vertex 5\nproperty float x\nproperty float y\nproperty float z\n"
            "element edge 3\nproperty int vertex1\nproperty int vertex2\nend_header\n"
            "0 0 0\n1 0 0\n2 0 0\n5 5 5\n6 5 5\n0 1\n1 2\n3 4\n")
    (tmp_path / "e.ply").write_text(text)
    s = read_strands(tmp_path / "e.ply")
    assert [len(x.points) for x in s.lashes] == [3, 2]
