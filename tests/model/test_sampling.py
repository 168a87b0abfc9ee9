"""Sampling a lash set: counts, positions, sampled statistics against their profiles,
truncation, determinism and stability under edits (sections 4.2, 5.4)."""

import numpy as np
import pytest
from scipy import stats

from lashgen.eye import default_eye
from lashgen.model import default_params, default_prior, sample_lashes
from lashgen.model.params import INDEX, LIDS, PARAMS
from lashgen.model.profiles import evaluate, integral

SEEDS = range(40)


def flat_params(count=200.0, **profiles):
    """Default params with constant profiles (mean, std) for the named parameters."""
    p = default_params()
    for lid in LIDS:
        lp = p.lid(lid)
        lp.density[:] = count
        for name, (mean, std) in profiles.items():
            lp.mean[INDEX[name]] = mean
            lp.std[INDEX[name]] = std
    return p


def pooled(params, seeds=SEEDS, lid="upper"):
    sets = [sample_lashes(params, default_eye(), s) for s in seeds]
    return [s.subset(s.lid_mask(lid)) for s in sets]


def test_lash_count_is_the_density_integral():
    p = default_params()
    s = sample_lashes(p, default_eye(), 0)
    for lid in LIDS:
        assert s.lid_mask(lid).sum() == round(integral(p.lid(lid).density))
    p.upper.density *= 0.5
    assert sample_lashes(p, default_eye(), 0).lid_mask("upper").sum() == round(integral(p.upper.density))


def test_root_positions_follow_the_density():
    p = default_params()
    for lid in LIDS:
        u = np.concatenate([s.u for s in pooled(p, lid=lid)])
        d = p.lid(lid).density
        x = np.linspace(0, 1, 2001)
        pdf = evaluate(d, x)
        cdf = np.concatenate([[0], np.cumsum((pdf[1:] + pdf[:-1]) / 2 * np.diff(x))])
        cdf /= cdf[-1]
        # KS test against the profile's CDF (u is clamped onto the mesh, within 1e-3)
        res = stats.kstest(u, lambda t: np.interp(t, x, cdf))
        assert res.pvalue > 1e-3, (lid, res)


def ranges_at(lashes, name, lid="upper"):
    """Calibrated range [lo, hi] at each lash's u (the prior's profiles, interpolated)."""
    lo, hi = default_prior().ranges(lid)
    return evaluate(lo[INDEX[name]], lashes.u), evaluate(hi[INDEX[name]], lashes.u)


def pit_gaussian(lashes, name, mean, std):
    """Probability integral transform of each value under its truncated normal."""
    a, b = ranges_at(lashes, name)
    x = getattr(lashes, name)
    fa, fb, fx = (stats.norm.cdf((t - mean) / std) for t in (a, b, x))
    return (fx - fa) / (fb - fa)


def pit_vonmises(lashes, name, mean, std):
    a, b = ranges_at(lashes, name)
    vm = stats.vonmises(1.0 / np.radians(std) ** 2, loc=np.radians(mean))
    fa, fb, fx = (vm.cdf(np.radians(t)) for t in (a, b, getattr(lashes, name)))
    return (fx - fa) / (fb - fa)


@pytest.mark.parametrize("name,mean,std", [("length", 7.0, 0.8), ("curvature", 8.0, 2.0), ("v", 1.0, 0.1)])
def test_gaussian_parameters_match_their_profiles(name, mean, std):
    lashes = pooled(flat_params(**{name: (mean, std)}))
    if name == "v":  # v is clamped onto the narrow corners of the margin: test the middle
        lashes = [s.subset((s.u > 0.2) & (s.u < 0.8)) for s in lashes]
    x = np.concatenate([getattr(s, name) for s in lashes])
    # each value, mapped through its own truncated normal CDF, must be uniform (KS)
    pit = np.concatenate([pit_gaussian(s, name, mean, std) for s in lashes])
    assert stats.kstest(pit, "uniform").pvalue > 1e-3
    # mean within 4 standard errors and sd within 5 % of the truncated mixture's
    a, b = (np.concatenate(r) for r in zip(*(ranges_at(s, name) for s in lashes)))
    tn = stats.truncnorm((a - mean) / std, (b - mean) / std, loc=mean, scale=std)
    m_i, v_i = tn.mean(), tn.var()
    sd = np.sqrt(v_i.mean() + m_i.var())
    assert abs(x.mean() - m_i.mean()) < 4 * sd / np.sqrt(len(x))
    assert x.std() == pytest.approx(sd, rel=0.05)


@pytest.mark.parametrize("name,mean,std", [("yaw", 10.0, 8.0), ("pitch", 0.0, 12.0), ("roll", -5.0, 20.0)])
def test_angles_follow_von_mises_with_spread_kappa_to_minus_half(name, mean, std):
    lashes = pooled(flat_params(**{name: (mean, std)}))
    pit = np.concatenate([pit_vonmises(s, name, mean, std) for s in lashes])
    assert stats.kstest(pit, "uniform").pvalue > 1e-3
    for s in lashes:
        a, b = ranges_at(s, name)
        x = getattr(s, name)
        assert ((x >= a - 1e-9) & (x <= b + 1e-9)).all()


def test_von_mises_is_not_a_normal():
    """With a wide spread the sampled angles are von Mises, measurably not normal."""
    name, mean, std = "roll", 0.0, 20.0
    lashes = pooled(flat_params(**{name: (mean, std)}))
    pit_n = np.concatenate([pit_gaussian(s, name, mean, std) for s in lashes])
    pit_v = np.concatenate([pit_vonmises(s, name, mean, std) for s in lashes])
    assert stats.kstest(pit_v, "uniform").statistic < stats.kstest(pit_n, "uniform").statistic


def test_profiles_along_u_are_followed():
    p = default_params()
    lashes = pooled(p)
    u = np.concatenate([s.u for s in lashes])
    length = np.concatenate([s.length for s in lashes])
    for lo_u, hi_u in [(0.0, 0.2), (0.4, 0.6), (0.8, 1.0)]:
        sel = (u >= lo_u) & (u < hi_u)
        expected = evaluate(p.upper.mean[INDEX["length"]], u[sel]).mean()
        se = p.upper.std[INDEX["length"]].max() / np.sqrt(sel.sum())
        assert abs(length[sel].mean() - expected) < 5 * se + 0.05  # + truncation effect


def test_thickness_and_colour_profiles_run_along_the_lash():
    p = default_params()
    s = pooled(p, seeds=range(10))
    th = np.concatenate([x.thickness for x in s])  # (n, 6)
    # each lash keeps the profile's shape (one score per lash), so its mean is the profile
    assert np.allclose(th.mean(axis=0), p.upper.mean[INDEX["thickness"]], rtol=0.03)
    assert (np.diff(th, axis=1) <= 1e-12).all()  # the default profile tapers root -> tip
    alb = np.concatenate([x.albedo for x in s])
    assert alb.shape[1:] == (6, 3)
    assert np.allclose(alb.mean(axis=0)[:, 0], p.upper.mean[INDEX["albedo_r"]], rtol=0.03)


def test_values_stay_in_the_calibrated_range():
    prior = default_prior()
    p = flat_params(length=(30.0, 5.0), curvature=(-80.0, 1.0))  # far outside the range
    s = sample_lashes(p, default_eye(), 0)
    for lid in LIDS:
        lo, hi = prior.ranges(lid)
        sub = s.subset(s.lid_mask(lid))
        for name in ("length", "curvature"):
            x = getattr(sub, name)
            a, b = evaluate(lo[INDEX[name]], sub.u), evaluate(hi[INDEX[name]], sub.u)
            assert (x >= a - 1e-9).all() and (x <= b + 1e-9).all()
    assert np.isfinite(s.roots).all()


def test_same_seed_same_lashes_other_seed_other_lashes():
    p = default_params()
    a, b, c = (sample_lashes(p, default_eye(), s) for s in (7, 7, 8))
    assert np.array_equal(a.roots, b.roots) and np.array_equal(a.thickness, b.thickness)
    assert not np.allclose(a.length, c.length)


def test_small_edit_moves_lashes_smoothly():
    p = default_params()
    q = p.with_profile("upper", "length", p.upper.mean[INDEX["length"]] + [0, 0, 0, 0, 0.1, 0.2])
    a, b = (sample_lashes(x, default_eye(), 3) for x in (p, q))
    up = a.lid_mask("upper")
    dl = b.length[up] - a.length[up]
    assert (dl >= -1e-12).all() and dl.max() <= 0.2 + 1e-9  # nobody jumps
    assert np.array_equal(a.u, b.u) and np.array_equal(a.yaw, b.yaw)  # the rest is untouched
    # a small density edit adds one lash at the end and keeps the others in place
    q = p.copy()
    q.upper.density = q.upper.density * (151.0 / 150.0)
    c = sample_lashes(q, default_eye(), 3)
    assert c.lid_mask("upper").sum() == 151
    cu = c.subset(c.lid_mask("upper"))
    au = a.subset(up)
    assert np.abs(cu.u[:150] - au.u).max() < 0.01
    assert np.abs(cu.length[:150] - au.length).max() < 0.05


def test_editing_one_lid_leaves_the_other_alone():
    p = default_params()
    q = p.with_profile("lower", "curvature", p.lower.mean[INDEX["curvature"]] * 1.2)
    a, b = (sample_lashes(x, default_eye(), 11) for x in (p, q))
    up = a.lid_mask("upper")
    assert np.array_equal(a.roots[up], b.roots[up]) and np.array_equal(a.curvature[up], b.curvature[up])
    assert not np.array_equal(a.curvature[~up], b.curvature[~up])


def test_lashes_grow_out_of_the_eye():
    s = sample_lashes(default_params(), default_eye(), 0)
    pts, _ = s.curves(16)
    r = np.linalg.norm(pts, axis=2)
    assert (r[:, -1] > r[:, 0]).all()  # tips further from the eyeball centre than roots
    assert (pts[s.lid_mask("upper"), -1, 1] > pts[s.lid_mask("upper"), 0, 1]).mean() > 0.95  # upper curl up
    assert (pts[s.lid_mask("lower"), -1, 1] < pts[s.lid_mask("lower"), 0, 1]).mean() > 0.95


def test_every_parameter_is_sampled_per_lash_and_recorded():
    """Each of the model's parameters varies from lash to lash (none is left at its mean),
    and a lash's recorded parameters are the values it was drawn with."""
    s = sample_lashes(default_params(), default_eye(), 0)
    for f in ("length", "curvature", "v", "yaw", "pitch", "roll"):
        x = getattr(s, f)
        assert x.shape == (len(s),) and np.isfinite(x).all() and x.std() > 0, f
    assert s.thickness.std(axis=0).min() > 0 and s.albedo.std(axis=0).min() > 0 and s.melanin.std(axis=0).min() > 0
    for i in (0, len(s) // 2, len(s) - 1):
        rec = s.params_of(i)
        assert {"length", "curvature", "v", "yaw", "pitch", "roll", "thickness"} <= set(rec)
        for f in ("length", "curvature", "v", "yaw", "pitch", "roll"):
            assert rec[f] == pytest.approx(getattr(s, f)[i]), f
        assert np.allclose(rec["thickness"], s.thickness[i])
