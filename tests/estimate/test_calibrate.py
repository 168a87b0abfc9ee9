"""Population prior from many subjects (lashgen/estimate/calibrate.py)."""

import numpy as np
import pytest

from lashgen.errors import LashgenError
from lashgen.estimate.calibrate import calibrate, summary
from lashgen.model import Prior, default_params, default_prior, load_prior
from lashgen.model.params import INDEX, LIDS


@pytest.fixture(scope="module")
def subjects():
    prior = default_prior()
    return [prior.random_person(s) for s in range(40)]


def test_fields_are_the_population_statistics(subjects):
    prior = calibrate(subjects)
    assert prior.subjects == 40
    for lid in LIDS:
        m = np.stack([p.lid(lid).mean for p in subjects])
        s = np.stack([p.lid(lid).std for p in subjects])
        d = np.stack([p.lid(lid).density for p in subjects])
        pr = prior.profiles[lid]
        assert np.allclose(pr["mean"], m.mean(axis=0))
        assert np.allclose(pr["subject_sd"], m.std(axis=0, ddof=1))
        assert np.allclose(pr["spread"], s.mean(axis=0))
        assert np.allclose(pr["spread_sd"], s.std(axis=0, ddof=1))
        # law of total variance: pooled sd of all lashes of all subjects
        assert np.allclose(pr["sd"] ** 2, (s ** 2).mean(axis=0) + m.var(axis=0, ddof=1))
        assert np.allclose(prior.density[lid]["mean"], d.mean(axis=0))
        lo, hi = prior.ranges(lid)
        i = INDEX["length"]
        assert np.allclose(lo[i], pr["mean"][i] - 2 * pr["sd"][i]) and np.allclose(hi[i], pr["mean"][i] + 2 * pr["sd"][i])


def test_pooled_sd_matches_pooled_lashes(eye, subjects):
    """sd is the sd of every lash of every subject around the population mean."""
    from lashgen.model import sample_lashes
    from lashgen.model.profiles import evaluate

    people = subjects[:12]
    prior = calibrate(people)
    # sample without truncation (a prior with 10x wider ranges), so pooled lashes follow
    # the law of total variance exactly
    base = default_prior()
    wide = Prior(base.density, {lid: {**base.profiles[lid], "sd": 10 * base.profiles[lid]["sd"]} for lid in LIDS})
    sets = [sample_lashes(p, eye, i, prior=wide) for i, p in enumerate(people)]
    i = INDEX["length"]
    u = np.concatenate([s.u[s.eyelid == 0] for s in sets])
    x = np.concatenate([s.length[s.eyelid == 0] for s in sets])
    resid = x - evaluate(prior.profiles["upper"]["mean"][i], u)
    expected = np.sqrt(np.mean(evaluate(prior.profiles["upper"]["sd"][i], u) ** 2))
    assert resid.std() == pytest.approx(expected, rel=0.08)  # 12 subjects: ~ +- 20 % on subject_sd


def test_written_prior_loads_and_drives_sampling(tmp_path, eye, subjects):
    from lashgen.fileio import atomic_write_text, pretty_json
    from lashgen.model import sample_lashes

    prior = calibrate(subjects, source="test")
    path = tmp_path / "prior.json"
    atomic_write_text(path, pretty_json(prior.to_dict()))
    back = load_prior(path)
    assert back.subjects == 40 and back.source == "test"
    for lid in LIDS:
        for f in ("mean", "sd", "spread", "subject_sd", "spread_sd"):
            assert np.allclose(back.profiles[lid][f], prior.profiles[lid][f], rtol=1e-5, atol=1e-9)
    person = back.random_person(3)  # the calibrated prior works as the random prior
    lashes = sample_lashes(person, eye, 0, prior=back)
    assert len(lashes) > 50


def test_one_subject_has_no_between_subject_spread():
    p = default_params()
    prior = calibrate([p, p.copy()])
    for lid in LIDS:
        assert np.allclose(prior.profiles[lid]["subject_sd"], 0) and np.allclose(prior.profiles[lid]["spread_sd"], 0)
        assert np.allclose(prior.profiles[lid]["sd"], p.lid(lid).std)
    single = calibrate([p])
    assert single.subjects == 1 and np.allclose(single.profiles["upper"]["sd"], p.upper.std)
    assert summary(single)["upper"]["lashes"] == pytest.approx(150, abs=0.1)


def test_no_subjects_is_an_error():
    with pytest.raises(LashgenError, match="no parameter sets"):
        calibrate([])
