"""The editor's API under hostile input: every answer a 4xx with one line, the state and the
undo history unchanged, the server still serving."""

import json

import numpy as np
import pytest

from tests.edit.test_security import history
from tests.edit.test_server import call

# a valid body per POST endpoint (the fuzz breaks one thing in each)
VALID = {"/api/edit": {"lid": "upper", "name": "length", "kind": "mean", "index": 2, "value": 8.0, "gesture": "g"},
         "/api/morphology": {"changes": {"canthal_tilt": 5.0}, "gesture": "m"},
         "/api/seed": {"seed": 11},
         "/api/resample": {}, "/api/undo": {}, "/api/redo": {},
         "/api/params": {"name": "p.json", "text": None},  # text: the session's own file, filled in below
         "/api/transfer": {"eye": None}}
# values each field refuses (wrong types, out of range, huge)
WRONG = [None, True, "x", [], {}, [1, 2, 3], {"a": 1}, 1e308, -1e308, 2 ** 70, -(2 ** 70), "NaN", [0.5] * 10000]
WRONG_BY_FIELD = {
    "lid": WRONG, "name": WRONG, "kind": WRONG, "index": [v for v in WRONG if v != -1] + [-1, 6, 99, 2.5],
    "value": [None, True, "x", [], {}, 1e308, -1e308, 2 ** 70, -1.0, [8.0]],
    "gesture": [True, [], {}, [1], {"a": 1}, 1.5, "g" * 1000],
    "changes": [None, True, "x", [], [1, 2], 5, {"canthal_tilt": "x"}, {"canthal_tilt": 1e9}, {"nose": 1.0},
                {"side": "up"}, {"canthal_tilt": None}, {"fissure_width": [30.0]}],
    "seed": [None, True, "11", 1.5, -1, 2 ** 70, [11], {"s": 11}, 1e308],
    "text": [None, True, 5, [], {}, "", "{", "[]", '{"version": 2}', '{"version": 1, "upper": 5}', "x" * 100000],
    "eye": ["/etc/passwd", "eye.json", 5, True, [], {}, ["a"]],
}
# a parameter file's name may be any string
WRONG_FOR = {("/api/params", "name"): [None, True, 5, [], {}, ["p.json"]]}


def wrong_values(path, field):
    return WRONG_FOR.get((path, field), WRONG_BY_FIELD.get(field, WRONG))


def hostile_bodies(rng, params_text):
    """(endpoint, raw body) pairs that each endpoint must refuse."""
    cases = []
    for path, valid in VALID.items():
        valid = dict(valid, text=params_text) if path == "/api/params" else valid
        text = json.dumps(valid).encode()
        cases.append((path, json.dumps({**valid, "unknown": 1}).encode()))  # unknown fields
        cases.append((path, json.dumps({**valid, "__proto__": {}}).encode()))
        for cut in sorted(set(rng.integers(1, len(text), size=4).tolist())):  # truncated JSON
            cases.append((path, text[:cut]))
        for literal in (b"NaN", b"Infinity", b"-Infinity"):
            cases.append((path, b'{"x": %s}' % literal))
        cases += [(path, b"["), (path, b"[1, 2]"), (path, b'"a string"'), (path, b"null"), (path, b"42"),
                  (path, b"[" * 50000 + b"]" * 50000), (path, b"\xff\xfe{}"), (path, b'{"a": 1, }')]
        for field in valid:
            for wrong in wrong_values(path, field):
                cases.append((path, json.dumps({**valid, field: wrong}).encode()))
    # and random bodies with two fields broken at once
    fielded = [(p, v) for p, v in VALID.items() if len(v) > 1]
    for _ in range(150):
        path, valid = fielded[rng.integers(len(fielded))]
        valid = dict(valid, text=params_text) if path == "/api/params" else dict(valid)
        for field in rng.choice(sorted(valid), size=2, replace=False):
            wrong = wrong_values(path, field)
            valid[field] = wrong[rng.integers(len(wrong))]
        cases.append((path, json.dumps(valid).encode()))
    # NaN and Infinity where numbers go
    for literal in (b"NaN", b"Infinity", b"-Infinity", b"1e999"):
        cases.append(("/api/edit", b'{"lid": "upper", "name": "length", "index": 2, "value": %s}' % literal))
        cases.append(("/api/morphology", b'{"changes": {"canthal_tilt": %s}}' % literal))
        cases.append(("/api/seed", b'{"seed": %s}' % literal))
    # huge arrays
    cases.append(("/api/edit", json.dumps({"lid": "upper", "name": "length", "values": [8.0] * 300000}).encode()))
    cases.append(("/api/edit", json.dumps({"lid": "upper", "name": "length",
                                           "values": {str(i): 8.0 for i in range(6, 50000)}}).encode()))
    cases.append(("/api/transfer", json.dumps({"files": [{"name": "a.json", "text": "{}"}] * 1000}).encode()))
    return cases


@pytest.fixture
def busy_server(editor_server):
    """A server with undo and redo steps to lose (so a wrongly accepted undo shows)."""
    for seed in (3, 4, 5):
        assert call(editor_server, "/api/seed", {"seed": seed})[0] == 200
    assert call(editor_server, "/api/undo", {})[0] == 200
    return editor_server


def assert_refused_cleanly(server, before, status, body, what):
    assert 400 <= status < 500, (what, status, body[:300])
    line = json.loads(body)["error"]
    assert line and "\n" not in line and len(line) < 400, (what, line)
    assert history(server) == before, what


def test_every_endpoint_refuses_hostile_bodies_and_keeps_the_state(busy_server, capfd):
    rng = np.random.default_rng(0)
    s = busy_server.session
    params_text = json.dumps(s.params.to_dict())
    before = history(busy_server)
    cases = hostile_bodies(rng, params_text)
    assert len(cases) > 300
    for path, raw in cases:
        status, body, _ = call(busy_server, path, raw=raw)
        assert_refused_cleanly(busy_server, before, status, body, (path, raw[:120]))
    assert call(busy_server, "/api/state")[0] == 200
    assert "Traceback" not in capfd.readouterr().err


def test_ten_megabyte_bodies_are_answered_in_one_line(busy_server):
    before = history(busy_server)
    big = "x" * (10 * 1024 * 1024)
    for path, body in (("/api/seed", {"seed": 1, "padding": big}), ("/api/edit", dict(VALID["/api/edit"], lid=big)),
                       ("/api/params", {"name": "p.json", "text": big}),
                       ("/api/transfer", {"files": [{"name": "eye.json", "text": big}]})):
        status, out, _ = call(busy_server, path, body)
        assert_refused_cleanly(busy_server, before, status, out, path)
    # beyond the body limit: refused before it is read
    status, out, _ = call(busy_server, "/api/seed", raw=b"{}", headers={"Content-Length": str(10 ** 12)})
    assert status == 413 and history(busy_server) == before
    assert call(busy_server, "/api/state")[0] == 200


def test_get_endpoints_refuse_hostile_queries(busy_server):
    before = history(busy_server)
    for path in ("/api/export?format=../../etc/passwd", "/api/export?format=" + "x" * 5000, "/api/nothing",
                 "/api/preview?version=abc", "/api/state/../params", "/static/%2e%2e/server.py",
                 "/static/../../../../etc/passwd"):
        status, body, _ = call(busy_server, path)
        assert_refused_cleanly(busy_server, before, status, body, path)
