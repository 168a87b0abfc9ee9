"""The command line: commands work on the built-in defaults; bad input is one line, exit 2."""

import json
import subprocess
import sys

import pytest

import numpy as np

from lashgen.cli import main
from lashgen.eye import Morphology, build_eye_region, default_eye, load_eye
from lashgen.model import default_params, default_prior, load_params, read_strands, sample_lashes


def test_params_default_prints_the_average_person(capsys):
    assert main(["params", "default"]) == 0
    d = json.loads(capsys.readouterr().out)
    p, ref = default_params().from_dict(d), default_params()
    for lid in ("upper", "lower"):
        assert np.allclose(p.lid(lid).mean, ref.lid(lid).mean, rtol=1e-5, atol=1e-6)
        assert np.allclose(p.lid(lid).density, ref.lid(lid).density, rtol=1e-5, atol=1e-6)


def test_params_random_is_the_seeds_person_and_check_reads_it(tmp_path, capsys):
    out = tmp_path / "p.json"
    assert main(["params", "random", "--seed", "4", "--out", str(out)]) == 0
    p, ref = load_params(out), default_prior().random_person(4)
    assert np.allclose(p.upper.mean, ref.upper.mean, rtol=1e-5, atol=1e-6)
    assert not np.allclose(p.upper.mean, default_params().upper.mean)
    assert main(["params", "check", str(out)]) == 0
    expected = f"{p.upper.count:.0f} upper, {p.lower.count:.0f} lower lashes expected"
    assert f"p.json: ok ({expected})" in capsys.readouterr().err
    d = json.loads(out.read_text())
    d["upper"]["length"]["mean"][0] = -1.0
    out.write_text(json.dumps(d))
    assert main(["params", "check", str(out)]) == 2
    assert "p.json: upper.length.mean[0]: -1 is outside" in capsys.readouterr().err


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


def roots_on(region, strands):
    """Distance (mm) of each strand's first point to its lid's implantation area."""
    d = []
    for lid in ("upper", "lower"):
        roots = np.array([s.points[0] for s in strands.lashes if s.eyelid == lid])
        d.append(region.implantation_area(lid).closest(roots)[2])
    return np.concatenate(d)


def test_sample_on_another_eye(tmp_path):
    eye = tmp_path / "eye.json"
    eye.write_text(json.dumps({"version": 1, "side": "right", "aperture": "half-closed"}))
    out = tmp_path / "l.json"
    assert main(["sample", "--eye", str(eye), "--out", str(out)]) == 0
    region = build_eye_region(Morphology(side="right", aperture=0.5))
    lashes = read_strands(out)
    assert len(lashes) == 215 and roots_on(region, lashes).max() < 1e-4  # rooted on the file's eye
    # a right eye: the lashes are the left eye's, mirrored in x, on a half-closed lid
    left = sample_lashes(default_params(), default_eye(), 0)
    right_x = np.array([s.points[0, 0] for s in lashes.lashes])
    assert np.corrcoef(np.sort(right_x), np.sort(-left.roots[:, 0]))[0, 1] > 0.99


def test_eye_export_round_trip(tmp_path):
    out = tmp_path / "eye.obj"
    assert main(["eye", "--registered", "--out", str(out)]) == 0
    loaded = load_eye(out)  # the mesh and its eye.lashgen.json annotation
    assert main(["sample", "--eye", str(out), "--out", str(tmp_path / "s.json")]) == 0
    exported, direct = read_strands(tmp_path / "s.json"), sample_lashes(default_params(), default_eye(), 0)
    assert roots_on(loaded, exported).max() < 1e-4  # float32 files
    roots = np.array([s.points[0] for s in exported.lashes])
    assert np.abs(roots - direct.roots).max() < 1e-3  # the same lashes as on the built-in eye


def test_bad_input_is_one_line_and_exit_2(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"version": 1, "upper": {}, "lower": {}}))
    r = subprocess.run([sys.executable, "-m", "lashgen.cli", "sample", "--params", str(bad), "--out",
                        str(tmp_path / "x.json")], capture_output=True, text=True)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("lashgen: error: ") and "bad.json" in lines[0]
    assert not (tmp_path / "x.json").exists()
