"""Stage 6: filters of the grown 3D lashes (seed 3.5).

- root end and eyelid from the registered eye: the end nearer either lid's implantation
  area is the root, that lid the lash's eyelid;
- lashes shorter than ``min_length_mm`` and lashes rooted farther than
  ``max_root_distance_mm`` from the lid edges are removed;
- both ends grow on through the probability maps: candidate points one
  ``extend_step_mm`` ahead of the end, in directions inside a cone of full aperture
  ``extend_cone_deg`` around the last segment; the segment to each is projected into the
  views and the mean map value it covers (robust mean over views, as in matching) taken;
  the best candidate is added while that value exceeds ``extend_threshold``;
- of two lashes closer than ``duplicate_mm`` on average the shorter is removed."""

import numpy as np
from scipy.spatial import cKDTree

from lashgen.reconstruct.geometry import robust_mean
from lashgen.polyline import densify

LIDS = ("upper", "lower")


def polyline_length(line):
    return float(np.linalg.norm(np.diff(line, axis=0), axis=1).sum()) if len(line) > 1 else 0.0


def orient_to_roots(lines, areas):
    """Order each polyline root -> tip and give its eyelid.

    lines : list of (k, 3); areas : {"upper": ImplantationArea, "lower": ...}
    Returns (lines, eyelid list, root distance (n,) mm)."""
    if not lines:
        return [], [], np.zeros(0)
    ends = np.array([[ln[0], ln[-1]] for ln in lines])  # (n, 2, 3)
    d = np.stack([areas[lid].closest(ends.reshape(-1, 3))[2].reshape(-1, 2) for lid in LIDS], axis=-1)  # (n,2,lid)
    best = d.reshape(len(lines), -1).argmin(axis=1)
    end, lid = best // 2, best % 2
    out = [ln[::-1].copy() if e == 1 else ln for ln, e in zip(lines, end)]
    return out, [LIDS[i] for i in lid], d.reshape(len(lines), -1).min(axis=1)


def cone_directions(axis, aperture_deg, *, rings=2, per_ring=8):
    """Unit directions (n, m, 3) inside cones of full aperture around axes (n, 3): the
    axis and ``rings`` rings of ``per_ring`` directions."""
    axis = axis / np.linalg.norm(axis, axis=1, keepdims=True)
    helper = np.where(np.abs(axis[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]])
    u = np.cross(axis, helper)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    v = np.cross(axis, u)
    dirs = [axis]
    half = np.radians(aperture_deg / 2)
    for r in range(1, rings + 1):
        a = half * r / rings
        for k in range(per_ring):
            phi = 2 * np.pi * (k + 0.5 * (r % 2)) / per_ring
            dirs.append(np.cos(a) * axis + np.sin(a) * (np.cos(phi) * u + np.sin(phi) * v))
    return np.stack(dirs, axis=1)


def segment_map_score(maps, a, b, *, share, samples=5):
    """Robust mean over views of the maps' mean along the segments a -> b (..., 3)."""
    t = np.linspace(0, 1, samples + 1)[1:]
    pts = a[..., None, :] + t[:, None] * (b - a)[..., None, :]
    vals = np.zeros((len(maps),) + a.shape[:-1], np.float32)
    for i, m in enumerate(maps):
        uv, z = m.project(pts)
        vals[i] = np.where(z > 0, m.sample("prob", uv), 0.0).mean(axis=-1)
    return robust_mean(vals, share)


def extend_ends(lines, maps, settings):
    """Grow both ends of every lash through the probability maps (see module
    docstring). Returns the lines and the total length added (mm)."""
    s = settings
    if not lines or s.max_extend_mm <= 0:
        return lines, 0.0
    heads = [[], []]  # points added at the start / the end of each line
    n = len(lines)
    ends = np.array([[ln[0], ln[-1]] for ln in lines]).reshape(-1, 3)
    prev = []
    for ln in lines:
        back = min(len(ln) - 1, 2)
        prev.append([ln[back], ln[-1 - back]])
    prev = np.array(prev).reshape(-1, 3)
    axis = ends - prev
    ok = np.linalg.norm(axis, axis=1) > 1e-9
    axis[~ok] = [0, 0, 1]
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    active = ok.copy()
    added = [[] for _ in range(2 * n)]
    for _ in range(int(np.ceil(s.max_extend_mm / s.extend_step_mm))):
        idx = np.nonzero(active)[0]
        if len(idx) == 0:
            break
        dirs = cone_directions(axis[idx], s.extend_cone_deg)  # (k, m, 3)
        a = np.broadcast_to(ends[idx, None, :], dirs.shape)
        b = a + s.extend_step_mm * dirs
        score = segment_map_score(maps, a, b, share=s.extend_views)
        best = np.argmax(score, axis=1)
        bs = score[np.arange(len(idx)), best]
        grow = bs > s.extend_threshold
        gi = idx[grow]
        newp = b[np.arange(len(idx)), best][grow]
        axis[gi] = dirs[np.arange(len(idx)), best][grow]
        ends[gi] = newp
        for j, p in zip(gi, newp):
            added[j].append(p)
        active[idx[~grow]] = False
    out, total = [], 0.0
    for i, ln in enumerate(lines):
        start = np.array(added[2 * i][::-1]).reshape(-1, 3)
        end = np.array(added[2 * i + 1]).reshape(-1, 3)
        total += (len(start) + len(end)) * s.extend_step_mm
        out.append(np.concatenate([start, ln, end]))
    return out, total


def remove_duplicates(lines, *, threshold, spacing=0.05):
    """Of two lashes closer than ``threshold`` on average (mean distance from the
    shorter's points to the longer), the shorter goes. Returns the kept indices."""
    if not lines:
        return []
    lengths = np.array([polyline_length(ln) for ln in lines])
    dense = [densify(ln, spacing) for ln in lines]
    ids = np.repeat(np.arange(len(lines)), [len(d) for d in dense])
    allp = np.concatenate(dense)
    tree = cKDTree(allp)
    removed = np.zeros(len(lines), bool)
    for i in np.argsort(lengths, kind="stable"):  # shortest first
        near = np.unique(ids[np.concatenate([np.asarray(x, int) for x in
                                             tree.query_ball_point(dense[i], threshold * 3)])])
        for j in near:
            if j == i or removed[j] or lengths[j] < lengths[i]:
                continue
            dj, _ = cKDTree(dense[j]).query(dense[i])
            if dj.mean() < threshold:
                removed[i] = True
                break
    return [i for i in range(len(lines)) if not removed[i]]


def resample(line, spacing):
    """A polyline resampled every ~``spacing`` mm, ends kept."""
    return densify(line, spacing)
