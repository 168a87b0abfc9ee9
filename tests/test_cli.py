"""The command line: commands work on the built-in defaults; bad input is one line, exit 2."""

import json
import subprocess
import sys

import pytest

from lashgen.cli import main
from lashgen.model import read_strands


def test_params_default_prints_a_valid_parameter_file(capsys):
    assert main(["params", "default"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["version"] == 1 and set(d) == {"version", "upper", "lower"}


def test_params_random_and_check(tmp_path, capsys):
    out = tmp_path / "p.json"
    assert main(["params", "random", "--seed", "4", "--out", str(out)]) == 0
    assert main(["params", "check", str(out)]) == 0
    assert "ok" in capsys.readouterr().err


@pytest.mark.parametrize("ext", ["json", "ply", "obj"])
def test_sample_writes_strands(tmp_path, ext):
    out = tmp_path / f"lashes.{ext}"
    assert main(["sample", "--seed", "3", "--out", str(out)]) == 0
    assert len(read_strands(out)) == 215


def test_sample_is_deterministic(tmp_path):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    main(["sample", "--seed", "3", "--out", str(a)])
    main(["sample", "--seed", "3", "--out", str(b)])
    assert a.read_bytes() == b.read_bytes()


def test_sample_on_another_eye(tmp_path):
    eye = tmp_path / "eye.json"
    eye.write_text(json.dumps({"version": 1, "side": "right", "aperture": "half-closed"}))
    out = tmp_path / "l.json"
    assert main(["sample", "--eye", str(eye), "--out", str(out)]) == 0
    mean_x = sum(p[0] for s in read_strands(out).lashes for p in s.points) / (215 * 16)
    assert abs(mean_x) < 5


def test_eye_export_round_trip(tmp_path):
    out = tmp_path / "eye.obj"
    assert main(["eye", "--registered", "--out", str(out)]) == 0
    assert (tmp_path / "eye.lashgen.json").exists()
    assert main(["sample", "--eye", str(out), "--out", str(tmp_path / "s.json")]) == 0


def test_bad_input_is_one_line_and_exit_2(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"version": 1, "upper": {}, "lower": {}}))
    r = subprocess.run([sys.executable, "-m", "lashgen.cli", "sample", "--params", str(bad), "--out",
                        str(tmp_path / "x.json")], capture_output=True, text=True)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("lashgen: error: ") and "bad.json" in lines[0]
    assert not (tmp_path / "x.json").exists()
