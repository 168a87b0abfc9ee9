"""Strands made ready for the per-lash fit (section 4.3): checked, assigned to an
eyelid, oriented root first and reduced to k points spread evenly along each strand.

A reconstructed strand can come in either direction and, from files without an eyelid
field, with the wrong lid. The root is the end nearest an implantation area; the lid is
the file's unless the other lid's area is clearly nearer the root (``lids="auto"``).
Strands that cannot be fitted (fewer than two points, non-finite coordinates, zero
length, root far from both implantation areas) are skipped with a reason, never fitted.

Everything runs on all strands at once: the ragged input is concatenated once, and the
per-strand work (arc length, point picking, closest points) is done on flat arrays.
"""

from dataclasses import dataclass, field

import numpy as np

from lashgen.errors import LashgenError
from lashgen.model.params import LIDS

LID_CHOICES = ("auto", "file", "nearest")
# with lids="auto", a strand moves to the other lid only if that lid's implantation area
# is nearer its root by more than this (mm); at the eye corners both areas meet
RELABEL_MARGIN = 0.5


@dataclass
class PreparedStrands:
    """Fittable strands, root first, as ``k`` of their points spread evenly in arc length.

    points (n, k, 3) mm; weight (n, k) 1, or 0 for a repeated point (strands with fewer
    than k points); eyelid (n,) int8 (0 upper, 1 lower); index (n,) int, position of
    each strand in the input; flipped (n,) bool, the input ran tip -> root; root_gap (n,) mm,
    distance of the root point to its implantation area; arc_length (n,) mm, polyline
    length; n_points (n,) int, input points; radius (n, k) mm, albedo (n, k, 3),
    melanin (n, k, 2), NaN rows for strands without that attribute (None when no strand
    has it); skipped: list of (input index, reason); relabelled: input indices whose lid
    was changed.
    """

    points: np.ndarray
    weight: np.ndarray
    eyelid: np.ndarray
    index: np.ndarray
    flipped: np.ndarray
    root_gap: np.ndarray
    arc_length: np.ndarray
    n_points: np.ndarray
    radius: np.ndarray | None = None
    albedo: np.ndarray | None = None
    melanin: np.ndarray | None = None
    skipped: list = field(default_factory=list)
    relabelled: list = field(default_factory=list)
    n_input: int = 0

    def __len__(self):
        return len(self.index)


def _segment_ids(counts):
    """Strand id of every concatenated point, and each strand's first flat index."""
    counts = np.asarray(counts, dtype=np.int64)
    start = np.concatenate([[0], np.cumsum(counts)[:-1]])
    return np.repeat(np.arange(len(counts)), counts), start


def pick_points(flat, counts, k):
    """Pick ``k`` points of each ragged polyline, as evenly spread in arc length as its
    own points allow: for k equally spaced arc-length targets, the nearest input point.
    Input points are kept as they are (no interpolation onto chords of a curved strand);
    a strand with fewer than k points gets its points repeated, with weight 0 on repeats.

    Parameters
    ----------
    flat : (N, 3) float, all polylines' points concatenated; counts : (n,) int >= 2
    k : int >= 2

    Returns
    -------
    index : (n, k) int into flat; weight : (n, k) float, 1 or 0; arc_length : (n,) mm
    """
    counts = np.asarray(counts, dtype=np.int64)
    sid, start = _segment_ids(counts)
    n = len(counts)
    seg = np.zeros(len(flat))
    if len(flat) > 1:
        inside = sid[:-1] == sid[1:]
        seg[:-1] = np.where(inside, np.linalg.norm(np.diff(flat, axis=0), axis=1), 0.0)
    cum = np.cumsum(seg) - seg  # arc length at each point, running over all strands
    cum_local = cum - cum[start][sid]
    total = cum_local[start + counts - 1]
    # one monotonic key over all strands: strand id * big + local arc length
    big = float(total.max(initial=0.0)) + 1.0
    key = sid * big + cum_local
    target = np.linspace(0.0, 1.0, k)[None, :] * total[:, None]
    tkey = (np.arange(n)[:, None] * big + target).ravel()
    j = np.searchsorted(key, tkey, side="right") - 1
    j = np.clip(j, np.repeat(start, k), np.repeat(start + counts - 2, k))  # a segment of the same strand
    j = np.where(tkey - key[j] > key[j + 1] - tkey, j + 1, j).reshape(n, k)
    weight = np.ones((n, k))
    weight[:, 1:] = np.diff(j, axis=1) > 0
    return j, weight, total


def _attribute(strands, name, width):
    """Concatenated per-point attribute of the strands that carry it (NaN elsewhere);
    None when none does."""
    if not any(getattr(s, name) is not None for s in strands):
        return None
    rows = []
    for s in strands:
        a = getattr(s, name)
        shape = (len(s.points),) if width is None else (len(s.points), width)
        rows.append(np.full(shape, np.nan) if a is None or np.shape(a) != shape
                    else np.asarray(a, dtype=np.float64))
    return np.concatenate(rows)


def _nothing(samples, skipped, n_input):
    """PreparedStrands with no strand (every one skipped)."""
    k = int(samples)
    return PreparedStrands(points=np.empty((0, k, 3)), weight=np.empty((0, k)), eyelid=np.empty(0, dtype=np.int8),
                           index=np.empty(0, dtype=np.int64), flipped=np.empty(0, dtype=bool), root_gap=np.empty(0),
                           arc_length=np.empty(0), n_points=np.empty(0, dtype=np.int64),
                           skipped=sorted(skipped.items()), n_input=n_input)


def prepare_strands(strands, eye, *, samples=24, max_gap=2.0, lids="auto", source="strands"):
    """Check, orient and assign strands, and pick the points the fit uses.

    Parameters
    ----------
    strands : Strands or list of Strand
    eye : EyeRegion the lashes grew on
    samples : int >= 4, points kept per strand (spread evenly in arc length)
    max_gap : float > 0, mm; strands whose root is farther than this from both
        implantation areas are skipped
    lids : 'auto' (file's lid unless the other area is nearer by > RELABEL_MARGIN),
        'file' (always the file's) or 'nearest' (the nearer area)
    source : name used in error messages

    Returns
    -------
    PreparedStrands (possibly empty: every strand skipped)
    """
    if lids not in LID_CHOICES:
        raise ValueError(f"lids must be one of {LID_CHOICES}, got {lids!r}")
    if int(samples) < 4:
        raise ValueError(f"samples must be >= 4, got {samples}")
    lashes = list(getattr(strands, "lashes", strands))
    if not lashes:
        raise LashgenError(f"{source}: no strands to fit (the strand set is empty)")
    counts = np.array([len(np.atleast_2d(s.points)) if np.size(s.points) else 0 for s in lashes])
    bad_shape = np.array([np.ndim(s.points) != 2 or np.shape(s.points)[-1] != 3 for s in lashes])
    counts[bad_shape] = 0
    label = np.array([LIDS.index(s.eyelid) if s.eyelid in LIDS else 0 for s in lashes], dtype=np.int8)
    skipped = {}
    for i in np.nonzero(bad_shape)[0]:
        skipped[int(i)] = "points are not an (n, 3) array"
    flat = np.concatenate([np.asarray(s.points, dtype=np.float64).reshape(-1, 3)
                           for s, b in zip(lashes, bad_shape) if not b] or [np.empty((0, 3))])
    ok_shape = ~bad_shape
    sid, start = _segment_ids(counts[ok_shape])
    ids = np.nonzero(ok_shape)[0]
    finite = np.ones(len(ids), dtype=bool)
    if len(flat):
        np.logical_and.at(finite, sid, np.isfinite(flat).all(axis=1))
    for i in ids[~finite]:
        skipped[int(i)] = "non-finite point coordinates (NaN or inf)"
    for i in ids[finite & (counts[ids] < 2)]:
        skipped[int(i)] = f"{counts[i]} point(s): a strand needs at least 2"
    keep = finite & (counts[ids] >= 2)
    # arc length per strand (segments joining two points of the same strand only)
    arc = np.zeros(len(ids))
    if len(flat) > 1:
        inside = sid[:-1] == sid[1:]
        seg = np.linalg.norm(np.diff(np.nan_to_num(flat), axis=0), axis=1)
        np.add.at(arc, sid[:-1][inside], seg[inside])
    for i in ids[keep & (arc <= 1e-6)]:
        skipped[int(i)] = "zero length (all points coincide)"
    keep &= arc > 1e-6

    sel = ids[keep]
    if not len(sel):
        return _nothing(samples, skipped, len(lashes))
    pt_mask = np.repeat(keep, counts[ids])
    flat = flat[pt_mask]
    cnt = counts[sel]
    sid, start = _segment_ids(cnt)
    first, last = flat[start], flat[start + cnt - 1]
    # distances of both ends to both implantation areas: (lid, end, strand)
    dist = eye.lid_distances(np.concatenate([first, last])).T.reshape(len(LIDS), 2, -1)
    near = dist.min(axis=0)  # (end, strand): nearest area
    flipped = near[1] < near[0]
    end = flipped.astype(int)
    rows = np.arange(len(sel))
    d_lid = dist[:, end, rows]  # (lid, strand) at the root end
    lab = label[sel]
    nearest = np.argmin(d_lid, axis=0).astype(np.int8)
    if lids == "file":
        lid = lab
    elif lids == "nearest":
        lid = nearest
    else:
        other = 1 - lab
        lid = np.where(d_lid[other, rows] + RELABEL_MARGIN < d_lid[lab, rows], other, lab).astype(np.int8)
    gap = d_lid[lid, rows]
    far = gap > max_gap
    for j in np.nonzero(far)[0]:
        skipped[int(sel[j])] = (f"root {gap[j]:.2f} mm from the {LIDS[lid[j]]} implantation area "
                                f"(limit {max_gap:g} mm)")
    relabelled = [int(i) for i in sel[(lid != lab) & ~far]]

    # flip reversed strands in the flat arrays: reverse the point order inside each
    pos = np.arange(len(flat)) - start[sid]
    rev = np.where(flipped[sid], start[sid] + cnt[sid] - 1 - pos, np.arange(len(flat)))
    extras = {}
    for name, width in (("radius", None), ("albedo", 3), ("melanin", 2)):
        a = _attribute([lashes[i] for i in sel], name, width)
        extras[name] = None if a is None else a[rev]
    flat = flat[rev]
    use = ~far
    keep_pts = use[sid]
    cnt_use = cnt[use]
    if not use.any():
        return _nothing(samples, skipped, len(lashes))
    idx, weight, total = pick_points(flat[keep_pts], cnt_use, int(samples))
    res = {name: (None if a is None else a[keep_pts][idx]) for name, a in extras.items()}
    return PreparedStrands(points=flat[keep_pts][idx], weight=weight, eyelid=lid[use], index=sel[use],
                           flipped=flipped[use], root_gap=gap[use], arc_length=total, n_points=cnt_use,
                           radius=res.get("radius"), albedo=res.get("albedo"), melanin=res.get("melanin"),
                           skipped=sorted(skipped.items()), relabelled=relabelled, n_input=len(lashes))
