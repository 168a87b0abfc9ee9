"""Truncated normal and von Mises quantile functions, vectorised.

The set model maps per-seed uniform variates q onto each lash's distribution by inverse
CDF (section 5.4: editing a profile then moves every lash smoothly). Values are kept in
their calibrated range [lo, hi] by truncating the distribution there, not by clipping,
so no mass piles up on the bounds.

Von Mises spread is sigma = kappa^-1/2 (the paper's dispersion). Quantiles come from
tables built once from the exact density: T(sigma, z) = F^-1(Phi(z)) / sigma, which tends
to z as sigma -> 0 (von Mises -> normal), so bilinear lookups stay accurate everywhere.
"""

import numpy as np
from scipy.special import ndtr, ndtri

def _clip(x, lo, hi):
    # np.clip's Python wrapper costs more than the work on the small arrays used here
    return np.minimum(np.maximum(x, lo), hi)


_SIGMA_MIN, _SIGMA_MAX = 1e-3, 3.0  # rad; below: normal; above: clamped (near uniform)
_N_SIGMA, _N_Z, _Z_MAX = 160, 1025, 6.0
_tables = None


def _build_tables():
    log_s = np.linspace(np.log(_SIGMA_MIN), np.log(_SIGMA_MAX), _N_SIGMA)
    z = np.linspace(-_Z_MAX, _Z_MAX, _N_Z)
    theta = np.linspace(-np.pi, np.pi, 8193)
    ppf = np.empty((_N_SIGMA, _N_Z))
    cdf = np.empty((_N_SIGMA, _N_Z))
    for i, ls in enumerate(log_s):
        s = np.exp(ls)
        pdf = np.exp((np.cos(theta) - 1.0) / (s * s))
        c = np.concatenate([[0.0], np.cumsum((pdf[1:] + pdf[:-1]) / 2)])
        c /= c[-1]
        # quantile of Phi(z), in units of sigma
        ppf[i] = np.interp(ndtr(z), c, theta) / s
        # cdf at theta = z sigma, expressed as a normal score
        cz = np.interp(_clip(z * s, -np.pi, np.pi), theta, c)
        cdf[i] = ndtri(_clip(cz, 1e-300, 1 - 1e-16))
    return log_s, z, ppf, cdf


def _table_lookup(table, sigma, z):
    global _tables
    if _tables is None:
        _tables = _build_tables()
    log_s, zs, ppf, cdf = _tables
    tab = ppf if table == "ppf" else cdf
    fs = (np.log(_clip(sigma, _SIGMA_MIN, _SIGMA_MAX)) - log_s[0]) / (log_s[1] - log_s[0])
    fz = (_clip(z, -_Z_MAX, _Z_MAX) - zs[0]) / (zs[1] - zs[0])
    i = _clip(fs.astype(np.int64), 0, _N_SIGMA - 2)
    j = _clip(fz.astype(np.int64), 0, _N_Z - 2)
    a, b = fs - i, fz - j
    return ((tab[i, j] * (1 - b) + tab[i, j + 1] * b) * (1 - a)
            + (tab[i + 1, j] * (1 - b) + tab[i + 1, j + 1] * b) * a)


def vonmises_ppf(q, sigma):
    """Quantiles (rad, centred on 0) of von Mises with spread sigma = kappa^-1/2 (rad)."""
    q = _clip(np.asarray(q, dtype=np.float64), 1e-12, 1 - 1e-12)
    sigma = np.asarray(sigma, dtype=np.float64)
    z = ndtri(q)
    t = np.where(sigma < _SIGMA_MIN, z, _table_lookup("ppf", sigma, z))
    return _clip(sigma * t, -np.pi, np.pi)


def vonmises_cdf(x, sigma):
    """CDF at x (rad, centred on 0, in [-pi, pi]) of von Mises with spread sigma."""
    x = np.asarray(x, dtype=np.float64)
    sigma = np.maximum(np.asarray(sigma, dtype=np.float64), 1e-12)
    z = x / sigma
    s = np.where(sigma < _SIGMA_MIN, z, _table_lookup("cdf", sigma, z))
    out = ndtr(s)
    return np.where(x <= -np.pi, 0.0, np.where(x >= np.pi, 1.0, out))


def truncnorm_ppf(q, mean, sd, lo, hi):
    """Quantile q of Normal(mean, sd) truncated to [lo, hi]; sd = 0 gives mean clipped."""
    q, mean, sd = (np.asarray(a, dtype=np.float64) for a in (q, mean, sd))
    safe = np.where(sd > 0, sd, 1.0)
    pa, pb = ndtr((lo - mean) / safe), ndtr((hi - mean) / safe)
    p = _clip(pa + q * (pb - pa), 1e-300, 1 - 1e-16)
    x = mean + safe * ndtri(p)
    x = np.where(sd > 0, x, mean)
    return _clip(x, lo, hi)


def trunc_vonmises_ppf_deg(q, mean, sd, lo, hi):
    """Quantile q of von Mises(mean, sd = kappa^-1/2) truncated to [lo, hi]; degrees."""
    mean, sd = np.asarray(mean, dtype=np.float64), np.asarray(sd, dtype=np.float64)
    s = np.radians(sd)
    bounds = np.radians(_clip(np.stack(np.broadcast_arrays(np.asarray(lo) - mean, np.asarray(hi) - mean)),
                              -180.0, 180.0))
    pa, pb = vonmises_cdf(bounds, s)  # both bounds in one table lookup
    x = mean + np.degrees(vonmises_ppf(pa + np.asarray(q) * (pb - pa), s))
    x = np.where(sd > 0, x, mean)
    return _clip(x, lo, hi)
