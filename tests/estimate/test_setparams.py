"""Lash-set parameters from fitted lashes (lashgen/estimate/setparams.py): the estimators on
their own, and the round trip P -> sampled strands -> fit -> P'.

Round-trip tolerances are tied to each control point's sampling error, computed from the
lashes actually drawn (``profile_standard_errors``, ``density_standard_errors``):
profiles must lie within 4 standard errors, the density of its smoothed expectation
(the paper's KDE flattens peaks by design; ``smoothed_density``).
"""

import numpy as np
import pytest
from scipy import stats

from lashgen.estimate.lashfit import fit_lashes
from lashgen.estimate.prepare import prepare_strands
from lashgen.estimate.setparams import (a1_inverse, density_standard_errors, estimate_params, fit_density,
                                   gaussian_profiles, hat_basis, kde_density, profile_standard_errors,
                                   smoothed_density, truncated_sd_ratio, untruncate_sd, von_mises_profiles)
from lashgen.model import Strands, default_prior, sample_lashes
from lashgen.model.params import INDEX, LIDS
from lashgen.model.profiles import evaluate, integral, inverse_cdf

SEEDS = (0, 1, 2)


@pytest.fixture(scope="module")
def round_trips(eye, people):
    """(truth, lashes, fit, estimate, report) for each person and seed, clean strands."""
    out = []
    for person, truth in enumerate(people):
        for seed in SEEDS:
            lashes = sample_lashes(truth, eye, 10 * person + seed)
            fit = fit_lashes(prepare_strands(Strands.from_lashset(lashes, samples=16), eye), eye)
            est, rep = estimate_params(fit)
            out.append((truth, lashes, fit, est, rep))
    return out


def test_kde_integrates_to_the_count_with_reflected_corners():
    u = np.random.default_rng(0).uniform(0, 1, 150) ** 2  # crowded at the inner corner
    x = np.linspace(0, 1, 4001)
    d = kde_density(u, x)
    assert np.trapezoid(d, x) == pytest.approx(150, rel=2e-3)  # no mass lost at u = 0 or 1
    assert kde_density(u, x, scale=1.0).max() < d.max() / 100


def test_density_fit_counts_exactly_and_is_non_negative():
    u = np.random.default_rng(1).beta(3, 2, 77)
    c = fit_density(u)
    assert integral(c) == pytest.approx(77) and (c >= 0).all()
    assert integral(fit_density(u, sets=2)) == pytest.approx(38.5)
    assert np.allclose(fit_density(np.empty(0)), 0.0)


def test_a1_inverse():
    from scipy.special import i0e, i1e

    kappa = np.array([0.05, 0.5, 2.0, 10.0, 80.0, 2000.0])
    assert np.allclose(a1_inverse(i1e(kappa) / i0e(kappa)), kappa, rtol=1e-6)


def test_gaussian_and_von_mises_estimators_on_known_profiles():
    """Values drawn directly from known profiles (no fit): within 4 standard errors."""
    rng = np.random.default_rng(2)
    u = rng.uniform(0, 1, 3000)
    mean, sd = np.array([5.0, 6.0, 7.5, 8.0, 7.0, 6.0]), np.array([0.5, 0.8, 1.0, 1.0, 1.2, 0.9])
    x = rng.normal(evaluate(mean, u), evaluate(sd, u))
    m, s = gaussian_profiles(u, x, np.zeros(6), np.ones(6), prior_weight=0.0)
    se_m, _ = profile_standard_errors(u, evaluate(sd, u))
    assert (np.abs(m - mean) < 4 * se_m).all()
    assert np.allclose(s, sd, rtol=0.12)
    # von Mises, kappa^-1/2 spread (degrees), near +-180 so that many draws wrap round
    mu, sig = np.array([140.0, 150.0, 160.0, 165.0, 170.0, 172.0]), np.array([8.0, 10.0, 12, 15, 20, 25])
    k = 1.0 / np.radians(evaluate(sig, u)) ** 2
    a = np.degrees(stats.vonmises.rvs(k, loc=np.radians(evaluate(mu, u)), random_state=rng))
    a = (a + 180) % 360 - 180
    assert (a < -150).mean() > 0.05
    m, s = von_mises_profiles(u, a, np.zeros(6), np.full(6, 10.0), prior_weight=0.0)
    se_m, _ = profile_standard_errors(u, evaluate(sig, u))
    assert (np.abs(m - mu) < 4 * se_m).all()
    assert np.allclose(s, sig, rtol=0.15)


def test_untruncation_recovers_the_spread():
    rng = np.random.default_rng(3)
    for sigma, half in ((1.0, 2.0), (1.0, 2.75), (2.0, 6.0)):
        x = stats.truncnorm.rvs(-half / sigma, half / sigma, scale=sigma, size=200000, random_state=rng)
        assert x.std() / sigma == pytest.approx(truncated_sd_ratio(half / sigma), rel=5e-3)
        assert untruncate_sd(x.std(), half) == pytest.approx(sigma, rel=0.01)
    assert untruncate_sd(1.0, 1.0) == 1.0  # range narrower than +- 1.5 sd: left alone


def test_round_trip_profiles_within_sampling_error(round_trips):
    checked = set()
    for truth, lashes, fit, est, rep in round_trips:
        for li, lid in enumerate(LIDS):
            a, b = truth.lid(lid), est.lid(lid)
            sel = lashes.eyelid == li
            u = lashes.u[sel]
            tol = 4 * density_standard_errors(a.density, sel.sum()) + 0.02 * a.density.max()
            assert (np.abs(b.density - smoothed_density(a.density, sel.sum())) < tol).all(), lid
            assert integral(b.density) == pytest.approx(sel.sum())
            for name in ("length", "curvature", "v", "yaw", "pitch", "roll"):
                i = INDEX[name]
                sd_u = evaluate(a.std[i], u)
                se_mean, se_sd = profile_standard_errors(u, sd_u)
                # + the ridge towards the average person (0.5 lash) and the range's
                # truncation, both at most ~1 sd at a control point with a few lashes
                allow = 0.5 * a.std[i] / (1.0 + hat_basis(u).sum(axis=0))
                knots = slice(1, 5) if name == "v" else slice(None)  # v: clamped at the corners
                dm = np.abs(b.mean[i] - a.mean[i])
                if name in ("yaw", "pitch", "roll"):
                    dm = np.abs((b.mean[i] - a.mean[i] + 180) % 360 - 180)
                assert (dm < 4 * se_mean + allow)[knots].all(), (lid, name, "mean", dm, se_mean)
                ds = np.abs(b.std[i] - a.std[i])
                assert (ds < 4 * se_sd + 0.06 * a.std[i] + allow)[knots].all(), (lid, name, "std", ds, se_sd)
            lo, hi = default_prior().ranges(lid)
            for name in ("thickness", "albedo_r", "eumelanin"):
                i = INDEX[name]
                n = sel.sum()
                # where P's mean sits within 2 sd of the prior's range, truncation shapes
                # the sample (random persons are clamped into the range): not comparable
                if ((a.mean[i] - lo[i]) < 2 * a.std[i]).any() or ((hi[i] - a.mean[i]) < 2 * a.std[i]).any():
                    continue
                assert (np.abs(b.mean[i] - a.mean[i]) < 4 * a.std[i] / np.sqrt(n)).all(), (lid, name)
                assert (np.abs(b.std[i] - a.std[i]) < 4 * a.std[i] / np.sqrt(2 * n) + 0.06 * a.std[i]).all()
                checked.add(name)
    assert checked == {"thickness", "albedo_r", "eumelanin"}


def test_round_trip_has_no_bias_on_the_average_person(round_trips, people):
    """Pooled over seeds, the default person's interior profiles come back unbiased."""
    z = {}
    for truth, lashes, fit, est, rep in round_trips[: len(SEEDS)]:
        for li, lid in enumerate(LIDS):
            u = lashes.u[lashes.eyelid == li]
            for name in ("length", "curvature", "yaw", "pitch", "roll"):
                i = INDEX[name]
                se, _ = profile_standard_errors(u, evaluate(truth.lid(lid).std[i], u))
                z.setdefault((lid, name), []).append((est.lid(lid).mean[i] - truth.lid(lid).mean[i]) / se)
    for key, v in z.items():
        assert (np.abs(np.mean(v, axis=0)) < 3.0 / np.sqrt(len(SEEDS)) + 0.5).all(), key


def test_sets_sampled_from_the_estimate_look_like_the_truth(eye, round_trips):
    """Two-sample KS tests per lid and parameter: a set drawn from P' against one drawn
    from P (different seeds, the size of the set P' came from)."""
    p_values = []
    for j, (truth, lashes, fit, est, rep) in enumerate(round_trips):
        x, y = sample_lashes(truth, eye, 1000 + j), sample_lashes(est, eye, 2000 + j)
        assert abs(len(x) - len(y)) <= 1
        for li in range(2):
            for name in ("u", "v", "length", "curvature", "yaw", "pitch", "roll"):
                p_values.append(stats.ks_2samp(getattr(x, name)[x.eyelid == li], getattr(y, name)[y.eyelid == li]).pvalue)
            p_values.append(stats.ks_2samp(x.thickness[x.eyelid == li, 0], y.thickness[y.eyelid == li, 0]).pvalue)
    p_values = np.array(p_values)
    assert p_values.min() > 1e-3, p_values.min()
    assert np.mean(p_values < 0.05) < 0.15  # 5 % expected by chance


def test_geometry_only_strands_fall_back_to_the_prior_and_say_so(eye, lashes, params):
    fit = fit_lashes(prepare_strands(Strands.from_lashset(lashes, appearance=False), eye), eye)
    est, rep = estimate_params(fit)
    for lid in LIDS:
        assert set(rep[lid]["fallback"]) == {"thickness", "albedo_r", "albedo_g", "albedo_b", "eumelanin",
                                             "pheomelanin"}
        assert "radius" in rep[lid]["fallback"]["thickness"]
        for name in rep[lid]["fallback"]:
            i = INDEX[name]
            assert np.array_equal(est.lid(lid).mean[i], params.lid(lid).mean[i])
            assert np.array_equal(est.lid(lid).std[i], params.lid(lid).std[i])
        assert "length" in rep[lid]["estimated"]


def test_a_lid_with_too_few_lashes_keeps_the_prior(eye, lashes, params):
    keep = (lashes.eyelid == 0) | (np.cumsum(lashes.eyelid == 1) <= 3)
    few = lashes.subset(keep)
    fit = fit_lashes(prepare_strands(Strands.from_lashset(few), eye), eye)
    est, rep = estimate_params(fit)
    assert rep["lower"]["lashes"] == 3 and "length" in rep["lower"]["fallback"]
    assert np.array_equal(est.lower.mean, params.lower.mean)
    assert integral(est.lower.density) == pytest.approx(3.0)
    assert not rep["upper"]["fallback"]


def test_estimated_files_are_valid_and_round_trip(tmp_path, round_trips):
    from lashgen.model import load_params, save_params

    est = round_trips[-1][3]
    save_params(est, tmp_path / "p.json")
    back = load_params(tmp_path / "p.json")
    assert np.allclose(back.upper.mean, est.upper.mean, rtol=1e-5, atol=1e-9)


def test_standard_errors_match_monte_carlo():
    rng = np.random.default_rng(5)
    mean, sd = np.array([5.0, 6.0, 7.5, 8.0, 7.0, 6.0]), np.array([0.5, 0.8, 1.0, 1.0, 1.2, 0.9])
    density = np.array([70.0, 156, 180, 180, 156, 86])
    means, spreads, dens = [], [], []
    for _ in range(300):
        u = inverse_cdf(density, rng.uniform(0, 1, 150))
        x = rng.normal(evaluate(mean, u), evaluate(sd, u))
        m, s = gaussian_profiles(u, x, mean, sd, prior_weight=0.0)
        means.append(m)
        spreads.append(s)
        dens.append(fit_density(u))
    u = inverse_cdf(density, (np.arange(150) + 0.5) / 150)
    se_m, se_s = profile_standard_errors(u, evaluate(sd, u))
    assert np.allclose(np.std(means, axis=0), se_m, rtol=0.2)
    assert np.allclose(np.std(spreads, axis=0), se_s, rtol=0.3)  # the corners: ~10 lashes, sqrt of a noisy fit
    se_d = density_standard_errors(density, 150)
    assert np.allclose(np.std(dens, axis=0), se_d, rtol=0.25)


def test_noisy_strands_do_not_widen_the_spreads(eye, params):
    """With 0.05 mm noise the fit's per-lash errors (roll: several degrees on barely
    curled lashes) would add to the spreads; estimate_params takes them off."""
    from lashgen.estimate.synthetic import defective_strands

    corrected, naive = [], []
    for seed in range(3):
        lashes = sample_lashes(params, eye, 40 + seed)
        fit = fit_lashes(prepare_strands(defective_strands(lashes, seed, noise=0.05)[0], eye), eye)
        corrected.append(estimate_params(fit)[0])
        naive.append(estimate_params(fit, measurement_error=False)[0])
    for name in ("roll", "yaw", "curvature"):
        i = INDEX[name]
        truth = params.upper.std[i].mean()
        ours = np.mean([p.upper.std[i][1:5].mean() for p in corrected])
        plain = np.mean([p.upper.std[i][1:5].mean() for p in naive])
        assert ours == pytest.approx(truth, rel=0.15), (name, ours, truth)
        assert plain > ours
    i = INDEX["roll"]
    assert np.mean([p.upper.std[i][1:5].mean() for p in naive]) > 1.2 * params.upper.std[i].mean()
