"""Stage 4: 3D segment matching (seed 3.4) into a directional point cloud, and its
confidence (seed eqs. 1-2).

Every 2D segment of a reference view (one per ``segment_cell_px`` cell and orientation
bin) is matched along its epipolar lines in every other view with a *matching matrix*
on the probability maps (Beeler 2012): rows are the other views, columns depth
hypotheses along the segment's ray (a coarse sweep on dilated maps over the depths where
lashes can be, then a fine sweep around the three best coarse peaks); a column's score
is the mean of its best ``match_views`` share of views (views where the lash is hidden
fall out). At the best depth the segment's 3D direction is the one closest to lying in
every view's plane through its camera and the 2D orientation there (least squares over
the planes, weighted by probability x orientation confidence). A 3D segment is kept
when the maps along its projection in the other views score >= ``min_match_score`` and
its projected direction agrees with their orientation maps within
``max_orientation_error_deg`` (mean)."""

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.spatial import cKDTree

from lashgen.reconstruct.geometry import (ViewMaps, pixel_rays, plane_normals, points_at_depth,
                                          projected_directions, robust_mean)
from lashgen.reconstruct.orientation import angle_difference


@dataclass
class PointCloud:
    """Directional point cloud: points (n, 3) mm, unit directions (n, 3) (unsigned),
    matching score (n,), reference view index (n,), confidence (n,) (eq. 2, NaN until
    computed)."""

    points: np.ndarray
    directions: np.ndarray
    score: np.ndarray
    view: np.ndarray
    confidence: np.ndarray

    def __len__(self):
        return len(self.points)

    def subset(self, keep):
        return PointCloud(self.points[keep], self.directions[keep], self.score[keep], self.view[keep],
                          self.confidence[keep])

    @classmethod
    def concat(cls, clouds):
        clouds = [c for c in clouds if len(c)]
        if not clouds:
            return cls(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), np.zeros(0, int), np.zeros(0))
        return cls(*(np.concatenate([getattr(c, f) for c in clouds]) for f in
                     ("points", "directions", "score", "view", "confidence")))


def unique_segments(centres, directions, *, cell, bins=8):
    """One segment per (cell x cell px, orientation bin): indices into the inputs."""
    if len(centres) == 0:
        return np.zeros(0, int)
    a = np.arctan2(directions[:, 1], directions[:, 0]) % np.pi
    cx = np.floor(centres[:, 0] / cell).astype(np.int64)
    cy = np.floor(centres[:, 1] / cell).astype(np.int64)
    key = (cx * 1_000_003 + cy) * bins + np.floor(a / np.pi * bins).astype(np.int64) % bins
    _, first = np.unique(key, return_index=True)
    return np.sort(first)


def _dilated(maps, size):
    return cv2.dilate(maps.prob, np.ones((size, size), np.uint8))


def _view_values(others, dilated, points):
    """(n_views, ...) probability of each other view at world points (...,3)."""
    vals = np.zeros((len(others),) + points.shape[:-1], np.float32)
    for j, v in enumerate(others):
        uv, z = v.project(points)
        m = v.prob if dilated is None else dilated[j]
        vals[j] = np.where(z > 0, v.sample(m, uv), 0.0)
    return vals


def best_depths(ref, others, dil, uv, zmin, zmax, settings, *, peaks=3):
    """Best depths of the rays through uv (n, 2) in ``ref``: coarse sweep on the dilated
    maps, fine sweep around the ``peaks`` best coarse peaks. Returns depth (n, peaks) and
    fine score (n, peaks)."""
    s = settings
    zs = np.arange(zmin, zmax + s.depth_step_mm, s.depth_step_mm)
    pts = points_at_depth(ref.camera, uv[:, None, :], zs[None, :])  # (n, z, 3)
    score = robust_mean(_view_values(others, dil, pts), s.match_views)  # (n, z)
    # local maxima of the coarse score, best first
    pad = np.pad(score, ((0, 0), (1, 1)), constant_values=-1)
    is_peak = (score >= pad[:, :-2]) & (score > pad[:, 2:])
    ranked = np.where(is_peak, score, -1)
    top = np.argsort(-ranked, axis=1)[:, :peaks]
    zc = zs[top]  # (n, peaks)
    offs = np.arange(-s.depth_step_mm, s.depth_step_mm + 1e-9, s.depth_refine_mm)
    zf = zc[:, :, None] + offs[None, None, :]  # (n, peaks, f)
    ptsf = points_at_depth(ref.camera, uv[:, None, None, :], zf)
    sf = robust_mean(_view_values(others, None, ptsf), s.match_views)  # (n, peaks, f)
    # parabolic refinement of the best fine sample
    b = np.argmax(sf, axis=2)
    rows = np.arange(len(uv))[:, None], np.arange(zc.shape[1])[None, :]
    bi = np.clip(b, 1, len(offs) - 2)
    y0, y1, y2 = sf[rows + (bi - 1,)], sf[rows + (bi,)], sf[rows + (bi + 1,)]
    den = y0 - 2 * y1 + y2
    frac = np.where(np.abs(den) > 1e-9, 0.5 * (y0 - y2) / np.where(np.abs(den) > 1e-9, den, 1), 0)
    frac = np.where(b == bi, np.clip(frac, -0.5, 0.5), 0)
    depth = zf[rows + (bi,)] + frac * s.depth_refine_mm
    depth = np.where(b == bi, depth, zf[rows + (b,)])
    valid = np.take_along_axis(ranked, top, axis=1) > 0
    return depth, np.where(valid, sf.max(axis=2), 0.0)


def segment_directions(ref, others, uv, dir2d, points):
    """Least-squares 3D directions (n, 3) of segments at world points (n, 3): the unit
    vector closest to every view's plane (camera centre + 2D orientation there), and the
    plane-spread quality (n,) (second-smallest eigenvalue share; ~0 when the planes
    nearly coincide)."""
    n0 = plane_normals(ref.camera, uv, dir2d)
    m = n0[:, :, None] * n0[:, None, :]
    for v in others:
        q, z = v.project(points)
        t = v.sample("theta", q, nearest=True)
        w = v.sample("prob", q) * v.sample("conf", q) * (z > 0)
        nj = plane_normals(v.camera, q, np.stack([np.cos(t), np.sin(t)], -1))
        m += w[:, None, None] * nj[:, :, None] * nj[:, None, :]
    evals, evecs = np.linalg.eigh(m)
    quality = evals[:, 1] / np.maximum(evals.sum(axis=1), 1e-12)
    return evecs[:, :, 0], quality


def verify(others, points, directions, settings):
    """Matching score (n,) (robust mean over views of the maps along each 3D segment's
    projection) and mean orientation error (n,) rad (probability-weighted)."""
    s = settings
    t = np.linspace(-s.segment_mm / 2, s.segment_mm / 2, 5)
    seg = points[:, None, :] + t[None, :, None] * directions[:, None, :]
    vals = _view_values(others, None, seg).mean(axis=2)  # (views, n)
    score = robust_mean(vals, s.match_views)
    err = np.zeros(len(points))
    wsum = np.zeros(len(points))
    for j, v in enumerate(others):
        q, _ = v.project(points)
        a2 = projected_directions(v, points, directions)
        th = v.sample("theta", q, nearest=True)
        e = angle_difference(np.arctan2(a2[:, 1], a2[:, 0]), th)
        err += vals[j] * e
        wsum += vals[j]
    return score, err / np.maximum(wsum, 1e-9)


def match_view(ref_index, maps, lashes2d, depth_range, settings, *, dilated=None, chunk=1500):
    """Stage 4 for the segments of one reference view. Returns (PointCloud, counts)."""
    s = settings
    ref = maps[ref_index]
    others = [m for i, m in enumerate(maps) if i != ref_index]
    dil = dilated if dilated is not None else [_dilated(m, 5) for m in maps]
    dil_others = [d for i, d in enumerate(dil) if i != ref_index]
    centres, dirs = lashes2d.segments()
    keep = unique_segments(centres, dirs, cell=max(1.0, s.segment_cell_px * s.pixel_scale(ref.camera.width)))
    centres, dirs = centres[keep], dirs[keep]
    zmin, zmax = depth_range
    out_p, out_d, out_s = [], [], []
    for c0 in range(0, len(centres), chunk):
        uv, d2 = centres[c0:c0 + chunk], dirs[c0:c0 + chunk]
        depth, fscore = best_depths(ref, others, dil_others, uv, zmin, zmax, s)
        best_score = np.full(len(uv), -1.0)
        best_p = np.zeros((len(uv), 3))
        best_d = np.zeros((len(uv), 3))
        for k in range(depth.shape[1]):
            ok = fscore[:, k] > 0
            if not ok.any():
                continue
            p = points_at_depth(ref.camera, uv, depth[:, k])
            d3, quality = segment_directions(ref, others, uv, d2, p)
            sc, err = verify(others, p, d3, s)
            good = ok & (quality > 1e-3) & (err <= np.radians(s.max_orientation_error_deg))
            sc = np.where(good, sc, -1.0)
            better = sc > best_score
            best_score[better], best_p[better], best_d[better] = sc[better], p[better], d3[better]
        take = best_score >= s.min_match_score
        out_p.append(best_p[take])
        out_d.append(best_d[take])
        out_s.append(best_score[take])
    pts = np.concatenate(out_p) if out_p else np.zeros((0, 3))
    cloud = PointCloud(pts, np.concatenate(out_d) if out_d else np.zeros((0, 3)),
                       np.concatenate(out_s) if out_s else np.zeros(0), np.full(len(pts), ref_index),
                       np.full(len(pts), np.nan))
    return cloud, {"segments": int(len(centres)), "matched": int(len(pts))}


def cross_view_support(cloud, *, radius, offset, max_angle_deg=20.0, chunk=20000):
    """(n,) number of other reference views whose cloud holds a point of the same lash as
    each point: within ``radius`` mm, at most ``offset`` mm off the line of either point,
    directions within ``max_angle_deg``. A true lash point is found again when another view is
    the reference; a false epipolar match (a ray through one lash meeting another lash in the
    other view) lands where the other views' own matches do not. Pairs are gathered
    ``chunk`` points at a time, so memory stays bounded on dense native-size clouds."""
    n = len(cloud)
    views = np.zeros((n, int(cloud.view.max()) + 1 if n else 1), bool)
    if n == 0:
        return np.zeros(0, int)
    tree = cKDTree(cloud.points)
    min_cos = np.cos(np.radians(max_angle_deg))
    for c0 in range(0, n, chunk):
        near = tree.query_ball_point(cloud.points[c0:c0 + chunk], radius)
        i = np.repeat(np.arange(c0, min(c0 + chunk, n)), [len(x) for x in near])
        j = np.concatenate([np.asarray(x, int) for x in near]) if len(i) else np.zeros(0, int)
        keep = cloud.view[i] != cloud.view[j]
        i, j = i[keep], j[keep]
        di, dj = cloud.directions[i], cloud.directions[j]
        d = cloud.points[j] - cloud.points[i]
        off_i = np.linalg.norm(d - np.sum(d * di, axis=1)[:, None] * di, axis=1)
        off_j = np.linalg.norm(d - np.sum(d * dj, axis=1)[:, None] * dj, axis=1)
        ok = (np.maximum(off_i, off_j) <= offset) & (np.abs(np.sum(di * dj, axis=1)) >= min_cos)
        views[i[ok], cloud.view[j[ok]]] = True
    return views.sum(axis=1)


def affinity(pi, di, pj, dj):
    """Seed eq. 1: |di.dj| |di.e| |dj.e| with e the unit vector from pi to pj.
    Broadcasts over leading axes; 0 where the points coincide."""
    e = pj - pi
    n = np.linalg.norm(e, axis=-1, keepdims=True)
    e = e / np.maximum(n, 1e-12)
    a = np.abs((di * dj).sum(-1)) * np.abs((di * e).sum(-1)) * np.abs((dj * e).sum(-1))
    return np.where(n[..., 0] > 1e-12, a, 0.0)


def confidence(points, directions, *, k=150, chunk=20000):
    """Seed eq. 2: mean affinity of each point with its k nearest neighbours (itself
    excluded). (n, 3), (n, 3) -> (n,)."""
    n = len(points)
    if n < 2:
        return np.zeros(n)
    k = min(k, n - 1)
    tree = cKDTree(points)
    out = np.zeros(n)
    for c0 in range(0, n, chunk):
        p = points[c0:c0 + chunk]
        _, idx = tree.query(p, k=k + 1, workers=-1)
        idx = idx.reshape(len(p), k + 1)[:, 1:]
        a = affinity(p[:, None, :], directions[c0:c0 + chunk, None, :], points[idx], directions[idx])
        out[c0:c0 + chunk] = a.sum(axis=1) / k
    return out


def depth_range(camera, anchors, margin_mm):
    """(zmin, zmax) mm: view-axis depths of the anchors (n, 3) +- margin."""
    _, z = camera.project(anchors)
    z = z[z > 0]
    return float(max(z.min() - margin_mm, 1e-3)), float(z.max() + margin_mm)
