"""Profile curves: p = 6 equally spaced control points on [0, 1], linear in between
(section 4.2). Along the lid the abscissa is u; for thickness and colour it is the
fraction of the lash length from root (0) to tip (1)."""

import numpy as np

N_CONTROL = 6
KNOTS = np.linspace(0.0, 1.0, N_CONTROL)


def segment_weights(x):
    """Left control-point index and weight of the right one for abscissae x in [0, 1].

    Returns
    -------
    index : (n,) int in [0, p - 2]; weight : (n,) float in [0, 1]
    """
    t = np.clip(np.asarray(x, dtype=np.float64), 0.0, 1.0) * (N_CONTROL - 1)
    index = np.minimum(t.astype(np.int64), N_CONTROL - 2)
    return index, t - index


def hat_basis(x):
    """Weights of every control point at abscissae x: the hat (linear B-spline) basis.

    Parameters
    ----------
    x : (n,) float in [0, 1] (clipped)

    Returns
    -------
    (n, p) float; row i holds 1 - w and w at the two control points around x_i, so
    ``hat_basis(x) @ control`` evaluates profiles (p,) or (p, c) at x
    """
    index, w = segment_weights(x)
    basis = np.zeros((len(index), N_CONTROL))
    rows = np.arange(len(index))
    basis[rows, index] = 1.0 - w
    basis[rows, index + 1] += w
    return basis


def evaluate(control, x):
    """Values of profile(s) at abscissae x.

    Parameters
    ----------
    control : (..., p) float, control points
    x : (n,) float in [0, 1]

    Returns
    -------
    (..., n) float
    """
    control = np.asarray(control, dtype=np.float64)
    index, w = segment_weights(x)
    return control[..., index] * (1.0 - w) + control[..., index + 1] * w


def evaluate_rows(control, x):
    """Each row's own profile at that row's abscissae (one profile per lash).

    Parameters
    ----------
    control : (n, p) or (n, p, c) float, control points per row
    x : (n, k) float in [0, 1]

    Returns
    -------
    (n, k) or (n, k, c) float
    """
    control = np.asarray(control, dtype=np.float64)
    x = np.asarray(x, dtype=np.float64)
    index, w = segment_weights(x.ravel())
    index, w = index.reshape(x.shape), w.reshape(x.shape)
    rows = np.arange(len(control))[:, None]
    if control.ndim == 3:
        w = w[..., None]
    return control[rows, index] * (1 - w) + control[rows, index + 1] * w


def integral(control):
    """Integral over [0, 1] of a piecewise-linear profile (trapezoid rule, exact)."""
    c = np.asarray(control, dtype=np.float64)
    h = 1.0 / (N_CONTROL - 1)
    return h * (c[..., 1:] + c[..., :-1]).sum(axis=-1) / 2.0


def inverse_cdf(density, q):
    """Positions of quantiles q under a piecewise-linear density (not normalised).

    Parameters
    ----------
    density : (p,) float >= 0, not all zero
    q : (n,) float in [0, 1]

    Returns
    -------
    (n,) float in [0, 1]
    """
    d = np.asarray(density, dtype=np.float64)
    h = 1.0 / (N_CONTROL - 1)
    seg_mass = h * (d[1:] + d[:-1]) / 2.0
    cum = np.concatenate([[0.0], np.cumsum(seg_mass)])
    target = np.asarray(q, dtype=np.float64) * cum[-1]
    k = np.clip(np.searchsorted(cum, target, side="right") - 1, 0, N_CONTROL - 2)
    d0, d1 = d[k], d[k + 1]
    c = (target - cum[k]) / h  # mass inside the segment, in units of h
    # solve (d1 - d0)/2 t^2 + d0 t = c for t in [0, 1]; stable form of the root
    disc = np.maximum(d0 * d0 + 2.0 * (d1 - d0) * c, 0.0)
    denom = d0 + np.sqrt(disc)
    t = np.where(denom > 0, 2.0 * c / np.where(denom > 0, denom, 1.0), 0.0)
    return (k + np.clip(t, 0.0, 1.0)) * h


def fit_control_points(x, y, *, weights=None, smoothing=0.0):
    """Least-squares control points of a piecewise-linear profile through samples.

    Parameters
    ----------
    x : (n,) float in [0, 1]; y : (n,) or (n, k) float
    weights : (n,) float >= 0 or None
    smoothing : float >= 0, penalty on second differences (keeps control points with
        few nearby samples well defined)

    Returns
    -------
    (p,) or (p, k) float
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    basis = hat_basis(x)
    sw = np.ones(len(x)) if weights is None else np.asarray(weights, dtype=np.float64)
    a = basis.T @ (basis * sw[:, None])
    b = basis.T @ (y * sw[:, None] if y.ndim == 2 else y * sw)
    d2 = np.diff(np.eye(N_CONTROL), n=2, axis=0)
    reg = max(float(smoothing), 0.0) * d2.T @ d2 + 1e-9 * np.trace(a) / N_CONTROL * np.eye(N_CONTROL)
    return np.linalg.solve(a + reg, b)
