"""Polylines resampled by arc length (plain numpy).

One implementation for every stage that needs a polyline at even spacing: the lid margins of
the eye region, the strands the appearance fit reads, the reconstructed and true strands the
scores compare.
"""

import numpy as np


def arc_length(points):
    """Cumulative arc length at each vertex of a polyline.

    points : (k, d) float
    Returns (k,) float, 0 at the first vertex, the total length at the last
    """
    points = np.asanyarray(points, dtype=np.float64)
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(seg)])


def resample(points, count):
    """``count`` points equally spaced in arc length along a polyline, its ends included.

    points : (k, d) float, k >= 1
    count : int >= 1
    Returns (points (count, d), t (count,)): t is each new point's fractional vertex index
    mapped to [0, 1] (0 at the first vertex, 1 at the last), for carrying other per-vertex
    values along.
    """
    points = np.asanyarray(points, dtype=np.float64)
    if points.ndim != 2 or len(points) < 1:
        raise ValueError(f"resample: points must be (k, d) with k >= 1, got shape {points.shape}")
    if int(count) < 1:
        raise ValueError(f"resample: count must be >= 1, got {count}")
    cum = arc_length(points)
    target = np.linspace(0.0, cum[-1], int(count))
    if cum[-1] <= 0:  # all vertices coincide
        return np.repeat(points[:1], int(count), axis=0), np.zeros(int(count))
    out = np.stack([np.interp(target, cum, points[:, j]) for j in range(points.shape[1])], axis=1)
    return out, np.interp(target, cum, np.linspace(0.0, 1.0, len(points)))


def densify(points, spacing):
    """Points along a polyline every ~``spacing`` (same unit), ends included; a polyline of
    zero length gives its first point alone.

    points : (k, d) float
    spacing : float > 0
    Returns (m, d) float, m >= 2 unless the length is zero
    """
    points = np.asanyarray(points, dtype=np.float64)
    length = arc_length(points)[-1]
    if length <= 0:
        return points[:1].copy()
    return resample(points, max(2, int(np.ceil(length / spacing)) + 1))[0]
