"""Synthetic strands with the defects of real reconstructions, for round-trip tests and
the benchmark: position noise, a gap between root and skin, tips cut short.

The strands are drawn from a LashSet's exact arcs, so the truth of every defect is known:
a strand that starts ``gap`` mm up its lash ('cut' gap) or is moved ``gap`` mm along its
initial direction ('shift' gap), or that stops ``cut`` (fraction of the length) short of
the tip, whose remaining length is then the truth.
"""

import numpy as np

from lashgen.model.lash import arc_yz, root_rotation
from lashgen.model.profiles import evaluate_rows
from lashgen.model.strands import EYELIDS, Strand, Strands

GAP_MODES = ("cut", "shift")


def arc_points(lashes, start, stop, samples):
    """Points of each lash's arc between arc lengths start and stop.

    Parameters
    ----------
    lashes : LashSet
    start, stop : (n,) float, mm, 0 <= start < stop <= length
    samples : int >= 2

    Returns
    -------
    points (n, samples, 3) mm, initial tangents (n, 3)
    """
    t = np.linspace(0.0, 1.0, int(samples))
    s = start[:, None] + (stop - start)[:, None] * t[None, :]
    y, z = arc_yz(s, np.radians(lashes.curvature)[:, None])
    m = lashes.frames @ root_rotation(lashes.yaw, lashes.pitch, lashes.roll)
    points = lashes.roots[:, None] + y[..., None] * m[:, None, :, 1] + z[..., None] * m[:, None, :, 2]
    return points, m[:, :, 2]


def defective_strands(lashes, rng, *, samples=16, noise=0.0, gap=0.0, gap_mode="cut", cut=0.0,
                      reverse=False, appearance=False):
    """Strands of a LashSet with reconstruction defects, and the true lengths.

    Parameters
    ----------
    lashes : LashSet
    rng : numpy Generator or int (noise)
    samples : int >= 2, points per strand
    noise : float >= 0, mm, sd of Gaussian noise added to every coordinate
    gap : float >= 0, mm; gap_mode 'cut' starts the strand gap mm up the lash (root part
        missing), 'shift' moves the whole strand gap mm along its initial direction
    cut : float in [0, 1), fraction of each lash's length missing at the tip
    reverse : store every other strand tip first
    appearance : add radius, albedo and melanin per point (from the lashes' profiles)

    Returns
    -------
    Strands, true length (n,) mm of what the strands show (length x (1 - cut))
    """
    if gap_mode not in GAP_MODES:
        raise ValueError(f"gap_mode must be one of {GAP_MODES}, got {gap_mode!r}")
    rng = np.random.default_rng(rng)
    n = len(lashes)
    length = lashes.length * (1.0 - float(cut))
    start = np.full(n, float(gap)) if gap_mode == "cut" else np.zeros(n)
    start = np.minimum(start, 0.5 * length)
    pts, t0 = arc_points(lashes, start, length, samples)
    if gap_mode == "shift":
        pts = pts + float(gap) * t0[:, None]
    if noise > 0:
        pts = pts + rng.normal(0.0, float(noise), pts.shape)
    frac = np.linspace(0.0, 1.0, int(samples))[None, :] * (length - start)[:, None] / lashes.length[:, None] \
        + (start / lashes.length)[:, None]
    radii = albedo = melanin = None
    if appearance:
        radii, albedo, melanin = (evaluate_rows(c, frac) for c in (lashes.thickness, lashes.albedo, lashes.melanin))
    out = []
    for i in range(n):
        order = slice(None, None, -1) if reverse and i % 2 else slice(None)
        out.append(Strand(EYELIDS[int(lashes.eyelid[i])], pts[i][order],
                          None if radii is None else radii[i][order],
                          None if albedo is None else albedo[i][order],
                          None if melanin is None else melanin[i][order]))
    return Strands(out), length
