"""Stage 6: filters of the grown 3D lashes (seed 3.5).

- root end and eyelid from the registered eye: the end nearer either lid's implantation
  area is the root, that lid the lash's eyelid;
- (optional, ``link_gap_mm`` > 0) fragments of one lash are joined end to end;
- fragments shorter than ``min_seed_length_mm`` are removed, and lashes rooted farther than
  ``max_root_distance_mm`` from the lid edges;
- both ends grow on through the probability maps: candidate points one
  ``extend_step_mm`` ahead of the end, in directions inside a cone of full aperture
  ``extend_cone_deg`` around the last segment; the segment to each is projected into the
  views and the mean map value it covers (robust mean over views, as in matching) taken;
  the best candidate is added while that value exceeds ``extend_threshold`` (at a tip,
  once the roots are known, ``extend_tip_threshold``);
- lashes shorter than ``min_length_mm`` are removed (after the end growing: with
  ``min_seed_length_mm`` = ``min_length_mm`` this is the seed's order, shorter lashes
  removed before the end growing);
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


def area_distance(areas, points):
    """Distance (n,) mm of points (n, 3) to the nearer lid's implantation area."""
    return np.min([areas[lid].closest(points)[2] for lid in LIDS], axis=0)


def extend_ends(lines, maps, settings, *, areas=None):
    """Grow both ends of every lash through the probability maps (see module
    docstring). With ``areas`` (the implantation areas) the lines are root -> tip: a tip
    end grows while the maps exceed ``extend_tip_threshold`` (a lash tapers to its tip)
    and, with ``settings.root_stop``, a root end only while each step brings it closer to
    the implantation areas (it stops at the lid instead of running on along the lid
    margin or into the skin). Returns the lines and the total length added (mm)."""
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
        thr = np.full(len(idx), s.extend_threshold)
        if areas is not None:
            thr[idx % 2 == 1] = s.extend_tip_threshold
        grow = bs > thr
        if areas is not None and s.root_stop:
            root = idx % 2 == 0
            if root.any():
                cand = b[np.arange(len(idx)), best][root]
                closer = area_distance(areas, cand) < area_distance(areas, ends[idx[root]])
                grow[root] &= closer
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


def end_directions(lines, *, span_mm=0.3):
    """Both ends of polylines and their outward unit directions.

    lines : list of (k, 3) mm, k >= 2
    span_mm : the direction at an end is from the point about this far back along the line
    Returns ends (n, 2, 3) mm and directions (n, 2, 3), index 0 at ``line[0]``."""
    ends = np.zeros((len(lines), 2, 3))
    dirs = np.zeros((len(lines), 2, 3))
    for i, ln in enumerate(lines):
        ln = np.asarray(ln, dtype=np.float64)
        arc = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(ln, axis=0), axis=1))])
        back = min(max(1, int(np.searchsorted(arc, span_mm))), len(ln) - 1)
        front = max(min(len(ln) - 2, int(np.searchsorted(arc, arc[-1] - span_mm, side="right")) - 1), 0)
        ends[i] = ln[0], ln[-1]
        dirs[i] = ln[0] - ln[back], ln[-1] - ln[front]
    n = np.linalg.norm(dirs, axis=-1, keepdims=True)
    return ends, dirs / np.maximum(n, 1e-12)


def link_candidates(ends, dirs, *, max_gap, max_angle_deg, touch=0.1):
    """End pairs that may join: (m, 2) indices into the flattened ends (2 * line + end)
    and their costs (m,), cheapest first.

    Two ends of different lines join when they are at most ``max_gap`` mm apart, their
    outward directions are opposite within ``max_angle_deg`` and, unless they are closer
    than ``touch`` mm, the gap itself runs along both directions within that angle.
    Cost: the gap (mm) times (1 + the larger of the angles / max_angle_deg)."""
    e, u = ends.reshape(-1, 3), dirs.reshape(-1, 3)
    if len(e) < 4:
        return np.zeros((0, 2), int), np.zeros(0)
    pairs = cKDTree(e).query_pairs(max_gap, output_type="ndarray")
    if len(pairs) == 0:
        return np.zeros((0, 2), int), np.zeros(0)
    a, b = pairs[:, 0], pairs[:, 1]
    keep = a // 2 != b // 2
    a, b = a[keep], b[keep]
    g = e[b] - e[a]
    dist = np.linalg.norm(g, axis=1)
    gn = g / np.maximum(dist, 1e-12)[:, None]
    ang_ends = np.degrees(np.arccos(np.clip(-(u[a] * u[b]).sum(1), -1, 1)))
    ang_a = np.degrees(np.arccos(np.clip((u[a] * gn).sum(1), -1, 1)))
    ang_b = np.degrees(np.arccos(np.clip(-(u[b] * gn).sum(1), -1, 1)))
    near = dist < touch
    ang = np.maximum(ang_ends, np.where(near, 0.0, np.maximum(ang_a, ang_b)))
    ok = ang < max_angle_deg
    a, b, dist, ang = a[ok], b[ok], dist[ok], ang[ok]
    cost = np.maximum(dist, 1e-3) * (1 + ang / max_angle_deg)
    order = np.argsort(cost, kind="stable")
    return np.stack([a, b], axis=1)[order], cost[order]


def link_fragments(lines, *, max_gap, max_angle_deg, maps=None, min_map=0.0, share=1.0):
    """Join fragments of one lash end to end (before the length filter).

    Candidate end pairs (:func:`link_candidates`) are taken cheapest first, each end at
    most once and never closing a loop; with ``maps``, a pair joins only when the gap's
    segment scores above ``min_map`` on the probability maps (:func:`segment_map_score`,
    robust mean over the best ``share`` of the views). Returns the joined polylines (each
    a chain of the input lines, in order along it) and the number of joins."""
    lines = [np.asarray(ln, dtype=np.float64) for ln in lines if len(ln) >= 2]
    if len(lines) < 2:
        return lines, 0
    ends, dirs = end_directions(lines)
    pairs, _ = link_candidates(ends, dirs, max_gap=max_gap, max_angle_deg=max_angle_deg)
    if len(pairs) and maps is not None and min_map > 0:
        e = ends.reshape(-1, 3)
        ok = segment_map_score(maps, e[pairs[:, 0]], e[pairs[:, 1]], share=share) > min_map
        pairs = pairs[ok]
    partner = np.full(2 * len(lines), -1)
    root = np.arange(len(lines))

    def find(i):
        while root[i] != i:
            root[i] = root[root[i]]
            i = root[i]
        return i

    joins = 0
    for a, b in pairs:
        if partner[a] >= 0 or partner[b] >= 0:
            continue
        ra, rb = find(a // 2), find(b // 2)
        if ra == rb:
            continue
        root[ra] = rb
        partner[a], partner[b] = b, a
        joins += 1
    out, used = [], np.zeros(len(lines), bool)
    for i in range(len(lines)):
        if used[i] or (partner[2 * i] >= 0 and partner[2 * i + 1] >= 0):
            continue
        # i has a free end: walk the chain from it
        free = 2 * i if partner[2 * i] < 0 else 2 * i + 1
        parts, end = [], free
        while True:
            j = end // 2
            used[j] = True
            parts.append(lines[j] if end % 2 == 0 else lines[j][::-1])
            nxt = partner[2 * j + 1 - end % 2]
            if nxt < 0:
                break
            end = nxt
        out.append(np.concatenate(parts))
    return out, joins


def apply_filters(raw, areas, maps, settings):
    """Stage 6 on the grown polylines ``raw`` (list of (k, 3) mm): the steps of the module
    docstring in order. Returns the kept lines (root -> tip), their eyelids and counts."""
    s = settings
    counts = {"grown": len(raw)}
    lines = [np.asarray(x, dtype=np.float64) for x in raw if len(x) >= 2]
    if s.link_gap_mm > 0:
        lines, counts["links"] = link_fragments(lines, max_gap=s.link_gap_mm, max_angle_deg=s.link_angle_deg,
                                                maps=maps, min_map=s.extend_threshold, share=s.extend_views)
    lines, _, rootd = orient_to_roots(lines, areas)
    lengths = np.array([polyline_length(ln) for ln in lines])
    short = lengths < s.min_seed_length_mm
    far = ~short & (rootd > s.max_root_distance_mm)
    counts.update(too_short=int(short.sum()), root_too_far=int(far.sum()))
    lines = [ln for ln, k in zip(lines, ~short & ~far) if k]
    lines, added = extend_ends(lines, maps, s, areas=areas)
    counts["extended_mm"] = round(added, 3)
    lengths = np.array([polyline_length(ln) for ln in lines])
    counts["too_short_extended"] = int((lengths < s.min_length_mm).sum())
    lines = [ln for ln, length in zip(lines, lengths) if length >= s.min_length_mm]
    kept = remove_duplicates(lines, threshold=s.duplicate_mm)
    counts["duplicates"] = len(lines) - len(kept)
    lines, lids, _ = orient_to_roots([lines[i] for i in kept], areas)
    return lines, lids, counts
