"""The appearance fit's accuracy against the truth (slow): ``lashgen capture`` renders a small
diffuse capture, ``lashgen fit-appearance`` fits it through the command line with the
photos' own inpainted backgrounds, and each lash's fitted radius and albedo are scored
against ``truth.json`` (which the fit never reads), as tools/bench_fit_appearance.py does.

Run with ``python -m pytest -m slow tests/appearance/test_accuracy.py``.
"""

import json

import numpy as np
import pytest

from lashgen.capture import Capture, strands_in_views
from lashgen.cli import main
from lashgen.model import read_strands

pytestmark = pytest.mark.slow

VIEWS = ["cam05", "cam06"]


@pytest.fixture(scope="module")
def fitted(tmp_path_factory):
    d = tmp_path_factory.mktemp("accuracy")
    cap = d / "cap"
    assert main(["capture", "--out", str(cap), "--seed", "1", "--resolution", "640x480", "--spp", "16",
                 "--lash-model", "diffuse", "--views", *VIEWS, "--repeats"]) == 0
    out = d / "fit.json"
    assert main(["fit-appearance", str(cap), "--out", str(out), "--model", "diffuse", "--iterations", "30",
                 "--spp", "4", "--pixel-fraction", "0.5", "--edge-samples", "100", "--shadow-updates", "2",
                 "--quiet"]) == 0
    return cap, out


def scores(cap, out):
    """(lashes seen, relative radius error, absolute albedo error) per lash seen by a view:
    each lash's mean over its points, as tools/bench_fit_appearance.py scores them."""
    truth, fit = read_strands(cap / "truth.json"), read_strands(out)
    assert len(truth) == len(fit)
    capture = Capture.read(cap)
    pts = np.stack([s.points for s in truth.lashes])
    seen = strands_in_views(pts, capture.views).any(axis=0)
    r_true = np.array([s.radius.mean() for s in truth.lashes])
    r_fit = np.array([s.radius.mean() for s in fit.lashes])
    a_true = np.array([s.albedo.mean(axis=0) for s in truth.lashes])
    a_fit = np.array([s.albedo.mean(axis=0) for s in fit.lashes])
    radius_err = np.abs(r_fit - r_true) / r_true
    albedo_err = np.abs(a_fit - a_true).mean(axis=1)
    return seen, radius_err[seen], albedo_err[seen]


def test_fitted_radius_and_albedo_match_the_truth(fitted):
    cap, out = fitted
    seen, radius_err, albedo_err = scores(cap, out)
    assert seen.sum() > 100
    # this capture (640x480, 2 views, 30 iterations at 4 spp, 216 lashes, all seen) measured
    # radius error 8.9 % / 22.4 %, 10.5 % / 25.4 % and (after the fit's rewrite) 10.1 % / 24.7 %
    # (median / p90) in three runs (renders are not bit-reproducible, so runs differ), albedo
    # error 0.019-0.020 median (absolute
    # linear RGB; the start, 0.02 mm and 0.1, is 26 % and 0.080 off): bounds ~1.25x the
    # worse run. docs/fit-appearance.md's targets (10 % / 25 %) hold at 1024x768 and above.
    assert np.median(radius_err) < 0.13 and np.percentile(radius_err, 90) < 0.32
    assert np.median(albedo_err) < 0.03


def test_fit_beats_its_starting_point_and_reports_it(fitted):
    """The fit moves every lash from the start (0.02 mm, albedo 0.1) towards the truth, and
    its report's loss falls."""
    cap, out = fitted
    truth = read_strands(cap / "truth.json")
    _, radius_err, albedo_err = scores(cap, out)
    r_true = np.array([s.radius.mean() for s in truth.lashes])
    a_true = np.array([s.albedo.mean() for s in truth.lashes])
    start_radius_err = np.median(np.abs(0.02 - r_true) / r_true)
    start_albedo_err = np.median(np.abs(0.1 - a_true))
    assert np.median(radius_err) < 0.5 * start_radius_err
    assert np.median(albedo_err) < 0.5 * start_albedo_err
    report = json.loads(out.with_suffix(".report.json").read_text())
    history = [h["loss"] for h in report["history"]]
    assert len(history) == 30 and history[-1] < 0.85 * history[0]  # measured 0.79x
