import json
import urllib.error
import urllib.request

import numpy as np
import pytest

from lashgen.edit.session import SAMPLES, from_b64
from lashgen.model import read_strands


def call(server, path, body=None, *, raw=None, headers=None, token=True):
    """An HTTP request as the editor's page makes it (its token, JSON bodies); ``headers``
    override, a None value drops one."""
    data = raw if raw is not None else (None if body is None else json.dumps(body).encode())
    base = {"X-Lashgen-Token": server.token} if token else {}
    if data is not None:
        base["Content-Type"] = "application/json"
    base.update(headers or {})
    base = {k: v for k, v in base.items() if v is not None}
    req = urllib.request.Request(server.base_url.rstrip("/") + path, data=data, headers=base,
                                 method="GET" if data is None else "POST")
    try:
        with urllib.request.urlopen(req, timeout=20) as r:
            return r.status, r.read(), dict(r.headers)
    except urllib.error.HTTPError as e:
        return e.code, e.read(), dict(e.headers)


def call_json(server, path, body=None, **kw):
    status, data, _ = call(server, path, body, **kw)
    return status, json.loads(data)


def test_the_page_and_its_scripts_are_served_from_the_package(editor_server):
    status, html, headers = call(editor_server, f"/?token={editor_server.token}", token=False)
    assert status == 200 and b"editor.js" in html and headers["Content-Type"].startswith("text/html")
    for path in ("/static/editor.js", "/static/editor.css", "/static/vendor/three.module.js",
                 "/static/vendor/three.core.js", "/static/vendor/OrbitControls.js", "/static/vendor/LICENSE"):
        status, body, _ = call(editor_server, path)
        assert status == 200 and body, path
    # nothing is fetched from elsewhere: no absolute URL but the SVG namespace
    for path in ("/static/editor.js", "/static/editor.css", "/static/index.html"):
        text = call(editor_server, path)[1].replace(b"http://www.w3.org/2000/svg", b"")
        assert b"http://" not in text and b"https://" not in text, path
    assert call(editor_server, "/static/../session.py")[0] == 404


def test_an_edit_answers_the_new_state_and_geometry(editor_server):
    status, start = call_json(editor_server, "/api/state")
    hi = start["schema"]["profiles"]["upper"]["density"]["range"][1]
    status, out = call_json(editor_server, "/api/edit", {"lid": "upper", "name": "density", "index": 2,
                                                         "value": hi[2]})
    assert status == 200
    assert out["state"]["counts"]["upper"] > start["state"]["counts"]["upper"]
    g = out["geometry"]["lids"]["upper"]
    assert from_b64(g["points"], "<f4").shape == (g["count"] * SAMPLES * 3,)
    assert out["state"]["can_undo"] and out["server_ms"] > 0


def test_a_refused_edit_names_the_field_and_keeps_the_state(editor_server):
    status, out = call_json(editor_server, "/api/edit", {"lid": "lower", "name": "yaw", "kind": "std", "index": 0,
                                                         "value": -3})
    assert status == 400 and out["field"] == "lower.yaw.std.0" and "calibrated range" in out["error"]
    assert call_json(editor_server, "/api/edit", {"lid": "middle", "name": "yaw", "index": 0, "value": 1})[0] == 400
    assert call_json(editor_server, "/api/edit", raw=b"{not json")[0] == 400
    assert call_json(editor_server, "/api/state")[1]["state"]["version"] == 0


def test_saving_then_loading_gives_the_same_file(editor_server):
    status, saved, headers = call(editor_server, "/api/params")
    assert "attachment" in headers["Content-Disposition"]
    data = json.loads(saved)
    data["lower"]["roll"]["mean"] = [1.0] * 6
    status, out = call_json(editor_server, "/api/params", {"name": "edited.json", "text": json.dumps(data)})
    assert status == 200 and out["state"]["params"] == data
    assert json.loads(call(editor_server, "/api/params")[1]) == data
    bad = dict(data, version=2)
    status, out = call_json(editor_server, "/api/params", {"name": "edited.json", "text": json.dumps(bad)})
    assert status == 400 and out["error"].startswith("edited.json: version")


@pytest.mark.parametrize("fmt", ["json", "ply", "obj", "usda"])
def test_export_writes_the_current_lashes(editor_server, tmp_path, fmt):
    if fmt == "usda":
        pytest.importorskip("pxr", reason="usd-core is not installed")
    status, body, headers = call(editor_server, f"/api/export?format={fmt}")
    assert status == 200 and f"lashes.{fmt}" in headers["Content-Disposition"]
    path = tmp_path / f"lashes.{fmt}"
    path.write_bytes(body)
    strands = read_strands(path)
    state = call_json(editor_server, "/api/state")[1]["state"]
    assert len(strands.by_lid("upper")) == state["counts"]["upper"]
    assert len(strands.by_lid("lower")) == state["counts"]["lower"]
    geo = call_json(editor_server, "/api/geometry")[1]["lids"]["upper"]
    pts = from_b64(geo["points"], "<f4").reshape(-1, SAMPLES, 3)
    np.testing.assert_allclose(strands.by_lid("upper")[0].points, pts[0], atol=1e-4)


def test_undo_redo_seed_and_morphology_over_http(editor_server):
    assert call_json(editor_server, "/api/undo", {})[0] == 400  # nothing to undo
    status, out = call_json(editor_server, "/api/resample", {})
    assert out["state"]["seed"] == 1
    status, out = call_json(editor_server, "/api/morphology", {"changes": {"canthal_tilt": 8.0}})
    assert status == 200 and out["state"]["eye_version"] == 1
    eye = call_json(editor_server, "/api/eye")[1]
    assert eye["eye_version"] == 1 and "skin" in eye["meshes"]
    assert call_json(editor_server, "/api/seed", {"seed": -1})[1]["field"] == "seed"
    status, out = call_json(editor_server, "/api/undo", {})
    assert out["state"]["morphology"]["canthal_tilt"] == 3.5 and out["state"]["seed"] == 1
    status, out = call_json(editor_server, "/api/redo", {})
    assert out["state"]["morphology"]["canthal_tilt"] == 8.0
    assert call_json(editor_server, "/api/preview")[0] == 404  # preview off in this server
