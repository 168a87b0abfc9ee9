"""The model-fitting CLI (lashgen/estimate/commands.py), end to end through lashgen.cli.main:
fit-model, calibrate, stats, transfer, resample, and bad input as one-line errors."""

import json

import numpy as np
import pytest

from lashgen.cli import main
from lashgen.estimate.report import read_fit_report
from lashgen.model import load_params, load_prior, read_strands
from lashgen.model.profiles import integral


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    assert main(["sample", "--out", str(d / "s0.json"), "--seed", "0"]) == 0
    assert main(["params", "random", "--seed", "4", "--out", str(d / "r4.json")]) == 0
    assert main(["sample", "--params", str(d / "r4.json"), "--seed", "1", "--out", str(d / "s1.ply")]) == 0
    (d / "eyeB.json").write_text(json.dumps({"fissure_width": 30.0, "canthal_tilt": 8.0, "side": "right"}))
    return d


def run(args, capsys):
    code = main([str(a) for a in args])
    out = capsys.readouterr()
    return code, out.err


def test_fit_model_writes_params_and_report(work, capsys):
    code, err = run(["fit-model", "--strands", work / "s0.json", "--out", work / "p0.json"], capsys)
    assert code == 0 and "215 of 215 strands fitted" in err
    assert "from the prior" not in err  # JSON strands carry radii and colours: nothing falls back
    params = load_params(work / "p0.json")
    assert integral(params.upper.density) == pytest.approx(150, abs=0.01)
    rep = json.loads((work / "p0.report.json").read_text())
    assert rep["summary"]["fitted"] == 215 and rep["set_params"]["upper"]["estimated"][0] == "density"
    assert len(read_fit_report(work / "p0.report.json")) == 215
    # PLY polylines: radii only -> colours from the prior, said on stderr
    code, err = run(["fit-model", "--strands", work / "s1.ply", "--out", work / "p1.json",
                     "--report", work / "rep1.json"], capsys)
    assert code == 0 and (work / "rep1.json").exists()
    assert "from the prior's average person" in err and "no per-point albedo" in err


def test_calibrate_from_params_strands_and_reports(work, capsys):
    test_fit_model_writes_params_and_report(work, capsys)
    code, err = run(["calibrate", "--params", work / "p0.json", work / "p1.json", "--out", work / "prior.json"],
                    capsys)
    assert code == 0 and "2 subject(s)" in err
    prior = load_prior(work / "prior.json")
    assert prior.subjects == 2
    code, err = run(["calibrate", "--strands", work / "s0.json", work / "s1.ply", "--fits", work / "rep1.json",
                     "--out", work / "prior3.json"], capsys)
    assert code == 0 and load_prior(work / "prior3.json").subjects == 3
    # the calibrated prior is usable by the other commands
    code, _ = run(["fit-model", "--strands", work / "s0.json", "--out", work / "pp.json", "--prior",
                   work / "prior.json"], capsys)
    assert code == 0


def test_stats_writes_figure_and_csv(work, capsys):
    test_fit_model_writes_params_and_report(work, capsys)
    code, err = run(["stats", "--fits", work / "p0.report.json", work / "rep1.json", "--out", work / "fig"], capsys)
    assert code == 0
    for ext in ("png", "pdf", "csv"):
        assert (work / f"fig.{ext}").stat().st_size > 1000
    lines = (work / "fig.csv").read_text().splitlines()
    n = sum(len(read_fit_report(work / r)) for r in ("p0.report.json", "rep1.json"))
    assert lines[0].startswith("subject,eyelid,u,v,length") and len(lines) == 1 + n
    assert lines[1].startswith("p0,")


def test_transfer_and_resample(work, capsys):
    code, err = run(["transfer", "--strands", work / "s0.json", "--to-eye", work / "eyeB.json",
                     "--out", work / "t.json"], capsys)
    assert code == 0 and "the fitted lashes, 215 lashes" in err
    a, b = read_strands(work / "s0.json"), read_strands(work / "t.json")
    assert len(a) == len(b)
    assert b.lashes[0].params["length"] == pytest.approx(a.lashes[0].params["length"], rel=1e-5)
    assert np.sign(b.lashes[0].points[-1, 0] - b.lashes[0].points[0, 0]) != 0
    code, err = run(["transfer", "--strands", work / "s0.json", "--to-eye", work / "eyeB.json", "--out",
                     work / "t2.ply", "--mode", "sample", "--seed", "3", "--params-out", work / "tp.json"], capsys)
    assert code == 0 and (work / "tp.json").exists() and len(read_strands(work / "t2.ply")) == 215
    code, err = run(["resample", "--strands", work / "s0.json", "--seeds", "1", "2", "--out-dir", work / "rs",
                     "--format", "obj"], capsys)
    assert code == 0
    one, two = read_strands(work / "rs" / "s0_seed1.obj"), read_strands(work / "rs" / "s0_seed2.obj")
    assert len(one) == len(two) == 215 and not np.allclose(one.lashes[0].points, two.lashes[0].points)
    assert (work / "rs" / "params.json").exists()


def one_line_error(code, err):
    lines = err.strip().splitlines()
    return code == 2 and len(lines) == 1 and lines[0].startswith("lashgen: error: ")


def test_bad_input_is_one_line(work, capsys):
    empty = work / "empty.json"
    empty.write_text(json.dumps({"version": 1, "units": "mm", "lashes": []}))
    code, err = run(["fit-model", "--strands", empty, "--out", work / "x.json"], capsys)
    assert one_line_error(code, err) and "no strands to fit" in err
    # NaN in a PLY is refused like NaN in JSON (it used to be skipped silently)
    ply = (work / "s1.ply").read_text().splitlines()
    start = ply.index("end_header") + 1
    ply[start] = "nan " + ply[start].split(" ", 1)[1]
    (work / "nan.ply").write_text("\n".join(ply) + "\n")
    code, err = run(["fit-model", "--strands", work / "nan.ply", "--out", work / "x.json", "--report",
                     work / "xr.json"], capsys)
    assert one_line_error(code, err) and f"line {start + 1}: element 'vertex' holds a non-finite number" in err
    assert not (work / "x.json").exists() and not (work / "xr.json").exists()
    nan_json = json.loads((work / "s0.json").read_text())
    text = json.dumps(nan_json).replace(str(nan_json["lashes"][0]["points"][0][0]), "NaN", 1)
    (work / "nan.json").write_text(text)
    code, err = run(["fit-model", "--strands", work / "nan.json", "--out", work / "x.json"], capsys)
    assert one_line_error(code, err) and "NaN is not a number JSON allows" in err
    # single-point strands only: nothing to fit
    single = {"version": 1, "units": "mm", "lashes": [{"eyelid": "upper", "points": [[0, 0, 12]]}] * 3}
    (work / "single.json").write_text(json.dumps(single))
    code, err = run(["fit-model", "--strands", work / "single.json", "--out", work / "x.json"], capsys)
    assert one_line_error(code, err) and "none of the 3 strands can be fitted" in err and "at least 2" in err
    # strands far from the eye (cm read as mm)
    far = json.loads((work / "s0.json").read_text())
    far["lashes"] = [{"eyelid": d["eyelid"], "points": (np.array(d["points"]) * 10).tolist()} for d in far["lashes"][:5]]
    (work / "far.json").write_text(json.dumps(far))
    code, err = run(["fit-model", "--strands", work / "far.json", "--out", work / "x.json"], capsys)
    assert one_line_error(code, err) and "implantation area" in err
    for args in (["fit-model", "--strands", work / "missing.json", "--out", work / "x.json"],
                 ["fit-model", "--strands", work / "s0.json", "--out", work / "x.json", "--fit-points", "2"],
                 ["calibrate", "--out", work / "x.json"],
                 ["stats", "--out", work / "x"],
                 ["calibrate", "--strands", work / "s0.json", work / "s1.ply", "--eye", work / "eyeB.json",
                  work / "eyeB.json", work / "eyeB.json", "--out", work / "x.json"],
                 ["resample", "--strands", work / "s0.json", "--seeds", "-1", "--out-dir", work / "x"]):
        code, err = run(args, capsys)
        assert one_line_error(code, err), (args, err)


def test_fit_on_a_registered_eye_mesh(work, capsys):
    """--eye as a registered mesh (OBJ + <stem>.lashgen.json), as for a scanned subject."""
    assert main(["eye", "--registered", "--out", str(work / "scan.obj")]) == 0
    code, err = run(["fit-model", "--strands", work / "s0.json", "--eye", work / "scan.obj", "--out",
                     work / "scan_params.json"], capsys)
    assert code == 0 and "215 of 215 strands fitted" in err
    rep = json.loads((work / "scan_params.report.json").read_text())
    assert rep["summary"]["rms_mm"]["p95"] < 1e-3
