"""Every bad input gets one clear line: a fuzz suite over every reader and command.

Each case runs the command line in-process on a malformed input and asserts: the exit
status, exactly one line on stderr that names the file or option and the field at fault,
no traceback, and that every file already in the folder is byte-identical afterwards.
A property-based part throws random bytes and random JSON at the readers, which may only
ever raise LashgenError. No case renders.
"""

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from lashgen.cli import main
from lashgen.errors import LashgenError

from hypothesis import given, settings, strategies as st


def _snapshot(root):
    return {p: hashlib.sha256(p.read_bytes()).hexdigest() for p in Path(root).rglob("*") if p.is_file()}


def _params():
    from lashgen.model import default_params

    return default_params().to_dict()


def _strands(points):
    return {"version": 1, "units": "mm", "lashes": [{"eyelid": "upper", "points": points}]}


PLY_HEAD = "ply\nformat ascii 1.0\n"
VERTEX4 = "element vertex 2\nproperty float x\nproperty float y\nproperty float z\nproperty int strand\n"


def _write(d, name, content):
    p = Path(d) / name
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_bytes(content if isinstance(content, bytes) else content.encode())
    return str(p)


def _params_with(path_value):
    p = _params()
    p["upper"]["density"][0] = path_value
    return json.dumps(p)


def _capture(views):
    return json.dumps({"version": 1, "views": views})


EYE4 = [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]

# name -> (files to write {name: content}, argv with {d} for the folder, exit status, regex in the line)
CASES = {
    # params files
    "params binary": ({"p.json": b"\x89PNG\r\n\x00\xff"}, ["params", "check", "{d}/p.json"], 2,
                      r"p\.json: not a UTF-8 text parameter file"),
    "params utf-16": ({"p.json": json.dumps({"version": 1}).encode("utf-16")}, ["params", "check", "{d}/p.json"], 2,
                      r"p\.json: not a UTF-8 text"),
    "params nested deep": ({"p.json": "[" * 20000 + "]" * 20000}, ["params", "check", "{d}/p.json"], 2,
                           r"p\.json: not valid JSON \(nested too deep\)"),
    "params huge integer": ({"p.json": _params_with(10 ** 5000 if False else 0).replace('"density": [0', '"density": [' + "9" * 5000, 1)},
                            ["params", "check", "{d}/p.json"], 2, r"p\.json: not valid JSON \(an integer with 5000 digits"),
    "params 400-digit integer": ({"p.json": _params_with(0).replace('"density": [0', '"density": [' + "9" * 400, 1)},
                                 ["params", "check", "{d}/p.json"], 2, r"an integer with 400 digits"),
    "params overflowing float": ({"p.json": _params_with(0).replace('"density": [0', '"density": [1e999', 1)},
                                 ["params", "check", "{d}/p.json"], 2, r"1e999 overflows"),
    "params NaN": ({"p.json": _params_with(0).replace('"density": [0', '"density": [NaN', 1)},
                   ["params", "check", "{d}/p.json"], 2, r"NaN is not a number"),
    "params string number": ({"p.json": _params_with("70")}, ["params", "check", "{d}/p.json"], 2,
                             r"upper\.density.*'70' is not a finite number"),
    "params boolean number": ({"p.json": _params_with(True)}, ["params", "check", "{d}/p.json"], 2,
                              r"upper\.density.*True is not a finite number"),
    "params a folder": ({"dir/x": "x"}, ["params", "check", "{d}/dir"], 2, r"dir: is a folder, not a parameter file"),
    "params a list": ({"p.json": "[1, 2]"}, ["params", "check", "{d}/p.json"], 2, r"p\.json: a parameter file holds"),
    # output paths
    "sample out is a folder": ({"dir/x": "x"}, ["sample", "--out", "{d}/dir"], 2, r"dir: is a folder"),
    "sample out through a file": ({"f.txt": "keep"}, ["sample", "--out", "{d}/f.txt/x.json"], 2,
                                  r"f\.txt is a file, not a folder"),
    "sample seed -1": ({}, ["sample", "--seed", "-1", "--out", "{d}/s.json"], 2, r"--seed: -1 is outside"),
    "sample seed text": ({}, ["sample", "--seed", "x", "--out", "{d}/s.json"], 2, r"--seed: 'x' is not an integer"),
    "sample seed 2**32": ({}, ["sample", "--seed", str(2 ** 32), "--out", "{d}/s.json"], 2,
                          r"--seed: 4294967296 is outside the allowed range \[0, 4294967295\]"),
    "sample samples 1": ({}, ["sample", "--samples", "1", "--out", "{d}/s.json"], 2, r"--samples: 1 is outside"),
    # strands JSON
    "strands string coordinates": ({"s.json": json.dumps(_strands([["1", "2", "3"], [1, 2, 4]]))},
                                   ["fit-model", "--strands", "{d}/s.json", "--out", "{d}/p.json"], 2,
                                   r"lashes\[0\]\.points: must be .*found a string"),
    "strands boolean coordinates": ({"s.json": json.dumps(_strands([[True, 2, 3], [1, 2, 4]]))},
                                    ["fit-model", "--strands", "{d}/s.json", "--out", "{d}/p.json"], 2,
                                    r"lashes\[0\]\.points: must be .*found a boolean"),
    "strands ragged": ({"s.json": json.dumps(_strands([[1, 2, 3], [1, 2]]))},
                       ["fit-model", "--strands", "{d}/s.json", "--out", "{d}/p.json"], 2,
                       r"lashes\[0\]\.points: must be"),
    "strands huge coordinates": ({"s.json": json.dumps(_strands([[1e300, 2, 3], [1e300, 2, 4]]))},
                                 ["fit-model", "--strands", "{d}/s.json", "--out", "{d}/p.json"], 2,
                                 r"lashes\[0\]\.points: coordinate 1e\+300 mm is beyond"),
    "strands a folder": ({"s.json/x": "x"}, ["fit-model", "--strands", "{d}/s.json", "--out", "{d}/p.json"], 2,
                         r"s\.json: is a folder"),
    # PLY
    "ply count missing": ({"s.ply": PLY_HEAD + "element vertex\nproperty float x\nend_header\n"},
                          ["fit-model", "--strands", "{d}/s.ply", "--out", "{d}/p.json"], 2,
                          r"s\.ply: header line 3: must read 'element NAME COUNT'"),
    "ply count text": ({"s.ply": PLY_HEAD + "element vertex many\nproperty float x\nend_header\n"},
                       ["fit-model", "--strands", "{d}/s.ply", "--out", "{d}/p.json"], 2, r"header line 3"),
    "ply bare property": ({"s.ply": PLY_HEAD + "element vertex 1\nproperty\nend_header\n1\n"},
                          ["fit-model", "--strands", "{d}/s.ply", "--out", "{d}/p.json"], 2,
                          r"header line 4: must read 'property TYPE NAME'"),
    "ply too few columns": ({"s.ply": PLY_HEAD + VERTEX4 + "end_header\n1 2\n1 2\n"},
                            ["fit-model", "--strands", "{d}/s.ply", "--out", "{d}/p.json"], 2,
                            r"line 9: element 'vertex' row has 2 values, the header declares 4"),
    "ply NaN": ({"s.ply": PLY_HEAD + VERTEX4 + "end_header\nnan 2 3 0\n1 2 4 0\n"},
                ["fit-model", "--strands", "{d}/s.ply", "--out", "{d}/p.json"], 2, r"line 9: .*non-finite"),
    "ply huge": ({"s.ply": PLY_HEAD + VERTEX4 + "end_header\n1e300 2 3 0\n1e300 2 4 0\n"},
                 ["fit-model", "--strands", "{d}/s.ply", "--out", "{d}/p.json"], 2, r"coordinate 1e\+300 mm"),
    "ply binary": ({"s.ply": b"\xff\xfe\x00binary"}, ["fit-model", "--strands", "{d}/s.ply", "--out", "{d}/p.json"], 2,
                   r"s\.ply: not a UTF-8 text PLY file"),
    "ply edge out of range": ({"s.ply": PLY_HEAD + "element vertex 2\nproperty float x\nproperty float y\n"
                               "property float z\nelement edge 1\nproperty int vertex1\nproperty int vertex2\n"
                               "end_header\n1 2 3\n1 2 4\n0 7\n"},
                              ["fit-model", "--strands", "{d}/s.ply", "--out", "{d}/p.json"], 2,
                              r"an edge names a vertex outside 0\.\.1"),
    # OBJ
    "obj short vertex": ({"s.obj": "v 1 2\nv 1 2 3\nl 1 2\n"},
                         ["fit-model", "--strands", "{d}/s.obj", "--out", "{d}/p.json"], 2, r"line 1: 'v' needs x y z"),
    "obj NaN": ({"s.obj": "o upper_0\nv nan 2 3\nv 1 2 3\nl 1 2\n"},
                ["fit-model", "--strands", "{d}/s.obj", "--out", "{d}/p.json"], 2, r"line 2: 'v' holds a non-finite"),
    "obj index out of range": ({"s.obj": "v 1 2 3\nl 1 9\n"},
                               ["fit-model", "--strands", "{d}/s.obj", "--out", "{d}/p.json"], 2,
                               r"line 2: 'l' names a vertex outside 1\.\.1"),
    # synth options, configs and run files
    "synth workers 0": ({}, ["synth", "--n", "1", "--out", "{d}/ds", "--workers", "0"], 2, r"--workers: 0 is outside"),
    "synth n -1": ({}, ["synth", "--n", "-1", "--out", "{d}/ds"], 2, r"--n: -1 is outside"),
    "synth seed -1": ({}, ["synth", "--n", "1", "--out", "{d}/ds", "--seed", "-1"], 2, r"--seed: -1 is outside"),
    "synth unknown rig": ({"c.json": json.dumps({"lighting": {"rig": "nowhere"}})},
                          ["synth", "--n", "1", "--out", "{d}/ds", "--config", "{d}/c.json"], 2,
                          r"c\.json: lighting\.rig: .*nowhere"),
    "synth missing prior": ({"c.json": json.dumps({"person": {"prior": "{d}/none.json"}})},
                            ["synth", "--n", "1", "--out", "{d}/ds", "--config", "{d}/c.json"], 2,
                            r"c\.json: person\.prior: .*none\.json"),
    "synth config binary": ({"c.json": b"\xff\xfe{"}, ["synth", "--n", "1", "--out", "{d}/ds", "--config", "{d}/c.json"],
                            2, r"c\.json: not a UTF-8 text synth config"),
    "synth run file garbage": ({"ds/synth.json": "garbage{"}, ["synth", "--n", "1", "--out", "{d}/ds"], 2,
                               r"ds/synth\.json: not valid JSON"),
    "synth run file a list": ({"ds/synth.json": "[1, 2]"}, ["synth", "--n", "1", "--out", "{d}/ds"], 2,
                              r"ds/synth\.json: not a synth run file"),
    "synth run file a folder": ({"ds/synth.json/x": "x"}, ["synth", "--n", "1", "--out", "{d}/ds"], 2,
                                r"ds/synth\.json: is a folder"),
    "synth run file missing": ({"ds/manifest.jsonl": json.dumps({"index": 0}) + "\n"},
                               ["synth", "--n", "1", "--out", "{d}/ds"], 2, r"synth\.json: missing, but .*holds samples"),
    "synth out is a file": ({"ds": "a file"}, ["synth", "--n", "1", "--out", "{d}/ds"], 2,
                            r"ds: is a file, not a dataset folder"),
    # verify
    "verify not a folder": ({}, ["verify", "{d}/nothing"], 1, r"nothing: 0 samples, 1 problems"),
    # eye files
    "eye morphology text value": ({"m.json": json.dumps({"version": 1, "fissure_width": "wide"})},
                                  ["sample", "--eye", "{d}/m.json", "--out", "{d}/s.json"], 2, r"m\.json: fissure_width"),
    "eye morphology out of range": ({"m.json": json.dumps({"version": 1, "fissure_width": 500})},
                                    ["sample", "--eye", "{d}/m.json", "--out", "{d}/s.json"], 2,
                                    r"m\.json: fissure_width: 500 is outside the allowed range"),
    # captures
    "capture missing": ({}, ["fit-appearance", "{d}", "--out", "{d}/f.json"], 2, r"capture\.json: capture file not found"),
    "capture a list": ({"capture.json": "[]"}, ["fit-appearance", "{d}", "--out", "{d}/f.json"], 2,
                       r"capture\.json: must be a JSON object"),
    "capture no views": ({"capture.json": _capture([])}, ["fit-appearance", "{d}", "--out", "{d}/f.json"], 2,
                         r"capture\.json: views: must be a non-empty list"),
    "capture singular camera": ({"capture.json": _capture([{"name": "a", "width": 10, "height": 10,
                                                            "K": [[0, 0, 5], [0, 0, 5], [0, 0, 1]],
                                                            "world_to_camera": [[1, 0, 0, 0], [0, 1, 0, 0],
                                                                                [0, 0, 1, 0]], "image": "x.png"}])},
                                ["fit-appearance", "{d}", "--out", "{d}/f.json"], 2, r"views\[0\]: world_to_camera is singular"),
    "capture misshapen K": ({"capture.json": _capture([{"name": "a", "width": 10, "height": 10, "K": [[1, 2]],
                                                        "world_to_camera": [[1, 0, 0, 0]], "image": "x.png"}])},
                            ["fit-appearance", "{d}", "--out", "{d}/f.json"], 2, r"views\[0\]: K must be 3x3"),
    "capture text to_world": ({"capture.json": _capture([{"name": "a", "width": 10, "height": 10, "fov": 30,
                                                          "to_world": "abc", "image": "x.png"}])},
                              ["fit-appearance", "{d}", "--out", "{d}/f.json"], 2, r"views\[0\]: to_world: must be a 4x4 matrix of numbers, found a string"),
    "capture unreadable image": ({"capture.json": _capture([{"name": "a", "width": 10, "height": 10, "fov": 30,
                                                             "to_world": EYE4, "image": "x.png"}]), "x.png": b"no png"},
                                 ["fit-appearance", "{d}", "--out", "{d}/f.json"], 2, r"x\.png: not an image file"),
    "capture image a number": ({"capture.json": _capture([{"name": "a", "width": 10, "height": 10, "fov": 30,
                                                           "to_world": EYE4, "image": 5}])},
                               ["fit-appearance", "{d}", "--out", "{d}/f.json"], 2,
                               r"views\[0\]: image: must be a relative file path"),
}



# the other commands: every one refuses its bad inputs in one line
GOOD_STRANDS = json.dumps(_strands([[0, 0, 12], [0, 1, 13]]))
CASES.update({
    "eye out through a file": ({"f.txt": "keep"}, ["eye", "--out", "{d}/f.txt/eye.obj"], 2, r"f\.txt is a file"),
    "eye bad morphology": ({"m.json": "{"}, ["eye", "--eye", "{d}/m.json", "--out", "{d}/e.obj"], 2,
                           r"m\.json: not valid JSON"),
    "render bad params": ({"p.json": b"\xff"}, ["render", "--params", "{d}/p.json", "--out", "{d}/r"], 2,
                          r"p\.json: not a UTF-8 text parameter file"),
    "render width 0": ({}, ["render", "--out", "{d}/r", "--width", "0"], 2, r"--width: 0 is outside"),
    "render unknown rig": ({}, ["render", "--out", "{d}/r", "--rig", "{d}/none.json"], 2, r"none\.json"),
    "capture spp 0": ({}, ["capture", "--out", "{d}/c", "--spp", "0"], 2, r"--spp: 0 is outside"),
    "capture bad resolution": ({}, ["capture", "--out", "{d}/c", "--resolution", "big"], 2, r"resolution"),
    "capture bad params": ({"p.json": "[]"}, ["capture", "--out", "{d}/c", "--params", "{d}/p.json"], 2,
                           r"p\.json: a parameter file holds"),
    "fit-appearance iterations -1": ({}, ["fit-appearance", "{d}", "--out", "{d}/f.json", "--iterations", "-1"], 2,
                                     r"--iterations: -1 is outside the allowed range \[0, 100000\]"),
    "fit-appearance pixel fraction 2": ({}, ["fit-appearance", "{d}", "--out", "{d}/f.json", "--pixel-fraction", "2"],
                                        2, r"--pixel-fraction: 2.0 is outside the allowed range \[0.0, 1.0\]"),
    "calibrate bad params": ({"p.json": "{}"}, ["calibrate", "--params", "{d}/p.json", "--out", "{d}/prior.json"], 2,
                             r"p\.json: version: None is not supported"),
    "stats bad strands": ({"s.json": "[1]"}, ["stats", "--strands", "{d}/s.json", "--out", "{d}/st"], 2,
                          r"s\.json: a strands file holds a JSON object"),
    "transfer bad target eye": ({"s.json": GOOD_STRANDS, "m.json": json.dumps({"fissure_width": 1})},
                                ["transfer", "--strands", "{d}/s.json", "--to-eye", "{d}/m.json", "--out", "{d}/t.json"],
                                2, r"m\.json: fissure_width: 1 is outside"),
    "resample seeds -1": ({"s.json": GOOD_STRANDS}, ["resample", "--strands", "{d}/s.json", "--out-dir", "{d}/o",
                                                     "--seeds", "-1"], 2, r"--seeds: -1 is outside"),
    "strands usd garbage": ({"s.usda": "#usda 1.0\n(\n  this is not usd\n"},
                            ["fit-model", "--strands", "{d}/s.usda", "--out", "{d}/p.json"], 2, r"s\.usda: not a USD file usd-core can read"),
    "strands usd binary": ({"s.usdc": b"\x00\x01garbage"},
                           ["fit-model", "--strands", "{d}/s.usdc", "--out", "{d}/p.json"], 2, r"s\.usdc: not a USD file usd-core can read"),
    "reconstruct no capture": ({}, ["reconstruct", "{d}", "--out", "{d}/r.json"], 2, r"capture\.json: capture file not found"),
    "reconstruct bad settings": ({"capture.json": _capture([{"name": "a", "width": 10, "height": 10, "fov": 30,
                                                             "to_world": EYE4, "image": "x.png"}]),
                                  "s.json": json.dumps({"no_such_setting": 1})},
                                 ["reconstruct", "{d}", "--out", "{d}/r.json", "--settings", "{d}/s.json"], 2,
                                 r"s\.json: no_such_setting: unknown setting"),
    "score-strands not strands": ({"a.json": GOOD_STRANDS, "b.json": "{\"version\": 7}"},
                                  ["score-strands", "{d}/a.json", "{d}/b.json"], 2, r"b\.json: version: 7 is not supported"),
    "export no input": ({"s.json": "[]"}, ["export", "--strands", "{d}/s.json", "--out", "{d}/x.usda"], 2,
                        r"s\.json: a strands file holds a JSON object"),
    "export out is a folder": ({"dir/x": "x"}, ["export", "--out", "{d}/dir"], 2, r"--out: .*dir: use one of \.json"),
    "export-dataset not a dataset": ({"x.txt": "x"}, ["export-dataset", "{d}", "--format", "coco", "--out", "{d}/o"],
                                     2, r"manifest"),
    "export-dataset bad format": ({}, ["export-dataset", "{d}", "--format", "voc", "--out", "{d}/o"], 2,
                                  r"--format: invalid choice: 'voc'"),
    "train-segmenter not a dataset": ({"x.txt": "x"}, ["train-segmenter", "--data", "{d}", "--out", "{d}/m.onnx"], 2,
                                      r"manifest"),
    "segment model not a model": ({"m.onnx": b"not onnx", "i.png": b"not png"},
                                  ["segment", "{d}/i.png", "--out", "{d}/o", "--model", "{d}/m.onnx"], 2,
                                  r"m\.onnx: not an ONNX model"),
    "segment image unreadable": ({"i.png": b"not png"}, ["segment", "{d}/i.png", "--out", "{d}/o"], 2, r"i\.png"),
    "eval-segmenter not a dataset": ({"x.txt": "x"}, ["eval-segmenter", "{d}/x.onnx", "{d}"], 2, r"x\.onnx: model file not found"),
    "edit bad params": ({"p.json": "{"}, ["edit", "--params", "{d}/p.json", "--no-browser", "--no-preview"], 2,
                        r"p\.json: not valid JSON"),
    "edit port out of range": ({}, ["edit", "--port", "70000", "--no-browser"], 2, r"--port: 70000 is outside"),
})


@pytest.mark.parametrize("name", sorted(CASES))
def test_bad_input_is_one_line_and_damages_nothing(name, tmp_path, capsys):
    files, argv, status, pattern = CASES[name]
    d = tmp_path / "in"
    d.mkdir()
    for fname, content in files.items():
        if isinstance(content, str):
            content = content.replace("{d}", str(d))
        _write(d, fname, content)
    before = _snapshot(d)
    code = main([a.replace("{d}", str(d)) for a in argv])
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == status, err
    assert "Traceback" not in err
    assert len(lines) == 1, err
    import re

    assert re.search(pattern, lines[0]), lines[0]
    assert _snapshot(d) == before, "a failing command changed files already written"


def test_verify_reports_rows_of_the_wrong_type_and_paths_outside_the_dataset(tmp_path, capsys):
    ds = tmp_path / "ds"
    ds.mkdir()
    (tmp_path / "secret").write_text("outside")
    rows = [{"index": "zero", "image": "images/0.png"},
            {"index": 1, "files": [1], "image": "a.png"},
            {"index": 2, "image": 5},
            {"index": 3, "image": "../secret", "matte": "/etc/passwd", "instances": "i.png", "depth": "d.exr",
             "meta": "m.json", "files": {}}]
    (ds / "manifest.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    before = _snapshot(tmp_path)
    assert main(["verify", str(ds)]) == 1
    out = capsys.readouterr().out
    assert "line 1: index: 'zero' is not a non-negative integer" in out
    assert "line 2: files: must be an object" in out
    assert "line 3: image: must be a file path" in out
    assert "index 3: image: '../secret' points outside" in out
    assert "index 3: matte: '/etc/passwd' is an absolute path" in out
    assert "Traceback" not in out
    assert _snapshot(tmp_path) == before


def test_an_unexpected_error_is_one_line_with_a_hint_and_debug_shows_the_traceback(monkeypatch, capsys, tmp_path):
    import lashgen.model.commands as model_commands

    def broken(args):
        raise KeyError("boom")

    monkeypatch.setattr(model_commands, "cmd_params", broken)
    assert main(["params", "default"]) == 3
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unexpected KeyError" in err[0] and "--debug" in err[0]
    with pytest.raises(KeyError):
        main(["--debug", "params", "default"])


# -- property-based: random bytes and random JSON never get past the readers as anything
#    but LashgenError

def _read_with(reader, path):
    try:
        reader(path)
    except LashgenError as e:
        assert "\n" not in str(e)


@settings(max_examples=60, deadline=None)
@given(data=st.binary(max_size=300), suffix=st.sampled_from([".json", ".ply", ".obj"]))
def test_random_bytes_are_refused_cleanly_by_every_strands_reader(tmp_path_factory, data, suffix):
    from lashgen.model import read_strands

    p = tmp_path_factory.mktemp("fuzz") / f"s{suffix}"
    p.write_bytes(data)
    _read_with(read_strands, p)


JSON = st.recursive(st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | st.text(max_size=5),
                    lambda children: st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=8), children,
                                                                                        max_size=4), max_leaves=20)


@settings(max_examples=80, deadline=None)
@given(doc=JSON, which=st.sampled_from(["params", "strands", "morphology", "synth config", "capture"]))
def test_random_json_is_refused_cleanly_by_every_json_reader(tmp_path_factory, doc, which):
    from lashgen.capture import Capture
    from lashgen.eye import load_eye
    from lashgen.model import load_params, read_strands
    from lashgen.synth.config import load_config

    d = tmp_path_factory.mktemp("fuzz")
    p = d / ("capture.json" if which == "capture" else "x.json")
    p.write_text(json.dumps(doc))
    reader = {"params": load_params, "strands": read_strands, "morphology": load_eye, "synth config": load_config,
              "capture": lambda path: Capture.read(path.parent).load_views()}[which]
    _read_with(reader, p)


@settings(max_examples=40, deadline=None)
@given(points=st.lists(st.lists(st.one_of(st.floats(), st.integers(), st.text(max_size=3), st.booleans()),
                                min_size=0, max_size=4), max_size=5))
def test_strand_points_are_real_numbers_or_refused(tmp_path_factory, points):
    from lashgen.model import read_strands

    p = tmp_path_factory.mktemp("fuzz") / "s.json"
    p.write_text(json.dumps(_strands(points)))
    try:
        strands = read_strands(p)
    except LashgenError:
        return
    pts = strands.lashes[0].points
    assert pts.dtype == np.float64 and np.isfinite(pts).all() and pts.shape[1] == 3
    assert all(isinstance(x, (int, float)) and not isinstance(x, bool) for row in points for x in row)


@pytest.fixture(scope="module")
def registered_eye(tmp_path_factory):
    d = tmp_path_factory.mktemp("eye")
    assert main(["eye", "--registered", "--out", str(d / "eye.obj")]) == 0
    return d / "eye.obj", json.loads((d / "eye.lashgen.json").read_text())


ANNOTATION_CASES = {
    "units_to_mm a string": (("units_to_mm",), "1", r"units_to_mm: must be a number.*found a string"),
    "units_to_mm a boolean": (("units_to_mm",), True, r"units_to_mm: must be a number.*found a boolean"),
    "units_to_mm negative": (("units_to_mm",), -1.0, r"units_to_mm: -1\.0 is outside the allowed range"),
    "eyeball_center strings": (("eyeball_center",), ["0", "0", "0"], r"eyeball_center: must be three numbers"),
    "eyeball_center short": (("eyeball_center",), [0, 0], r"eyeball_center: must be three numbers.*shape \(2,\)"),
    "eyeball_radius a string": (("eyeball_radius",), "12", r"eyeball_radius: must be a number"),
    "eyeball_radius too large": (("eyeball_radius",), 99, r"eyeball_radius: 99 is outside the allowed range \[5\.0, 20\.0\] mm"),
    "vertices a string": (("upper", "vertices"), "abc", r"upper\.vertices: must be a list of >= 3 vertex indices"),
    "vertices fractional": (("upper", "vertices"), [0.5, 1, 2], r"upper\.vertices: must be a list of >= 3"),
    "vertices out of range": (("upper", "vertices"), [0, 1, 10 ** 9], r"upper\.vertices: indices must be in"),
    "uv strings": (("lower", "uv"), [["a", "b"]], r"lower\.uv: must be one \[u, v\] per listed vertex"),
    "lid not an object": (("upper",), [1, 2], r"upper: must be an object"),
    "gaze zero": (("gaze",), [0, 0, 0], r"gaze: must be a non-zero"),
}


@pytest.mark.parametrize("name", sorted(ANNOTATION_CASES))
def test_bad_registered_eye_annotations_are_one_line(name, registered_eye, tmp_path, capsys):
    mesh, ann = registered_eye
    keys, value, pattern = ANNOTATION_CASES[name]
    import copy
    import re
    import shutil

    bad = copy.deepcopy(ann)
    target = bad
    for k in keys[:-1]:
        target = target[k]
    target[keys[-1]] = value
    shutil.copy(mesh, tmp_path / "eye.obj")
    (tmp_path / "eye.lashgen.json").write_text(json.dumps(bad))
    before = _snapshot(tmp_path)
    code = main(["sample", "--eye", str(tmp_path / "eye.obj"), "--out", str(tmp_path / "s.json")])
    lines = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert code == 2 and len(lines) == 1 and re.search(pattern, lines[0]), lines
    assert "eye.lashgen.json" in lines[0]
    assert _snapshot(tmp_path) == before
