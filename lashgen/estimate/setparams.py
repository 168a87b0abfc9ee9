"""Lash-set parameters from fitted lashes (section 4.3, 'Eyelash Set Parameter
Estimation').

Per eyelid, from the per-lash fit (``lashgen.estimate.lashfit.LashFit``):

- density: a Gaussian kernel density estimate of the roots' u, bandwidth 7.5 % of the
  lid (u is normalised arc length: 0.075), reflected at both corners so no mass leaks out
  of [0, 1], scaled by the lash count; the p control points are fitted to it by
  non-negative least squares and scaled so that their integral is the count exactly.
  (``deblur=True`` fits hats blurred by the same kernel instead, which removes the
  kernel's flattening of peaks, but on sets of ~150 lashes it raises the control points'
  sampling sd by ~50 % for a bias of under half that sd: a worse mean squared error);
- length, curvature, v: the mean profile is the least-squares profile through the
  lashes' values along u, the spread profile the square root of the least-squares
  profile of the squared centred values (with the n / (n - p) correction for the fitted
  mean);
- yaw, pitch, roll (von Mises): the mean direction is fitted to the angles unwrapped
  around a first circular-mean profile; the spread is kappa^-1/2, with kappa obtained
  at each control point from the local mean resultant length (the least-squares profile
  of cos(angle - mean), i.e. a hat-function kernel in u) through A1^-1;
- thickness, albedo, melanin (profiles along the lash): mean and sd over the lashes of
  each lash's own profile, where the strands carry radii / colours.

Control points with few lashes near them are pulled towards the fallback prior's values
by a ridge term worth ``prior_weight`` lashes (nothing else holds a control point no lash
is near); a lid with fewer than ``min_lashes`` lashes, and any parameter the strands do
not carry (no radii: thickness), takes the fallback's profiles. The report says which.
"""

import numpy as np
from scipy.optimize import nnls
from scipy.special import i0e, i1e, ndtr

from lashgen.estimate.lashfit import THETA, conservative_roll_sd
from lashgen.model.params import (ANGLES, INDEX, LIDS, LashSetParams, LidParams, MEAN_LIMITS, PARAMS,
                                  STD_LIMITS)
from lashgen.model.profiles import N_CONTROL, hat_basis, integral, inverse_cdf

BANDWIDTH = 0.075  # the paper's 7.5 % of the eyelid length, in u
GAUSSIAN = ("length", "curvature", "v")
COLOURS = ("albedo_r", "albedo_g", "albedo_b")
MELANINS = ("eumelanin", "pheomelanin")
_GRID = np.linspace(0.0, 1.0, 201)


# -- density -----------------------------------------------------------------------------

def _reflected_kernel(x, t, bandwidth):
    """Gaussian kernel at x of mass at t, reflected at 0 and 1. x (m,), t (n,) -> (m, n)."""
    h = float(bandwidth)
    d = np.stack([x[:, None] - t[None, :], x[:, None] + t[None, :], x[:, None] - (2.0 - t[None, :])])
    return np.exp(-0.5 * (d / h) ** 2).sum(axis=0) / (h * np.sqrt(2 * np.pi))


def kde_density(u, x=_GRID, *, bandwidth=BANDWIDTH, scale=None):
    """Kernel density estimate of root positions u, scaled by the count.

    Parameters
    ----------
    u : (n,) float in [0, 1]
    x : (m,) float, where to evaluate
    bandwidth : float > 0, in u
    scale : float or None; the density integrates to this (default: n, lashes per unit u)

    Returns
    -------
    (m,) float
    """
    u = np.asarray(u, dtype=np.float64)
    if len(u) == 0:
        return np.zeros(len(x))
    scale = len(u) if scale is None else scale
    return _reflected_kernel(np.asarray(x, dtype=np.float64), u, bandwidth).mean(axis=1) * scale


def _blurred_hats(x, bandwidth):
    """(m, p): each control point's hat function convolved with the reflected kernel."""
    t = np.linspace(0.0, 1.0, 1001)
    hats = hat_basis(t)  # (T, p)
    k = _reflected_kernel(x, t, bandwidth)  # (m, T)
    w = np.full(len(t), t[1] - t[0])
    w[[0, -1]] *= 0.5
    return (k * w) @ hats


def fit_density(u, *, bandwidth=BANDWIDTH, sets=1, deblur=False):
    """Density control points (p,) from root positions u: lashes per unit u, per set.

    The KDE of u (scaled by count / sets) is fitted by non-negative least squares with
    the control points' hat functions blurred by the same kernel (``deblur``; False fits
    the plain hats, which flattens peaks by the kernel's width); the result is scaled to
    integrate to count / sets exactly.
    """
    u = np.asarray(u, dtype=np.float64)
    count = len(u) / float(sets)
    if len(u) == 0:
        return np.zeros(N_CONTROL)
    target = kde_density(u, _GRID, bandwidth=bandwidth, scale=count)
    basis = _blurred_hats(_GRID, bandwidth) if deblur else hat_basis(_GRID)
    c, _ = nnls(basis, target)
    total = integral(c)
    return c * (count / total) if total > 0 else np.full(N_CONTROL, count)


# -- profiles along u --------------------------------------------------------------------

def profile_lsq(basis, y, prior, *, prior_weight, weights=None):
    """(Weighted) least-squares control points with a ridge towards ``prior``.

    basis (n, p); y (n,) or (n, c); prior (p,) or (p, c); prior_weight >= 0, in lashes;
    weights (n,) >= 0 or None. Returns (p,) or (p, c)."""
    bw = basis if weights is None else basis * weights[:, None]
    a = bw.T @ basis + prior_weight * np.eye(N_CONTROL) + 1e-12 * np.eye(N_CONTROL)
    return np.linalg.solve(a, bw.T @ y + prior_weight * prior)


def support(u):
    """(p,) lashes near each control point: the sum of their hat weights."""
    return hat_basis(np.asarray(u, dtype=np.float64)).sum(axis=0)


def gaussian_profiles(u, values, prior_mean, prior_std, *, prior_weight=0.5, error_sd=None, weight_sd=None,
                      iterations=3):
    """Mean and spread profiles (p,) each of a normally distributed lash parameter.

    The spread is the square root of the least-squares profile of the squared centred
    values, times n / (n - p) for the p fitted means.

    error_sd : (n,) or None, each value's measurement error (the per-lash fit's standard
        error). Given, the values are x = true + error: each lash is weighted by
        s^2 / (s^2 + e^2) (1 for an exact value, ~0 for an undefined one) and its
        squared error is taken off its squared centred value, so the spread is that of
        the lashes, not of the lashes plus the fit's noise (a few iterations, since the
        weights need the spread).
    weight_sd : (n,) or None, the errors the weights use (default ``error_sd``): an upper
        bound where ``error_sd`` is only a linear estimate with heavy tails."""
    b = hat_basis(u)
    mean = profile_lsq(b, values, prior_mean, prior_weight=prior_weight)
    sq = (values - b @ mean) ** 2 * _dof(len(u))
    var = profile_lsq(b, sq, prior_std ** 2, prior_weight=prior_weight)
    if error_sd is not None and np.any(error_sd > 0):
        e2 = np.asarray(error_sd, dtype=np.float64) ** 2
        ew2 = e2 if weight_sd is None else np.asarray(weight_sd, dtype=np.float64) ** 2
        for _ in range(int(iterations)):
            s2 = np.maximum(b @ np.maximum(var, 0.0), 1e-12)
            w = s2 / (s2 + ew2)
            mean = profile_lsq(b, values, prior_mean, prior_weight=prior_weight, weights=w)
            sq = (values - b @ mean) ** 2 * _dof(len(u)) - e2
            var = profile_lsq(b, sq, prior_std ** 2, prior_weight=prior_weight, weights=w ** 2)
    return mean, np.sqrt(np.maximum(var, 0.0))


def _dof(n):
    return n / max(n - N_CONTROL, 1.0)


def _wrap(deg):
    return (np.asarray(deg) + 180.0) % 360.0 - 180.0


def a1_inverse(r):
    """kappa with I1(kappa) / I0(kappa) = r, the von Mises mean resultant length.
    r (...) in [0, 1) -> kappa (...) >= 0 (Best & Fisher's start, three Newton steps)."""
    r = np.clip(np.asarray(r, dtype=np.float64), 0.0, 1.0 - 1e-12)
    k = np.where(r < 0.53, 2 * r + r ** 3 + 5 * r ** 5 / 6,
                 np.where(r < 0.85, -0.4 + 1.39 * r + 0.43 / (1 - r), 1 / (r ** 3 - 4 * r ** 2 + 3 * r)))
    for _ in range(3):
        a = i1e(k) / i0e(k)
        deriv = np.maximum(1.0 - a * a - a / np.maximum(k, 1e-12), 1e-12)
        k = np.maximum(k - (a - r) / deriv, 0.0)
    return k


def von_mises_profiles(u, angles, prior_mean, prior_std, *, prior_weight=0.5, error_sd=None, weight_sd=None,
                       iterations=3):
    """Mean-direction and spread (kappa^-1/2) profiles (p,) of an angle, degrees.

    error_sd, weight_sd : (n,) degrees or None, each angle's measurement error and the
        error its weight uses, as in ``gaussian_profiles``; each lash's cos(angle - mean)
        is divided by exp(-e^2 / 2), the mean of cos(error) for a small normal error."""
    b = hat_basis(u)
    rad = np.radians(angles)
    sc = profile_lsq(b, np.column_stack([np.sin(rad), np.cos(rad)]),
                     np.column_stack([np.sin(np.radians(prior_mean)), np.cos(np.radians(prior_mean))]),
                     prior_weight=prior_weight)
    # a continuous profile (no jump of 360 between control points)
    first = np.unwrap(np.degrees(np.arctan2(sc[:, 0], sc[:, 1])), period=360.0)
    delta = _wrap(angles - b @ first)
    prior_delta = _wrap(prior_mean - first)
    prior_one_minus = _vm_one_minus_r(np.radians(prior_std))
    weights = None
    e2 = None if error_sd is None or not np.any(error_sd > 0) else np.minimum(np.radians(error_sd), 2.0) ** 2
    ew2 = e2 if weight_sd is None or e2 is None else np.minimum(np.radians(weight_sd), 2.0) ** 2
    for it in range(1 + (0 if e2 is None else int(iterations))):
        mean = first + profile_lsq(b, delta, prior_delta, prior_weight=prior_weight, weights=weights)
        c = np.cos(np.radians(angles - b @ mean))
        if e2 is not None:
            c = c * np.exp(e2 / 2.0)
        one_minus = (1.0 - c) * _dof(len(u))
        r = 1.0 - profile_lsq(b, one_minus, prior_one_minus, prior_weight=prior_weight,
                              weights=None if weights is None else weights ** 2)
        if e2 is not None:  # weights for the next pass, from this pass's spread
            s2 = np.maximum(b @ (1.0 / np.maximum(a1_inverse(np.clip(r, 0.0, 1.0)), 1e-12)), 1e-12)
            weights = s2 / (s2 + ew2)
    kappa = a1_inverse(r)
    sigma = np.degrees(1.0 / np.sqrt(np.maximum(kappa, 1e-12)))
    return _recentre(mean), np.minimum(sigma, max(STD_LIMITS[n] for n in ANGLES))


def _recentre(profile):
    """An angle profile shifted by a whole number of turns so its middle lies in
    [-180, 180] (control points stay continuous: the profile is interpolated linearly)."""
    return profile - 360.0 * np.round(np.mean(profile) / 360.0)


def _vm_one_minus_r(sigma):
    """1 - A1(kappa) for spreads sigma = kappa^-1/2 (rad)."""
    k = 1.0 / np.maximum(sigma, 1e-6) ** 2
    return 1.0 - i1e(k) / i0e(k)


# -- truncation -------------------------------------------------------------------------
# Sampled values are truncated to the prior's calibrated range (mean +- 2 sd at each
# lash's u), which trims the tails: with the built-in prior a lid's spread comes out ~6 %
# narrower than its profile. The spread estimates are widened back by the factor that
# turns a truncated sd into the sd of the untruncated normal. That factor is evaluated
# for the lid's mean spread (the RMS over control points) and a truncation symmetric
# about the mean: solved per control point, or with the mean matched too, the moment
# matching is ill-conditioned (near a range of +- 2 sd it turns each control point's
# sampling noise into two or more times as much noise on its sd).

def truncated_sd_ratio(c):
    """sd of the standard normal truncated to [-c, c], c > 0 (array)."""
    c = np.asarray(c, dtype=np.float64)
    z = np.maximum(2.0 * ndtr(c) - 1.0, 1e-300)
    phi = np.exp(-0.5 * np.minimum(c, 40.0) ** 2) / np.sqrt(2 * np.pi)
    return np.sqrt(np.maximum(1.0 - 2.0 * c * phi / z, 1e-12))


def untruncate_sd(sd, half_width, *, iterations=20):
    """sd of the normals whose truncation to mean +- half_width has sd ``sd`` (arrays;
    fixed-point iteration, at most doubling sd; where the range is narrower than
    +- 1.5 sd the observed sd is kept)."""
    sd, w = np.broadcast_arrays(np.asarray(sd, dtype=np.float64), np.asarray(half_width, dtype=np.float64))
    ok = (sd > 0) & (w > 1.5 * sd)
    sigma = np.where(ok, sd, 1.0)
    for _ in range(iterations):
        sigma = np.where(ok, np.clip(sd / truncated_sd_ratio(w / sigma), sd, 2.0 * sd), 1.0)
    return np.where(ok, sigma, sd)


# -- sampling errors -----------------------------------------------------------------------

def profile_standard_errors(u, sigma):
    """Standard errors (p,) of least-squares mean and spread control points.

    For a profile fitted through n values of sd sigma (n,) at u (n,) with hat basis B,
    the control points' covariance is (B'B)^-1 B' diag(sigma^2) B (B'B)^-1; the squared
    centred values have variance 2 sigma^4, which gives the spread's (delta method).
    Returns se_mean (p,), se_spread (p,), in the values' unit."""
    b = hat_basis(np.asarray(u, dtype=np.float64))
    sigma = np.asarray(sigma, dtype=np.float64)
    inv = np.linalg.inv(b.T @ b + 1e-9 * np.eye(N_CONTROL))
    se_mean = np.sqrt(np.einsum("ij,nj,n,nk,ik->i", inv, b, sigma ** 2, b, inv))
    se_var = np.sqrt(np.einsum("ij,nj,n,nk,ik->i", inv, b, 2 * sigma ** 4, b, inv))
    return se_mean, se_var / (2 * np.sqrt(np.maximum(inv @ (b.T @ sigma ** 2), 1e-12)))


def density_standard_errors(density, count, *, bandwidth=BANDWIDTH):
    """Standard errors (p,) of the KDE-fitted density control points of ``count`` roots
    drawn from ``density`` (p,): the fit is linear in the roots' kernels (up to the
    non-negativity), so its variance is count x the variance of one root's share."""
    t = np.linspace(0.0, 1.0, 2001)
    share = np.linalg.pinv(hat_basis(_GRID)) @ _reflected_kernel(_GRID, t, bandwidth)  # (p, T)
    f = np.maximum(hat_basis(t) @ np.asarray(density, dtype=np.float64), 0.0)
    f = f / f.sum()
    var = (f * share ** 2).sum(axis=1) - (f * share).sum(axis=1) ** 2
    return np.sqrt(count * np.maximum(var, 0.0))


def smoothed_density(density, count, *, bandwidth=BANDWIDTH, deblur=False):
    """The density estimate's expectation (p,) for ``count`` roots from ``density``: the
    fit to an evenly spread sample, so with the kernel's smoothing (its bias) included."""
    u = inverse_cdf(density, (np.arange(4000) + 0.5) / 4000)
    return fit_density(u, bandwidth=bandwidth, sets=4000 / float(count), deblur=deblur)


# -- the whole set ----------------------------------------------------------------------

def estimate_params(fit, *, sets=1, fallback=None, prior=None, untruncate=True, bandwidth=BANDWIDTH,
                    min_lashes=8, prior_weight=0.5, deblur=False, measurement_error=True):
    """Lash-set parameters of fitted lashes.

    Parameters
    ----------
    fit : LashFit, one subject's lashes (one set, or several sets of the same subject
        concatenated: then give ``sets``)
    sets : int >= 1, number of lash sets in ``fit`` (the density is per set)
    fallback : LashSetParams or None (the default prior's average person): profiles that
        cannot be estimated, and the ridge target of sparse control points
    prior : Prior or None (built-in): its calibrated ranges truncate sampled values
    untruncate : correct the spreads for that truncation (see above), so that sets
        sampled from them have the observed spread
    bandwidth : float, KDE bandwidth in u
    min_lashes : int, fewest lashes on a lid (or carrying radii / colours) to estimate
        its profiles
    prior_weight : float >= 0, ridge weight in lashes
    deblur : fit the density's control points with the kernel's smoothing accounted for
    measurement_error : use the per-lash fit's standard errors (``fit.theta_sd``) so that
        noisy strands do not widen the spreads (see ``gaussian_profiles``)

    Returns
    -------
    LashSetParams, report (dict, JSON-ready: per lid the lashes used, what was estimated,
    what fell back and why, control points with little support, values clamped into the
    parameter file's limits)
    """
    from lashgen.model import default_params, default_prior

    fallback = default_params() if fallback is None else fallback
    prior = default_prior() if prior is None else prior
    lids, report = {}, {}
    for li, lid in enumerate(LIDS):
        sel = fit.eyelid == li
        fb = fallback.lid(lid)
        mean, std = fb.mean.copy(), fb.std.copy()
        u = fit.u[sel]
        n = int(sel.sum())
        rep = {"lashes": n, "estimated": ["density"], "fallback": {}, "weak_control_points": [],
               "clamped": []}
        density = fit_density(u, bandwidth=bandwidth, sets=sets, deblur=deblur)
        if n < min_lashes:
            for name in PARAMS:
                rep["fallback"][name] = f"{n} lashes on this lid (fewer than {min_lashes})"
        else:
            sup = support(u)
            rep["weak_control_points"] = [int(k) for k in np.nonzero(sup < 3.0)[0]]
            errors = fit.theta_sd[sel] if measurement_error and fit.theta_sd is not None else None
            for name in GAUSSIAN + ANGLES:
                i = INDEX[name]
                err = None if errors is None else errors[:, THETA.index(name)]
                weight_sd = None
                if name == "roll" and errors is not None:
                    weight_sd = conservative_roll_sd(errors, fit.curvature[sel])
                estimator = von_mises_profiles if name in ANGLES else gaussian_profiles
                mean[i], std[i] = estimator(u, getattr(fit, name)[sel], fb.mean[i], fb.std[i],
                                            prior_weight=prior_weight, error_sd=err, weight_sd=weight_sd)
                rep["estimated"].append(name)
            rep["measurement_error"] = errors is not None
            _along_lash(fit, sel, mean, std, rep, min_lashes)
            if untruncate:
                _untruncate(std, prior.ranges(lid), rep["estimated"])
        lp = LidParams(density, mean, std)
        rep["clamped"] = _clamp(lp)
        lids[lid] = lp
        report[lid] = rep
    return LashSetParams(**lids), report


def _along_lash(fit, sel, mean, std, rep, min_lashes):
    """Thickness, albedo and melanin profiles (mean and sd over lashes), in place."""
    sources = (("thickness", fit.thickness, ("thickness",), "radius"),
               ("albedo", fit.albedo, COLOURS, "albedo"),
               ("melanin", fit.melanin, MELANINS, "melanin"))
    for label, data, names, field in sources:
        if data is None:
            for name in names:
                rep["fallback"][name] = f"the strands carry no per-point {field}"
            continue
        rows = data[sel]
        rows = rows[np.isfinite(rows.reshape(len(rows), -1)).all(axis=1)]
        if len(rows) < min_lashes:
            for name in names:
                rep["fallback"][name] = f"{len(rows)} lashes on this lid carry {field} (fewer than {min_lashes})"
            continue
        if rows.ndim == 2:
            rows = rows[..., None]
        m, s = rows.mean(axis=0), rows.std(axis=0, ddof=1)  # (p, c)
        for c, name in enumerate(names):
            mean[INDEX[name]], std[INDEX[name]] = m[:, c], s[:, c]
            rep["estimated"].append(name)


def _untruncate(std, ranges, names):
    """Undo the prior range's truncation on the estimated spreads, in place."""
    lo, hi = ranges
    for name in names:
        if name == "density":
            continue
        i = INDEX[name]
        half = (hi[i] - lo[i]) / 2.0
        typical = np.sqrt(np.mean(std[i] ** 2))
        if typical <= 0:
            continue
        if name in GAUSSIAN or name in ANGLES:
            std[i] = std[i] * untruncate_sd(typical, half) / typical
        else:  # one score per lash, bounded by the narrowest control point
            std[i] = std[i] * untruncate_sd(typical, (half * typical / np.maximum(std[i], 1e-300)).min()) / typical


def _clamp(lp):
    """Move profiles into the parameter file's physical limits, in place; list what moved."""
    moved = []
    for i, name in enumerate(PARAMS):
        lo, hi = MEAN_LIMITS[name]
        if name in ANGLES:
            lp.mean[i] = _recentre(lp.mean[i])
        clipped = np.clip(lp.mean[i], lo, hi)
        if not np.allclose(clipped, lp.mean[i]):
            moved.append(f"{name}.mean")
        lp.mean[i] = clipped
        s = np.clip(np.nan_to_num(lp.std[i]), 0.0, STD_LIMITS[name])
        if not np.allclose(s, lp.std[i]):
            moved.append(f"{name}.std")
        lp.std[i] = s
    return moved
