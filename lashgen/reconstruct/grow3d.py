"""Stage 5: 3D lash growing in the directional point cloud (seed 3.5).

The point with the highest confidence seeds a lash, which grows both ways along its
direction: the candidates are the cloud points inside a closed cone of length
``cone_3d_length_mm`` and full aperture ``cone_3d_deg`` ahead of the current point; the
next point and direction are their affinity-weighted averages (eq. 3; directions
flipped to agree first). The start point and the candidates leave the cloud; growing
stops on a side when fewer than ``min_candidates`` remain in the cone. The next seed is
the remaining point of highest confidence farther than ``seed_rejection_mm`` from every
lash grown so far, until no seed is left."""

import numpy as np
from scipy.spatial import cKDTree

from lashgen.polyline import densify
from lashgen.reconstruct.match3d import affinity


def _grow_side(tree, pts, dirs, alive, p, d, *, length, cos_half, min_candidates, max_steps=400):
    out = []
    for _ in range(max_steps):
        idx = np.asarray(tree.query_ball_point(p, length), dtype=np.int64)
        if len(idx) == 0:
            break
        idx = idx[alive[idx]]
        v = pts[idx] - p
        dist = np.linalg.norm(v, axis=1)
        fwd = v @ d
        inside = (dist > 1e-9) & (fwd >= cos_half * dist)
        idx = idx[inside]
        if len(idx) < min_candidates:
            break
        dj = dirs[idx] * np.sign(dirs[idx] @ d)[:, None]
        w = affinity(p[None, :], d[None, :], pts[idx], dj)
        alive[idx] = False
        if w.sum() <= 1e-12:
            break
        p_new = (w[:, None] * pts[idx]).sum(0) / w.sum()
        d_new = (w[:, None] * dj).sum(0)
        if np.linalg.norm(p_new - p) < 1e-6 or np.linalg.norm(d_new) < 1e-9:
            break
        d = d_new / np.linalg.norm(d_new)
        p = p_new
        out.append(p)
    return out


def grow_lashes_3d(cloud, settings, *, progress=None):
    """Stage 5 on a PointCloud with confidences. Returns a list of (k, 2+) point arrays
    (polylines, unordered ends) and counts."""
    s = settings
    n = len(cloud)
    if n == 0:
        return [], {"lashes": 0, "seeds_rejected": 0}
    pts, dirs = cloud.points, cloud.directions
    tree = cKDTree(pts)
    alive = np.ones(n, bool)
    seedable = np.ones(n, bool)
    order = np.argsort(-cloud.confidence, kind="stable")
    cos_half = np.cos(np.radians(s.cone_3d_deg / 2))
    lashes, rejected, done = [], 0, 0
    for i in order:
        done += 1
        if not (alive[i] and seedable[i]):
            continue
        alive[i] = False
        p, d = pts[i].copy(), dirs[i] / np.linalg.norm(dirs[i])
        kw = dict(length=s.cone_3d_length_mm, cos_half=cos_half, min_candidates=s.min_candidates)
        a = _grow_side(tree, pts, dirs, alive, p, d, **kw)
        b = _grow_side(tree, pts, dirs, alive, p, -d, **kw)
        line = np.array(a[::-1] + [p] + b)
        if len(line) < 2:
            rejected += 1
            continue
        lashes.append(line)
        # no later seed within seed_rejection_mm of this lash
        dense = densify(line, 0.05)
        near = tree.query_ball_point(dense, s.seed_rejection_mm)
        hit = np.unique(np.concatenate([np.asarray(x, dtype=np.int64) for x in near])) if len(near) else []
        seedable[hit] = False
        if progress and len(lashes) % 50 == 0:
            progress(done, n)
    if progress:
        progress(n, n)
    return lashes, {"lashes": len(lashes), "seeds_without_growth": rejected}
