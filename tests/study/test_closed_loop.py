"""``lashgen study closed-loop`` on two people at a tiny size: the report, the resume after a
stage cut short, refused settings. Accuracy is the benchmark's business (docs/study.md)."""

import json
import os
from pathlib import Path
import shutil
import signal
import subprocess
import sys
import time

import pytest

from lashgen.errors import LashgenError
from lashgen.study.closed_loop import STAGES, StudySettings, done_path, run_study

# 4 views at 192x144 with the truth mattes and no cross-view check (it keeps next to nothing at this
# size): lashes enough to reconstruct and fit; no Adam steps, so every stage is deterministic and a
# resumed study must give the same files
NO_CHECK = Path(__file__).with_name("no_view_check.json")
TINY = StudySettings(resolution=(192, 144), spp=2, views=4, masks="truth", fit_iterations=0, bootstrap=200,
                     reconstruct_settings=str(NO_CHECK))
ARGS = ["--resolution", "192x144", "--spp", "2", "--views", "4", "--masks", "truth", "--fit-iterations", "0",
        "--bootstrap", "200", "--reconstruct-settings", str(NO_CHECK), "--quiet"]
RESULTS = ("recovered_prior.json", "truth_prior.json", "people/p001/params.json", "people/p001/appearance.json",
           "people/p001/strands.json")


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("study") / "s"
    report = run_study(out, 2, TINY, quiet=True)
    return out, report


def _without_cost(path):
    report = json.loads(Path(path).read_text())
    report.pop("cost")
    return report


def test_the_study_writes_its_report_priors_and_figure(study):
    out, report = study
    assert report["finished"] == 2 and report["stopped"] == {}
    for name in ("study.json", "generating_prior.json", "recovered_prior.json", "truth_prior.json", "report.json",
                 "report.md", "profiles.png"):
        assert (out / name).stat().st_size > 0, name
    for lid in ("upper", "lower"):
        assert set(report["prior"][lid]) >= {"density", "length", "curvature", "thickness", "eumelanin"}
        entry = report["prior"][lid]["length"]
        lo, hi = entry["fitted_band"]
        assert all(a <= m <= b for a, m, b in zip(lo, entry["fitted"], hi))
        # the hair model fits no albedo: those profiles are not counted either way
        assert report["prior"][lid]["albedo_g"]["status"] == "unmeasured"
        assert 0 <= report["stage_losses"][lid]["count"]["reconstruct"] <= 1.5
    assert report["stage_losses"]["upper"]["count"]["reconstruct"] > 0  # some of the upper row, even at this size
    person = report["per_person"]["p000"]
    assert person["values"]["upper"]["truth"]["count"] > 20
    assert set(person["errors"]["upper"]) == {"count", "length", "curvature", "radius", "eumelanin"}
    for stage in STAGES:
        assert report["cost"][stage]["people"] == 2 and report["cost"][stage]["median_s"] >= 0
    text = (out / "report.md").read_text()
    assert "## Where each quantity goes" in text and "| upper | count |" in text


def test_a_stage_cut_short_is_run_again_and_gives_the_same_files(study, tmp_path):
    out, _ = study
    again = tmp_path / "again"
    shutil.copytree(out, again)
    for stage in ("reconstruct", "appearance", "model"):  # p001 stopped in reconstruct, a partial file left
        done_path(again / "people" / "p001", stage).unlink()
    (again / "people" / "p001" / "strands.json").write_text("{ half written")
    run_study(again, 2, TINY, quiet=True)
    for name in RESULTS:
        assert (again / name).read_bytes() == (out / name).read_bytes(), name
    assert _without_cost(again / "report.json") == _without_cost(out / "report.json")


def test_other_settings_are_refused_and_a_smaller_n_reports_the_first_people(study, tmp_path):
    out, _ = study
    with pytest.raises(LashgenError, match=r"study\.json: this folder holds a study with other settings \(spp"):
        run_study(out, 2, StudySettings(**{**TINY.__dict__, "spp": 4}), quiet=True)
    small = tmp_path / "one"
    shutil.copytree(out, small)
    report = run_study(small, 1, TINY, quiet=True)  # the first person's report, nothing recomputed
    assert report["finished"] == 1 and list(report["per_person"]) == ["p000"]


def test_person_i_is_the_same_whatever_n_and_a_larger_n_adds_people(study, tmp_path):
    out, _ = study
    grown = tmp_path / "grown"
    run_study(grown, 1, TINY, quiet=True)
    for name in ("true_params.json", "params.json", "strands.json"):
        assert (grown / "people" / "p000" / name).read_bytes() == (out / "people" / "p000" / name).read_bytes()
    report = run_study(grown, 2, TINY, quiet=True)
    assert report["people"] == 2 and (grown / "people" / "p001" / "params.json").read_bytes() == \
        (out / "people" / "p001" / "params.json").read_bytes()


def test_a_person_whose_reconstruction_finds_nothing_is_reported_and_the_rest_go_on(study, tmp_path):
    out, _ = study
    broken = tmp_path / "broken"
    shutil.copytree(out, broken)
    pdir = broken / "people" / "p001"
    for stage in ("appearance", "model"):
        done_path(pdir, stage).unlink()
    (pdir / "strands.json").write_text(json.dumps({"version": 1, "lashes": []}))
    report = run_study(broken, 2, TINY, quiet=True)
    assert report["finished"] == 1
    assert report["stopped"]["p001"] == {"stage": "appearance", "error": "reconstruct found no lashes to fit"}
    assert json.loads(done_path(pdir, "model").read_text())["skipped"].startswith("an earlier stage failed")


@pytest.mark.slow
def test_a_study_killed_anywhere_continues_to_the_same_result(study, tmp_path):
    out, _ = study
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    killed = tmp_path / "killed"
    for wait_for in ("people/p000/done/reconstruct.json", "people/p001/done/capture.json"):
        proc = subprocess.Popen([sys.executable, "-m", "lashgen", "study", "closed-loop", "--n", "2", "--out",
                                 str(killed), *ARGS], env=env, stderr=subprocess.DEVNULL)
        while not (killed / wait_for).exists() and proc.poll() is None:
            time.sleep(0.05)
        time.sleep(0.5)  # into the next stage
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    subprocess.run([sys.executable, "-m", "lashgen", "study", "closed-loop", "--n", "2", "--out", str(killed),
                    *ARGS], env=env, check=True)
    for name in RESULTS:
        assert (killed / name).read_bytes() == (out / name).read_bytes(), name
