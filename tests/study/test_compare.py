"""The study's scores on parameter sets whose answer is known (no renders)."""

import numpy as np
import pytest

from lashgen.model import default_prior
from lashgen.model.params import INDEX
from lashgen.study.compare import (losing_stage, person_errors, prior_comparison, prior_counts, semantic_values,
                                   stage_losses)


@pytest.fixture(scope="module")
def people():
    prior = default_prior()
    rng = np.random.default_rng(4)
    return prior, [prior.random_person(rng) for _ in range(24)]


def _scaled(params, name, factor):
    out = params.copy()
    for lid in ("upper", "lower"):
        out.lid(lid).mean[INDEX[name]] *= factor
    return out


def test_semantic_values_are_the_profiles_integral_and_weighted_means(people):
    _, ps = people
    p = ps[0].copy()
    p.upper.mean[INDEX["length"]] = 9.0
    v = semantic_values(p, "upper")
    assert v["length"] == pytest.approx(9.0)
    assert v["count"] == pytest.approx(float(np.trapezoid(p.upper.density, dx=0.2)))


def test_a_perfect_fit_recovers_every_profile_and_a_short_one_is_a_miss(people):
    prior, ps = people
    same = prior_comparison(prior, ps, ps, rng=np.random.default_rng(0), resamples=500)
    for lid in same.values():
        for e in lid.values():
            assert e["status"] == "recovered" and np.allclose(e["difference"], 0)
    short = prior_comparison(prior, ps, [_scaled(p, "length", 0.7) for p in ps], rng=np.random.default_rng(0),
                             resamples=500)
    e = short["upper"]["length"]
    assert e["status"] == "missed" and e["points_outside"] == 6
    assert np.all(np.array(e["difference_band"][1]) < 0)  # the whole band below 0: a bias
    assert e["largest_miss_relative"] > 0.15
    assert short["upper"]["curvature"]["status"] == "recovered"


def test_profiles_from_the_prior_or_never_measured_count_neither_way(people):
    prior, ps = people
    fallbacks = [{"lower": {"length"}}] + [{} for _ in ps[1:]]
    out = prior_comparison(prior, ps, ps, rng=np.random.default_rng(0), resamples=200, fallbacks=fallbacks,
                           unmeasured=("albedo_r",))
    assert out["lower"]["length"]["status"] == "from prior" and out["lower"]["length"]["from_prior"] == 1
    assert out["upper"]["albedo_r"]["status"] == "unmeasured"
    assert prior_counts(out) == (26 - 3, 0, 3)


def test_the_stage_that_loses_a_quantity_is_named():
    def person(recon, fit):
        stages = {"truth": {"count": 100, "length": 8.0}, "reconstruct": {"count": recon, "length": 7.9},
                  "appearance": {}, "fit": {"count": fit, "length": 7.8}, "model": {"count": fit, "length": 7.8}}
        return {"upper": stages, "lower": stages}

    losses = stage_losses([person(50, 48), person(60, 57), person(55, 52)])
    assert losses["upper"]["count"]["reconstruct"] == pytest.approx(0.55)
    stage, ratio = losing_stage(losses["upper"]["count"])
    assert stage == "reconstruct" and ratio == pytest.approx(0.55)


def test_person_targets_hold_within_their_limits():
    v = {lid: {"truth": {"count": 100, "length": 8.0, "curvature": 10.0, "radius": 0.04, "eumelanin": 4.0},
               "model": {"count": 90, "length": 8.5, "curvature": 13.0, "radius": 0.04, "eumelanin": 3.0}}
         for lid in ("upper", "lower")}
    errors, met = person_errors(v)
    assert errors["upper"]["count"] == pytest.approx(-0.1) and errors["upper"]["eumelanin"] == pytest.approx(-0.25)
    assert met["upper"] == {"count": True, "length": True, "curvature": False}
    # a lid whose length came from the prior says nothing about the fit
    errors, met = person_errors(v, {"lower": {"length"}})
    assert errors["lower"]["length"] is None and not met["lower"]["length"] and met["upper"]["length"]
