"""Registered eye meshes: export / reload round trip and clear errors."""

import json

import numpy as np
import pytest

from lashgen.errors import LashgenError
from lashgen.eye import Morphology, build_eye_region, load_eye
from lashgen.eye.loading import export_registered
from lashgen.model import default_params, sample_lashes


@pytest.fixture(scope="module")
def registered(tmp_path_factory):
    d = tmp_path_factory.mktemp("reg")
    region = build_eye_region(Morphology(fissure_width=26.0, side="right"))
    export_registered(region, d / "scan.obj")
    return region, d / "scan.obj"


def test_registered_mesh_reproduces_the_implantation_area(registered):
    region, path = registered
    loaded = load_eye(path)
    assert loaded.source.endswith("scan.obj")
    for lid in ("upper", "lower"):
        u = np.linspace(0.05, 0.95, 50)
        v = np.full(50, 0.7)
        p0, f0 = region.implantation[lid].lookup(u, v)
        p1, f1 = loaded.implantation[lid].lookup(u, v)
        assert np.abs(p0 - p1).max() < 1e-4
        assert np.abs(f0 - f1).max() < 1e-3


def test_lashes_grow_on_a_registered_mesh(registered):
    region, path = registered
    a = sample_lashes(default_params(), region, 5)
    b = sample_lashes(default_params(), load_eye(path), 5)
    assert np.abs(a.roots - b.roots).max() < 1e-3
    assert np.allclose(a.length, b.length)


def test_annotation_file_with_mesh_field(registered, tmp_path):
    _, path = registered
    ann = json.loads(path.with_name("scan.lashgen.json").read_text())
    ann["mesh"] = str(path)
    (tmp_path / "a.json").write_text(json.dumps(ann))
    assert len(load_eye(tmp_path / "a.json").implantation) == 2


def write_ann(tmp_path, mesh_path, **changes):
    ann = json.loads(mesh_path.with_name("scan.lashgen.json").read_text())
    ann["mesh"] = str(mesh_path)
    ann.update(changes)
    p = tmp_path / "ann.json"
    p.write_text(json.dumps(ann))
    return p


def test_bad_annotations_give_clear_errors(registered, tmp_path):
    _, path = registered
    with pytest.raises(LashgenError, match="needs an annotation file"):
        (tmp_path / "bare.obj").write_text(path.read_text())
        load_eye(tmp_path / "bare.obj")
    with pytest.raises(LashgenError, match=r"ann.json: mesh: file .* not found"):
        load_eye(write_ann(tmp_path, path, mesh=str(tmp_path / "missing.obj")))
    with pytest.raises(LashgenError, match=r"upper.vertices: indices must be in \[0, "):
        load_eye(write_ann(tmp_path, path, upper={"vertices": [0, 1, 10 ** 9], "uv": [[0, 0]] * 3}))
    with pytest.raises(LashgenError, match=r"lower.uv: must hold one \[u, v\] per listed vertex"):
        load_eye(write_ann(tmp_path, path, lower={"vertices": [0, 1, 2], "uv": [[0, 0]]}))
    with pytest.raises(LashgenError, match="eyeball_center: missing"):
        ann = json.loads(path.with_name("scan.lashgen.json").read_text())
        del ann["eyeball_center"]
        ann["mesh"] = str(path)
        (tmp_path / "b.json").write_text(json.dumps(ann))
        load_eye(tmp_path / "b.json")
    (tmp_path / "broken.json").write_text("{not json")
    with pytest.raises(LashgenError, match=r"broken.json: not valid JSON \(line 1"):
        load_eye(tmp_path / "broken.json")


def test_morphology_file_as_eye(tmp_path):
    p = tmp_path / "m.json"
    p.write_text(json.dumps({"version": 1, "fissure_width": 25.0, "aperture": "closed"}))
    r = load_eye(p)
    assert r.morphology.fissure_width == 25.0 and r.morphology.aperture == 0.0
    p.write_text(json.dumps({"version": 1, "fissure_height": 99}))
    with pytest.raises(LashgenError, match=r"m.json: fissure_height: 99 is outside the allowed range"):
        load_eye(p)
