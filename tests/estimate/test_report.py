"""The per-lash fit report and reading it back (lashgen/estimate/report.py)."""

import json

import numpy as np
import pytest

from lashgen.errors import LashgenError
from lashgen.estimate.lashfit import THETA, fit_strands
from lashgen.estimate.report import fit_from_report, read_fit_report, report_dict
from lashgen.model import Strand, Strands


@pytest.fixture(scope="module")
def fit(eye, lashes):
    st = Strands.from_lashset(lashes, samples=12)
    st.lashes.append(Strand("upper", np.ones((1, 3))))  # skipped: one point
    return fit_strands(st, eye)


def test_report_round_trip(tmp_path, fit):
    rep = report_dict(fit, strands="s.json", params="p.json", timing={"fit": 0.1})
    assert rep["summary"]["fitted"] == len(fit) and rep["summary"]["skipped"] == 1
    assert rep["skipped"][0]["index"] == len(fit) and "at least 2" in rep["skipped"][0]["reason"]
    path = tmp_path / "r.json"
    path.write_text(json.dumps(rep))
    back = read_fit_report(path)
    for name in THETA + ("rms", "root_gap"):
        assert np.allclose(getattr(back, name), getattr(fit, name), rtol=1e-5, atol=1e-9), name
    assert np.array_equal(back.eyelid, fit.eyelid) and np.array_equal(back.index, fit.index)
    assert np.allclose(back.thickness, fit.thickness, rtol=1e-4)
    assert np.allclose(back.theta_sd, fit.theta_sd, rtol=1e-3, atol=1e-12)
    assert back.n_input == fit.n_input and back.skipped == fit.skipped


def test_bad_reports_are_one_line_errors(fit):
    rep = report_dict(fit)
    with pytest.raises(LashgenError, match="not a lashgen fit report"):
        fit_from_report({"kind": "x"}, source="r.json")
    broken = json.loads(json.dumps(rep))
    broken["lashes"]["length"] = broken["lashes"]["length"][:-1]
    with pytest.raises(LashgenError, match="lashes.length: must be a list"):
        fit_from_report(broken, source="r.json")
    broken = json.loads(json.dumps(rep))
    broken["lashes"]["eyelid"][0] = "middle"
    with pytest.raises(LashgenError, match="'middle' is not one of upper, lower"):
        fit_from_report(broken, source="r.json")
