"""Lash centre lines as Mitsuba ``bsplinecurve`` control points (numpy).

Mitsuba's bsplinecurve is a uniform cubic B-spline that does not pass through its control
points. A polyline of M points is reproduced exactly at its points by M + 2 control points:
interior conditions P_i = (c_i + 4 c_{i+1} + c_{i+2}) / 6 and phantom end points
c_0 = 2 c_1 - c_2, c_{M+1} = 2 c_M - c_{M-1}, so the curve starts at P_0 and ends at
P_{M-1}. Radii get the same treatment. A lash of M points becomes M - 1 segments.
"""

from functools import lru_cache

import numpy as np


@lru_cache(maxsize=16)
def bspline_interpolation_matrix(m):
    """(m + 2, m) matrix C = A P mapping m polyline points to B-spline control points."""
    a = np.zeros((m + 2, m + 2))
    a[0, :3] = [1.0, -2.0, 1.0]  # c0 - 2 c1 + c2 = 0
    a[-1, -3:] = [1.0, -2.0, 1.0]
    for i in range(m):
        a[i + 1, i:i + 3] = [1 / 6, 4 / 6, 1 / 6]
    rhs = np.zeros((m + 2, m))
    rhs[1:-1] = np.eye(m)
    return np.linalg.solve(a, rhs)


def control_points(points, radii, *, min_radius=1e-4):
    """B-spline control points of polylines.

    Parameters
    ----------
    points : (n, m, 3) float, m >= 2 points per lash
    radii : (n, m) float

    Returns
    -------
    (n, m + 2, 4) float: x, y, z, radius
    """
    points = np.asarray(points, dtype=np.float64)
    radii = np.asarray(radii, dtype=np.float64)
    mat = bspline_interpolation_matrix(points.shape[1])
    c = np.einsum("km,nmd->nkd", mat, np.concatenate([points, radii[..., None]], axis=-1))
    c[..., 3] = np.maximum(c[..., 3], min_radius)
    return c


def segments_per_curve(points_per_lash):
    return points_per_lash - 1


def curve_file_text(ctrl):
    """Text of a Mitsuba curve file: one 'x y z r' per line, a blank line between curves.
    ctrl (n, k, 4). One printf-style format over every value at once: formatting each line
    in Python took a few per cent of a synth sample's CPU time."""
    ctrl = np.asarray(ctrl, dtype=np.float64)
    n, k = ctrl.shape[:2]
    curve = "%.7g %.7g %.7g %.6g\n" * k + "\n"
    return (curve * n) % tuple(ctrl.ravel().tolist()) + ("" if n else "\n")


def bspline_basis(v):
    """Uniform cubic B-spline basis and its derivative at segment parameters v.

    Parameters
    ----------
    v : (m,) float in [0, 1], position inside each point's segment

    Returns
    -------
    basis, derivative : (m, 4) float, weights of the segment's four control points and
    their derivatives in v
    """
    v = np.asarray(v, dtype=np.float64)
    v2, v3 = v * v, v * v * v
    b = np.stack([-v3 + 3 * v2 - 3 * v + 1, 3 * v3 - 6 * v2 + 4, -3 * v3 + 3 * v2 + 3 * v + 1, v3], axis=1) / 6
    db = np.stack([-3 * v2 + 6 * v - 3, 9 * v2 - 12 * v, -9 * v2 + 6 * v + 3, 3 * v2], axis=1) / 6
    return b, db


def bspline_eval(ctrl, t):
    """Evaluate uniform cubic B-splines at global parameters t in [0, 1] (for tests).
    ctrl (n, k, 4) -> (n, len(t), 4)."""
    ctrl = np.asarray(ctrl)
    segs = ctrl.shape[1] - 3
    x = np.clip(np.asarray(t) * segs, 0, segs - 1e-12)
    j = x.astype(int)
    b, _ = bspline_basis(x - j)
    return np.einsum("tk,ntkd->ntd", b, np.stack([ctrl[:, j + i] for i in range(4)], axis=2))
