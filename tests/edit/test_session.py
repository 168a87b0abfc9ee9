import subprocess
import sys

import numpy as np
import pytest

from lashgen.edit.session import SAMPLES, EditError, EditSession, from_b64
from lashgen.fileio import write_json
from lashgen.model import default_params, place_on_eye, sample_lashes


def points(session, lid):
    g = session.geometry()["lids"][lid]
    return from_b64(g["points"], "<f4").reshape(g["count"], SAMPLES, 3)


@pytest.fixture
def session():
    return EditSession()


def test_the_default_session_is_the_default_person_on_the_default_eye(session):
    lashes = sample_lashes(default_params(), None, 0)
    state = session.state()
    assert state["counts"] == {"upper": int(lashes.lid_mask("upper").sum()), "lower": int(lashes.lid_mask("lower").sum())}
    pts, _ = lashes.curves(SAMPLES)
    np.testing.assert_allclose(points(session, "upper"), pts[lashes.lid_mask("upper")], atol=1e-5)


def test_an_out_of_range_value_is_refused_and_the_state_kept(session):
    before = session.params.to_dict()
    lo, hi = session.ranges("upper", "length", "mean")
    with pytest.raises(EditError) as err:
        session.set_points("upper", "length", "mean", {3: hi[3] + 1.0})
    assert err.value.field == "upper.length.mean.3"
    assert "calibrated range" in str(err.value) and "mm" in str(err.value)
    for bad in (None, "abc", float("nan"), True):
        with pytest.raises(EditError):
            session.set_points("upper", "length", "mean", {3: bad})
    assert session.params.to_dict() == before and session.version == 0 and not session.undo_stack


def test_raising_the_density_adds_lashes_and_leaves_a_lash_at_every_earlier_root(session):
    """The roots are drawn from the density's inverse CDF with the same variates, so raising
    the density at one point adds lashes and shifts the others along the lid by a fraction of
    a millimetre: every earlier root still has a lash within 0.5 mm."""
    from scipy.spatial import cKDTree

    n0 = session.state()["counts"]["upper"]
    old = points(session, "upper")
    _, hi = session.ranges("upper", "density")
    session.set_points("upper", "density", "mean", {2: hi[2]})
    n1 = session.state()["counts"]["upper"]
    assert n1 > n0
    new = points(session, "upper")
    assert new.shape == (n1, SAMPLES, 3)
    gap, _ = cKDTree(new[:, 0]).query(old[:, 0])
    assert gap.max() < 0.5  # mm
    assert session.state()["expected"]["upper"] == pytest.approx(session.params.upper.count, abs=0.01)


def test_a_longer_mean_length_moves_the_tips_outwards(session):
    lashes0 = session.lashes()
    up = lashes0.lid_mask("upper")
    tips0 = points(session, "upper")[:, -1]
    roots = points(session, "upper")[:, 0]
    _, hi = session.ranges("upper", "length", "mean")
    session.set_points("upper", "length", "mean", {4: hi[4]})
    tips1 = points(session, "upper")[:, -1]
    np.testing.assert_allclose(points(session, "upper")[:, 0], roots, atol=1e-6)  # roots stay
    near = np.abs(lashes0.u[up] - 0.8) < 0.05  # control point 4 sits at u = 0.8
    grown = np.linalg.norm(tips1 - roots, axis=1) - np.linalg.norm(tips0 - roots, axis=1)
    assert near.sum() > 5 and (grown[near] > 0.5).all()


def test_a_drag_is_one_undo_step_and_redo_restores_it(session):
    start = session.params.to_dict()
    lo, hi = session.ranges("lower", "curvature", "std")
    for x in np.linspace(lo[1], hi[1], 5):
        session.set_points("lower", "curvature", "std", {1: float(x)}, gesture="drag-1")
    session.set_seed(4)
    assert len(session.undo_stack) == 2
    session.undo()
    assert session.seed == 0 and session.params.lower.std[1, 1] == pytest.approx(hi[1])
    session.undo()
    assert session.params.to_dict() == start
    with pytest.raises(EditError):
        session.undo()
    session.redo()
    assert session.params.lower.std[1, 1] == pytest.approx(hi[1])


def test_loading_a_parameter_file_validates_it_as_params_check_does(session):
    data = default_params().to_dict()
    data["upper"]["length"]["mean"][2] = 99.0
    with pytest.raises(EditError, match=r"mine.json: upper.length.mean\[2\]: 99 is outside \[0.2, 25\]"):
        session.set_params(data, source="mine.json")
    data["upper"]["length"]["mean"][2] = 8.0
    session.set_params(data, source="mine.json")
    assert session.params.to_dict() == data


def test_morphology_rebuilds_the_eye_and_keeps_the_lash_parameters(session):
    before = session.lashes()
    session.set_morphology({"fissure_width": 30.0})
    after = session.lashes()
    assert session.eye_version == 1 and session.state()["morphology"]["fissure_width"] == 30.0
    np.testing.assert_array_equal(after.u, before.u)
    assert np.abs(after.roots - before.roots).max() > 0.5
    with pytest.raises(EditError, match="fissure_width"):
        session.set_morphology({"fissure_width": 80.0})
    session.undo()
    assert session.eye_version == 2 and session.state()["morphology"]["fissure_width"] == 27.1


def test_transfer_puts_the_same_lashes_on_another_eye(session, tmp_path):
    path = tmp_path / "eye.json"
    write_json(path, {"version": 1, "fissure_width": 24.0, "canthal_tilt": 9.0, "side": "right"})
    before = session.lashes()
    session.transfer(str(path))
    expected = place_on_eye(before, session.eye)
    np.testing.assert_allclose(session.lashes().roots, expected.roots, atol=1e-9)
    np.testing.assert_allclose(session.lashes().length, before.length)
    with pytest.raises(EditError, match="not found"):
        session.transfer(str(tmp_path / "missing.json"))
    assert session.state()["eye_source"] == str(path)


def test_the_editor_state_is_renderer_free():
    code = ("import sys, lashgen.edit.session, lashgen.edit.server, lashgen.edit.commands; "
            "s = lashgen.edit.session.EditSession(); s.geometry(); s.eye_payload(); "
            "print('mitsuba' in sys.modules or 'drjit' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"
