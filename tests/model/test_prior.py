"""The population prior: ranges, the random person, the prior file."""

import numpy as np
import pytest

from lashgen.errors import LashgenError
from lashgen.model import default_prior
from lashgen.model.params import INDEX, LIDS, validate
from lashgen.model.prior import Prior, melanin_to_albedo
from lashgen.model.profiles import integral


def test_default_params_sit_inside_the_calibrated_ranges():
    prior = default_prior()
    p = prior.default_params()
    for lid in LIDS:
        lo, hi = prior.ranges(lid)
        assert (p.lid(lid).mean >= lo).all() and (p.lid(lid).mean <= hi).all()


def test_default_reflects_the_published_figures():
    p = default_prior().default_params()
    # counts: upper ~150 (review 90-160, 0.5 mm spacing in 2-3 rows), lower ~65
    assert integral(p.upper.density) == pytest.approx(150)
    assert integral(p.lower.density) == pytest.approx(65)
    # Appendix A: upper longer than lower everywhere, longest upper lashes outside of the
    # middle, lower lashes more curved and about 2x at the outer corner
    lu, ll = p.upper.mean[INDEX["length"]], p.lower.mean[INDEX["length"]]
    assert (lu > ll).all() and np.argmax(lu) >= 3 and 1 <= np.argmax(ll) <= 4
    cu, cl = p.upper.mean[INDEX["curvature"]], p.lower.mean[INDEX["curvature"]]
    assert (cl > cu).all() and cl[-1] / cu[-1] == pytest.approx(2.0, rel=0.1)
    # Kikuchi: mean upper length 7.3-7.5 mm
    assert 7.0 < np.mean(lu) < 7.6
    # outer upper lashes: larger yaw, lower pitch
    yaw, pitch = p.upper.mean[INDEX["yaw"]], p.upper.mean[INDEX["pitch"]]
    assert yaw[-1] > yaw[0] and pitch[-1] < pitch[0]


def test_random_people_vary_and_stay_in_range():
    prior = default_prior()
    people = [prior.random_person(np.random.default_rng(i)) for i in range(30)]
    lengths = np.array([p.upper.mean[INDEX["length"]].mean() for p in people])
    counts = np.array([integral(p.upper.density) for p in people])
    assert lengths.std() > 0.4 and counts.std() > 15
    for p in people:
        validate(p)
        for lid in LIDS:
            lo, hi = prior.ranges(lid)
            assert (p.lid(lid).mean >= lo - 1e-9).all() and (p.lid(lid).mean <= hi + 1e-9).all()
    again = prior.random_person(np.random.default_rng(3))
    assert np.array_equal(again.upper.mean, people[3].upper.mean)


def test_random_person_colour_models_agree():
    p = default_prior().random_person(5)
    eu, pheo = p.upper.mean[INDEX["eumelanin"]], p.upper.mean[INDEX["pheomelanin"]]
    alb = np.stack([p.upper.mean[INDEX[c]] for c in ("albedo_r", "albedo_g", "albedo_b")], axis=1)
    assert np.allclose(alb, melanin_to_albedo(eu, pheo))


def test_more_melanin_is_darker():
    a = melanin_to_albedo(np.array([0.5, 2.0, 8.0]), np.zeros(3))
    assert (np.diff(a, axis=0) < 0).all()
    assert (a[:, 0] > a[:, 2]).all()  # eumelanin absorbs blue most: brown, not grey


def test_prior_file_round_trip_and_errors():
    prior = default_prior()
    d = prior.to_dict()
    back = Prior.from_dict(d)
    for lid in LIDS:
        for f in ("mean", "sd", "spread"):
            assert np.allclose(back.profiles[lid][f], prior.profiles[lid][f], rtol=1e-5)
    d["upper"]["length"]["sd"][0] = -1.0
    with pytest.raises(LashgenError, match=r"prior.json: upper.length.sd\[0\]: must be >= 0"):
        Prior.from_dict(d, source="prior.json")
    with pytest.raises(LashgenError, match="not a lashgen prior file"):
        Prior.from_dict({"version": 1}, source="prior.json")


def test_default_prior_and_params_are_not_shared_mutable_state():
    from lashgen.model import default_params
    from lashgen.model.prior import builtin_prior

    ref = builtin_prior()
    a = default_prior()
    a.profiles["upper"]["mean"] = a.profiles["upper"]["mean"] + 100.0
    a.density["lower"] = {"mean": np.zeros(6), "subject_sd": np.zeros(6)}
    a.subjects = 7
    with pytest.raises(ValueError, match="read-only"):
        a.profiles["lower"]["sd"][0, 0] = 0.0
    b = default_prior()
    assert b is not a and b.subjects == 0
    for lid in LIDS:
        for f in ref.profiles[lid]:
            assert np.array_equal(b.profiles[lid][f], ref.profiles[lid][f])
        assert np.array_equal(b.density[lid]["mean"], ref.density[lid]["mean"])
    # default parameters are a new, writable object every time
    p = default_params()
    p.upper.mean[INDEX["length"]] += 3.0
    p.lower.density[:] = 0.0
    q = default_params()
    assert np.array_equal(q.upper.mean, ref.default_params().upper.mean)
    assert np.array_equal(q.lower.density, ref.default_params().lower.density)
