"""Lash-set parameters from fitted lashes (lashgen/fit/setparams.py): the estimators on
their own, and the round trip P -> sampled strands -> fit -> P'.

Round-trip tolerances are tied to each control point's sampling error, computed from the
lashes actually drawn: for a least-squares profile with hat basis B through n values of
sd sigma(u), the control points' covariance is (B'B)^-1 B' diag(sigma^2) B (B'B)^-1
(squared centred values have variance 2 sigma^4: the spread's error); the density's
is that of the KDE fit of n roots. Profiles must lie within 4 such standard errors.
"""

import numpy as np
import pytest
from scipy import stats

from lashgen.fit.lashfit import fit_lashes
from lashgen.fit.prepare import prepare_strands
from lashgen.fit.setparams import (BANDWIDTH, _reflected_kernel, a1_inverse, estimate_params, fit_density,
                                   gaussian_profiles, hat_basis, kde_density, truncated_sd_ratio, untruncate_sd,
                                   von_mises_profiles)
from lashgen.model import Strands, default_prior, sample_lashes
from lashgen.model.params import INDEX, LIDS
from lashgen.model.profiles import evaluate, integral, inverse_cdf

SEEDS = (0, 1, 2)


def profile_se(u, sigma):
    """Standard errors (p,) of least-squares control points and of the spread profile,
    for values of sd sigma (n,) at u (n,)."""
    b = hat_basis(u)
    inv = np.linalg.inv(b.T @ b + 1e-9 * np.eye(b.shape[1]))
    se_mean = np.sqrt(np.einsum("ij,nj,n,nk,ik->i", inv, b, sigma ** 2, b, inv))
    se_var = np.sqrt(np.einsum("ij,nj,n,nk,ik->i", inv, b, 2 * sigma ** 4, b, inv))
    sd_knots = np.sqrt(np.maximum(inv @ (b.T @ sigma ** 2), 1e-12))
    return se_mean, se_var / (2 * sd_knots)


def density_se(density, count):
    """Standard errors (p,) of the KDE-fitted density control points for `count` roots
    drawn from `density` (delta method over a fine grid of root positions)."""
    grid = np.linspace(0, 1, 201)
    hats = hat_basis(grid)
    t = np.linspace(0, 1, 2001)
    g = np.linalg.pinv(hats) @ _reflected_kernel(grid, t, BANDWIDTH)  # (p, T): one root's share
    f = evaluate(density, t)
    f = f / f.sum()
    var = (f * g ** 2).sum(axis=1) - (f * g).sum(axis=1) ** 2
    return np.sqrt(count * var)


def expected_density(density, count):
    """What the KDE fit gives on average (its smoothing included): the fit to a perfectly
    spread sample of 4000 roots."""
    u = inverse_cdf(density, (np.arange(4000) + 0.5) / 4000)
    return fit_density(u, sets=4000 / count)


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
    se_m, _ = profile_se(u, evaluate(sd, u))
    assert (np.abs(m - mean) < 4 * se_m).all()
    assert np.allclose(s, sd, rtol=0.12)
    # von Mises, kappa^-1/2 spread (degrees), near +-180 so that many draws wrap round
    mu, sig = np.array([140.0, 150.0, 160.0, 165.0, 170.0, 172.0]), np.array([8.0, 10.0, 12, 15, 20, 25])
    k = 1.0 / np.radians(evaluate(sig, u)) ** 2
    a = np.degrees(stats.vonmises.rvs(k, loc=np.radians(evaluate(mu, u)), random_state=rng))
    a = (a + 180) % 360 - 180
    assert (a < -150).mean() > 0.05
    m, s = von_mises_profiles(u, a, np.zeros(6), np.full(6, 10.0), prior_weight=0.0)
    se_m, _ = profile_se(u, evaluate(sig, u))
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
            tol = 4 * density_se(a.density, sel.sum()) + 0.02 * a.density.max()
            assert (np.abs(b.density - expected_density(a.density, sel.sum())) < tol).all(), lid
            assert integral(b.density) == pytest.approx(sel.sum())
            for name in ("length", "curvature", "v", "yaw", "pitch", "roll"):
                i = INDEX[name]
                sd_u = evaluate(a.std[i], u)
                se_mean, se_sd = profile_se(u, sd_u)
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
                se, _ = profile_se(u, evaluate(truth.lid(lid).std[i], u))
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
