"""The parameter file: round trip and one-line errors naming file, field and range."""

import json

import numpy as np
import pytest

from lashgen.errors import LashgenError
from lashgen.model import default_params, load_params, save_params
from lashgen.model.params import INDEX, PARAMS, LashSetParams


def test_round_trip(tmp_path):
    p = default_params()
    save_params(p, tmp_path / "p.json")
    q = load_params(tmp_path / "p.json")
    for lid in ("upper", "lower"):
        a, b = p.lid(lid), q.lid(lid)
        assert np.allclose(a.density, b.density, rtol=1e-5)
        assert np.allclose(a.mean, b.mean, rtol=1e-5) and np.allclose(a.std, b.std, rtol=1e-5)


def test_file_has_exactly_the_documented_names():
    d = default_params().to_dict()
    assert set(d) == {"version", "upper", "lower"} and d["version"] == 1
    for lid in ("upper", "lower"):
        assert set(d[lid]) == {"density", *PARAMS}
        assert len(d[lid]["density"]) == 6
        for name in PARAMS:
            assert set(d[lid][name]) == {"mean", "std"}
            assert len(d[lid][name]["mean"]) == len(d[lid][name]["std"]) == 6
    assert set(PARAMS) >= {"length", "curvature", "v", "yaw", "pitch", "roll", "thickness", "albedo_r",
                           "albedo_g", "albedo_b", "eumelanin", "pheomelanin"}


def broken(tmp_path, edit):
    d = default_params().to_dict()
    edit(d)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(d))
    return path


@pytest.mark.parametrize("edit,message", [
    (lambda d: d.update(version=2), r"bad.json: version: 2 is not supported"),
    (lambda d: d.pop("lower"), r"bad.json: lower: missing"),
    (lambda d: d["upper"].pop("length"), r"bad.json: upper.length: must be"),
    (lambda d: d["upper"]["density"].pop(), r"bad.json: upper.density: must be a list of 6 numbers"),
    (lambda d: d["upper"]["yaw"]["mean"].__setitem__(2, "x"), r"upper.yaw.mean: 'x' is not a finite number"),
    (lambda d: d["lower"]["length"]["mean"].__setitem__(0, -1.0),
     r"bad.json: lower.length.mean\[0\]: -1 is outside \[0.2, 25\] \(mm\)"),
    (lambda d: d["upper"]["roll"]["std"].__setitem__(5, -2.0), r"upper.roll.std\[5\]: -2 is outside \[0, 90\]"),
    (lambda d: d["upper"]["density"].__setitem__(0, -5.0), r"upper.density\[0\]: -5 is outside \[0, 2000\]"),
    (lambda d: d["upper"].update(sparkle={"mean": [0] * 6, "std": [0] * 6}), r"upper.sparkle: unknown parameter"),
    (lambda d: d["upper"]["albedo_r"]["mean"].__setitem__(1, 1.5), r"upper.albedo_r.mean\[1\]: 1.5 is outside \[0, 1\]"),
])
def test_bad_files_give_one_clear_line(tmp_path, edit, message):
    with pytest.raises(LashgenError, match=message) as err:
        load_params(broken(tmp_path, edit))
    assert "\n" not in str(err.value)


def test_not_json_and_missing(tmp_path):
    (tmp_path / "x.json").write_text("{")
    with pytest.raises(LashgenError, match=r"x.json: not valid JSON"):
        load_params(tmp_path / "x.json")
    with pytest.raises(LashgenError, match=r"nope.json: parameter file not found"):
        load_params(tmp_path / "nope.json")


def test_with_profile_edits_one_profile_and_validates():
    p = default_params()
    q = p.with_profile("upper", "length", [8.0] * 6)
    assert np.allclose(q.upper.mean[INDEX["length"]], 8.0)
    assert np.allclose(p.upper.mean[INDEX["length"]], default_params().upper.mean[INDEX["length"]])
    with pytest.raises(LashgenError, match="outside"):
        p.with_profile("upper", "length", [-1.0] * 6)
    assert LashSetParams.from_dict(q.to_dict()).upper.mean[INDEX["length"]][0] == 8.0
