"""``lashgen export``: USD with the eye, strands conversion, one source only."""

import pytest

from lashgen.cli import main
from lashgen.model import read_strands

pxr = pytest.importorskip("pxr", reason="usd-core is not installed (pip install usd-core)")


def test_export_samples_a_params_file_into_usd_with_the_eye(tmp_path, capsys):
    out = tmp_path / "lashes.usda"
    assert main(["export", "--params", "default", "--seed", "2", "--out", str(out)]) == 0
    assert "and the eye region" in capsys.readouterr().err
    text = out.read_text()
    assert "metersPerUnit = 0.001" in text and 'upAxis = "Y"' in text and "def Mesh \"skin\"" in text
    assert len(read_strands(out)) > 150


def test_export_converts_a_strands_file(tmp_path):
    src = tmp_path / "s.json"
    assert main(["sample", "--out", str(src), "--seed", "1"]) == 0
    out = tmp_path / "s.usd"
    assert main(["export", "--strands", str(src), "--out", str(out)]) == 0
    a, b = read_strands(src), read_strands(out)
    assert len(a) == len(b) and [s.eyelid for s in a.lashes] == [s.eyelid for s in b.lashes]


def test_export_needs_exactly_one_source(tmp_path, capsys):
    assert main(["export", "--out", str(tmp_path / "x.usd")]) == 2
    assert "exactly one of --params" in capsys.readouterr().err
    assert main(["export", "--params", "default", "--out", str(tmp_path / "x.abc")]) == 2
