"""Stage 3: 2D lash growing in each view (seed 3.3 after Beeler 2012), vectorised over
all lashes of a view at once.

From a seed on a lash's centre line a 2D lash grows both ways in steps of ``step_2d_px``
(at least 1.5 px):
among directions inside a cone of full aperture ``cone_2d_deg`` around the current one it
takes the one whose look-ahead (two steps) has the highest mean probability, then
re-centres the new node across the lash (probability-weighted centroid of a 7 px
profile). It stops where the probability falls below ``min_prob_2d``. Two passes: seeds
at least ``seed_rejection_px`` from any lash already grown (in batches of seeds three
rejection radii apart, until a batch adds under 2 % more lashes), then as many random
seeds again without rejection. 2D lashes whose mean difference from the orientation map
exceeds ``max_angle_diff_deg`` are discarded, and so are those shorter than
``min_length_2d_px``."""

from dataclasses import dataclass

import cv2
import numpy as np

from lashgen.reconstruct.geometry import sample_map
from lashgen.reconstruct.orientation import angle_difference



@dataclass
class Lashes2D:
    """2D lashes of one view in full-image pixels: nodes (m, 2) float, lash (m,) int
    (nodes of a lash are consecutive, in growing order)."""

    nodes: np.ndarray
    lash: np.ndarray

    @property
    def count(self):
        return 0 if len(self.lash) == 0 else int(self.lash.max()) + 1

    def segments(self):
        """Centres (k, 2) and unit directions (k, 2) of the segments between consecutive
        nodes of a lash."""
        same = self.lash[1:] == self.lash[:-1]
        a, b = self.nodes[:-1][same], self.nodes[1:][same]
        d = b - a
        n = np.linalg.norm(d, axis=1, keepdims=True)
        ok = n[:, 0] > 1e-9
        return 0.5 * (a + b)[ok], (d / np.maximum(n, 1e-12))[ok]

    def polylines(self):
        if len(self.lash) == 0:
            return []
        cuts = np.nonzero(np.diff(self.lash))[0] + 1
        return np.split(self.nodes, cuts)


def ridge_seeds(prob, theta, *, min_prob):
    """Candidate seed pixels: probability >= min_prob and a maximum across the local
    orientation (2 px each side). Returns (k, 2) pixel centres (crop coordinates)
    sorted by decreasing probability, and their probabilities."""
    ys, xs = np.nonzero(prob >= min_prob)
    if len(xs) == 0:
        return np.zeros((0, 2)), np.zeros(0)
    p = np.stack([xs + 0.5, ys + 0.5], axis=1)
    t = theta[ys, xs]
    nrm = np.stack([-np.sin(t), np.cos(t)], axis=1)
    v = prob[ys, xs]
    keep = (v >= sample_map(prob, p + 2 * nrm)) & (v >= sample_map(prob, p - 2 * nrm))
    p, v = p[keep], v[keep]
    order = np.argsort(-v, kind="stable")
    return p[order], v[order]


def grow_from(prob, seeds, directions, *, cone_deg, step, min_prob, max_steps, n_dirs=9):
    """Grow 2D lashes one way from seeds (k, 2) along unit directions (k, 2), all at once.

    Returns nodes (max_steps + 1, k, 2) (the seed first) and the number of valid nodes
    per lash (k,)."""
    k = len(seeds)
    pos = np.asarray(seeds, np.float64).copy()
    d = np.asarray(directions, np.float64).copy()
    nodes = np.zeros((max_steps + 1, k, 2))
    nodes[0] = pos
    count = np.ones(k, int)
    active = np.ones(k, bool)
    offs = np.radians(np.linspace(-cone_deg / 2, cone_deg / 2, n_dirs))
    co, so = np.cos(offs), np.sin(offs)
    look = step * np.array([0.5, 1.0, 1.5, 2.0])
    across = np.arange(-3, 4, dtype=np.float64)
    h, w = prob.shape
    for it in range(max_steps):
        idx = np.nonzero(active)[0]
        if len(idx) == 0:
            break
        p, dd = pos[idx], d[idx]
        # candidate directions: rotations of the current one (n, n_dirs, 2)
        cand = np.stack([dd[:, None, 0] * co - dd[:, None, 1] * so, dd[:, None, 0] * so + dd[:, None, 1] * co], -1)
        pts = p[:, None, None, :] + cand[:, :, None, :] * look[None, None, :, None]
        score = sample_map(prob, pts).mean(axis=2) * (0.98 + 0.02 * co)  # ties go straight on
        best = np.argmax(score, axis=1)
        bscore = score[np.arange(len(idx)), best]
        nd = cand[np.arange(len(idx)), best]
        np_ = p + step * nd
        # re-centre across the lash
        nrm = np.stack([-nd[:, 1], nd[:, 0]], axis=1)
        prof = sample_map(prob, np_[:, None, :] + across[None, :, None] * nrm[:, None, :]) ** 2
        shift = (prof * across).sum(axis=1) / np.maximum(prof.sum(axis=1), 1e-9)
        np_ = np_ + np.clip(shift, -1.0, 1.0)[:, None] * nrm
        val = sample_map(prob, np_)
        ok = (bscore >= min_prob) & (val >= min_prob) & (np_[:, 0] > 0) & (np_[:, 1] > 0) \
            & (np_[:, 0] < w) & (np_[:, 1] < h)
        mv = idx[ok]
        pos[mv] = np_[ok]
        step_dir = np_[ok] - p[ok]
        d[mv] = step_dir / np.maximum(np.linalg.norm(step_dir, axis=1, keepdims=True), 1e-12)
        nodes[it + 1, mv] = np_[ok]
        count[mv] += 1
        active[idx[~ok]] = False
    return nodes, count


def grow_both_ways(prob, theta, seeds, *, cone_deg, step, min_prob, max_steps):
    """2D lashes through each seed, grown both ways along the orientation map. Returns a
    list of (j, 2) node arrays (crop coordinates)."""
    if len(seeds) == 0:
        return []
    t = sample_map(theta, seeds, nearest=True)
    d = np.stack([np.cos(t), np.sin(t)], axis=1)
    k = len(seeds)
    both, nboth = grow_from(prob, np.concatenate([seeds, seeds]), np.concatenate([d, -d]), cone_deg=cone_deg,
                            step=step, min_prob=min_prob, max_steps=max_steps)  # both ways in one loop
    fwd, nf, bwd, nb = both[:, :k], nboth[:k], both[:, k:], nboth[k:]
    return [np.concatenate([bwd[1:nb[i], i][::-1], fwd[:nf[i], i]]) for i in range(len(seeds))]


def mean_orientation_error(theta, line):
    """Mean unsigned difference (rad) between a 2D lash's segment directions and the
    orientation map at the segments' centres."""
    d = np.diff(line, axis=0)
    if len(d) == 0:
        return np.pi / 2
    a = np.arctan2(d[:, 1], d[:, 0])
    c = 0.5 * (line[1:] + line[:-1])
    return float(angle_difference(a, sample_map(theta, c, nearest=True)).mean())


def grow_lashes_2d(maps, settings, *, seed=0, index=0):
    """Stage 3 on one view's :class:`ViewMaps`. Returns (Lashes2D in full-image pixels,
    counts dict)."""
    s = settings
    k = s.pixel_scale(maps.camera.width)
    step, rejection, min_len = s.step_2d_px * k, s.seed_rejection_px * k, s.min_length_2d_px * k
    prob, theta = maps.prob, maps.theta
    cand, _ = ridge_seeds(prob, theta, min_prob=s.seed_prob_2d)
    conf_ok = sample_map(maps.conf, cand, nearest=True) >= 0.25 if len(cand) else np.zeros(0, bool)
    cand = cand[conf_ok]
    grow = dict(cone_deg=s.cone_2d_deg, step=max(step, 1.5), min_prob=s.min_prob_2d, max_steps=s.max_steps_2d)
    lines = []
    h, w = prob.shape
    occupied = np.zeros((h, w), np.uint8)
    remaining = cand
    cell = max(3 * rejection, 1.0)
    for _ in range(12):  # first pass, with rejection, in batches
        if len(remaining) == 0:
            break
        keys = np.floor(remaining / cell).astype(np.int64)
        _, first = np.unique(keys[:, 0] * 100003 + keys[:, 1], return_index=True)
        batch = remaining[np.sort(first)]
        # grown together, accepted in seed order: a seed within the rejection radius of a
        # lash accepted before it (in this batch or an earlier one) is rejected
        accepted = 0
        for sd, ln in zip(batch, grow_both_ways(prob, theta, batch, **grow)):
            ix, iy = int(sd[0]), int(sd[1])
            if occupied[min(iy, h - 1), min(ix, w - 1)]:
                continue
            lines.append(ln)
            accepted += 1
            cv2.polylines(occupied, [np.round(ln - 0.5).astype(np.int32)], False, 1,
                          max(1, int(round(2 * rejection))))
        remaining = remaining[occupied[np.minimum(remaining[:, 1].astype(int), h - 1),
                                       np.minimum(remaining[:, 0].astype(int), w - 1)] == 0]
        if accepted < 0.02 * len(lines):  # the batches have run dry
            break
    n_first = len(lines)
    n_second = int(round(s.second_pass_seeds * n_first))
    if n_second and len(cand):
        from lashgen.seeds import stream

        rng = stream(int(seed), "reconstruct.seeds_2d", int(index))
        pick = rng.choice(len(cand), size=min(n_second, len(cand)), replace=False)
        lines.extend(grow_both_ways(prob, theta, cand[np.sort(pick)], **grow))
    max_err = np.radians(s.max_angle_diff_deg)
    kept, too_short, misaligned = [], 0, 0
    for ln in lines:
        if len(ln) < 2 or np.linalg.norm(np.diff(ln, axis=0), axis=1).sum() < min_len:
            too_short += 1
        elif mean_orientation_error(theta, ln) > max_err:
            misaligned += 1
        else:
            kept.append(ln + (maps.x0, maps.y0))
    if kept:
        nodes = np.concatenate(kept)
        lash = np.repeat(np.arange(len(kept)), [len(k) for k in kept])
    else:
        nodes, lash = np.zeros((0, 2)), np.zeros(0, int)
    counts = {"seeds": int(len(cand)), "first_pass": n_first, "second_pass": len(lines) - n_first,
              "too_short": too_short, "misaligned": misaligned, "kept": len(kept)}
    return Lashes2D(nodes, lash), counts
