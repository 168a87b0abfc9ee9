"""Scores of reconstructed strands against truth strands (a synthetic capture's
``strands.json`` / ``truth.json``), on strands resampled every ``spacing`` mm.

- point-wise precision / recall / F1 at (d, theta): a point is matched when a point of
  the other set lies within d and their unsigned directions differ by < theta. Per lid:
  precision over the reconstructed points given that lid, recall over the truth points of
  that lid, each against all points of the other set (a lash given the wrong lid still
  counts where it lies);
- strand consistency (HairGS): per truth lash with matched points, the largest share of
  them whose nearest matching reconstructed point lies on one single strand, averaged;
- lash recovery: share of truth lashes with >= 80 % of their points within 0.2 mm of one
  single reconstructed strand; for those, the root error (mm, truth root to that strand's
  root) and the length ratio (that strand's length / the truth lash's)."""

import numpy as np
from scipy.spatial import cKDTree

from lashgen.polyline import densify

THRESHOLDS = ((0.1, 10.0), (0.2, 20.0))
LIDS = ("upper", "lower")


def sample_strands(strands, spacing=0.05):
    """Points (n, 3), unit tangents (n, 3), strand index (n,), lid index (n,) of strands
    (a model.Strands) resampled every ``spacing`` mm."""
    pts, tan, sid, lid = [], [], [], []
    for i, s in enumerate(strands.lashes):
        p = np.asarray(s.points, dtype=np.float64)
        if len(p) < 2:
            continue
        d = densify(p, spacing)
        t = np.gradient(d, axis=0)
        t /= np.maximum(np.linalg.norm(t, axis=1, keepdims=True), 1e-12)
        pts.append(d)
        tan.append(t)
        sid.append(np.full(len(d), i))
        lid.append(np.full(len(d), LIDS.index(s.eyelid)))
    if not pts:
        return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, int), np.zeros(0, int)
    return np.concatenate(pts), np.concatenate(tan), np.concatenate(sid), np.concatenate(lid)


def _pairs(tree_pts, query, radius):
    """(query index, tree index) pairs within radius."""
    if len(tree_pts) == 0 or len(query) == 0:
        return np.zeros(0, int), np.zeros(0, int)
    lists = cKDTree(tree_pts).query_ball_point(query, radius)
    counts = np.array([len(x) for x in lists])
    qi = np.repeat(np.arange(len(query)), counts)
    ti = np.concatenate([np.asarray(x, int) for x in lists]) if counts.sum() else np.zeros(0, int)
    return qi, ti


def matched(query_p, query_t, other_p, other_t, d, theta_deg):
    """Bool (n,): query points with an other point within d whose unsigned direction
    differs by < theta; and the index of the nearest such other point (-1: none)."""
    qi, oi = _pairs(other_p, query_p, d)
    ok = np.abs((query_t[qi] * other_t[oi]).sum(1)) > np.cos(np.radians(theta_deg))
    qi, oi = qi[ok], oi[ok]
    dist = np.linalg.norm(query_p[qi] - other_p[oi], axis=1)
    order = np.lexsort((dist, qi))
    qi, oi = qi[order], oi[order]
    first = np.ones(len(qi), bool)
    first[1:] = qi[1:] != qi[:-1]
    nearest = np.full(len(query_p), -1)
    nearest[qi[first]] = oi[first]
    return nearest >= 0, nearest


def _prf(p, r):
    return {"precision": float(p), "recall": float(r), "f1": float(2 * p * r / (p + r)) if p + r > 0 else 0.0}


def score_strands(recon, truth, *, spacing=0.05, recovery_mm=0.2, recovery_share=0.8):
    """Scores of ``recon`` against ``truth`` (model.Strands); a JSON-ready dict."""
    rp, rt, rs, rl = sample_strands(recon, spacing)
    tp, tt, ts, tl = sample_strands(truth, spacing)
    out = {"spacing_mm": spacing, "recon_lashes": len(recon), "truth_lashes": len(truth), "thresholds": {}}
    for d, th in THRESHOLDS:
        prec_ok, _ = matched(rp, rt, tp, tt, d, th)
        rec_ok, nearest = matched(tp, tt, rp, rt, d, th)
        key = f"{d:g}mm_{th:g}deg"
        res = {"overall": _prf(prec_ok.mean() if len(rp) else 0.0, rec_ok.mean() if len(tp) else 0.0)}
        for li, lid in enumerate(LIDS):
            pm, tm = rl == li, tl == li
            res[lid] = _prf(prec_ok[pm].mean() if pm.any() else 0.0, rec_ok[tm].mean() if tm.any() else 0.0)
        if (d, th) == THRESHOLDS[-1]:
            res["strand_consistency"] = strand_consistency(ts, rec_ok, nearest, rs)
        out["thresholds"][key] = res
    out.update(lash_recovery(recon, truth, tp, ts, rp, rs, radius=recovery_mm, share=recovery_share))
    return out


def strand_consistency(truth_sid, ok, nearest, recon_sid):
    """Mean over truth lashes with matched points of the largest share of those points
    whose nearest match lies on one reconstructed strand."""
    if not ok.any():
        return 0.0
    t = truth_sid[ok]
    r = recon_sid[nearest[ok]]
    key = t.astype(np.int64) * (int(recon_sid.max()) + 1) + r
    uk, cnt = np.unique(key, return_counts=True)
    tk = uk // (int(recon_sid.max()) + 1)
    best = np.zeros(int(t.max()) + 1)
    np.maximum.at(best, tk, cnt)
    total = np.bincount(t, minlength=len(best))
    has = total > 0
    return float((best[has] / total[has]).mean())


def lash_recovery(recon, truth, tp, ts, rp, rs, *, radius=0.2, share=0.8):
    """Lash recovery, root error and length ratio (see module docstring)."""
    n_truth = len(truth)
    res = {"lash_recovery": 0.0, "recovered": 0, "root_error_mm": None, "length_ratio": None}
    if n_truth == 0 or len(rp) == 0:
        return res
    qi, oi = _pairs(rp, tp, radius)
    key = np.unique(qi.astype(np.int64) * (len(recon) + 1) + rs[oi])  # (truth point, recon strand)
    tpt, rstr = key // (len(recon) + 1), key % (len(recon) + 1)
    pair = ts[tpt].astype(np.int64) * (len(recon) + 1) + rstr
    up, cnt = np.unique(pair, return_counts=True)
    tl, rl = up // (len(recon) + 1), up % (len(recon) + 1)
    npts = np.bincount(ts, minlength=n_truth)
    frac = cnt / np.maximum(npts[tl], 1)
    best_frac = np.zeros(n_truth)
    best_r = np.full(n_truth, -1)
    order = np.argsort(frac)
    best_frac[tl[order]] = frac[order]
    best_r[tl[order]] = rl[order]
    rec = best_frac >= share
    res["recovered"] = int(rec.sum())
    res["lash_recovery"] = float(rec.mean())
    if rec.any():
        errs, ratios = [], []
        for ti in np.nonzero(rec)[0]:
            t_pts = np.asarray(truth.lashes[ti].points)
            r_pts = np.asarray(recon.lashes[best_r[ti]].points)
            errs.append(np.linalg.norm(t_pts[0] - r_pts[0]))
            ratios.append(_length(r_pts) / max(_length(t_pts), 1e-9))
        res["root_error_mm"] = {"mean": float(np.mean(errs)), "median": float(np.median(errs))}
        res["length_ratio"] = {"mean": float(np.mean(ratios)), "median": float(np.median(ratios))}
    return res


def _length(p):
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())


def summary_line(scores):
    """One line: F1 at each threshold, consistency and recovery."""
    parts = []
    for key, res in scores["thresholds"].items():
        o = res["overall"]
        parts.append(f"{key}: P {o['precision']:.3f} R {o['recall']:.3f} F1 {o['f1']:.3f}")
    last = list(scores["thresholds"].values())[-1]
    parts.append(f"consistency {last['strand_consistency']:.3f}")
    parts.append(f"recovery {scores['lash_recovery']:.3f} ({scores['recovered']}/{scores['truth_lashes']})")
    return "; ".join(parts)
