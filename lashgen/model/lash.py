"""Single-lash geometry (section 4.1): a circular arc from its root.

In the root's base frame (columns b_x, b_y, b_z of the implantation area) a lash with
all angles 0 leaves the root along +b_z and curls towards +b_y (away from the eye
opening) with constant curvature. Then, in this order:
  roll  turns the curl plane about the initial direction (> 0 towards -b_x, i.e. the
        outer corner),
  pitch tilts the initial direction from b_z towards +b_y (lift),
  yaw   tilts it from b_z towards -b_x (> 0 towards the outer corner, as in the paper's
        Appendix A where outer lashes have 'great yaw').
Everything is computed in root-frame coordinates and mapped to the eye frame with the
frame matrix, so a mirrored frame (right eye) mirrors the lash.
"""

import numpy as np

from lashgen.model import profiles


# below this |curvature x arc length| (rad) the arc's series are exact to double precision:
# the first terms left out, (ks)^4 / 120 and (ks)^4 / 360 relative, are < 1e-18
_SERIES_TURN = 1e-4


def _arc_terms(s, k):
    """y, z of ``arc_yz`` and the sin(ks), sin^2(ks / 2) they were made of."""
    s = np.asarray(s, dtype=np.float64)
    k = np.asarray(k, dtype=np.float64)
    ks = k * s
    small = np.abs(ks) < _SERIES_TURN
    k_safe = np.where(np.abs(k) > 0, k, 1.0)
    sin = np.sin(ks)
    half_sq = np.sin(0.5 * ks) ** 2
    z = np.where(small, s * (1 - ks * ks / 6), sin / k_safe)
    y = np.where(small, 0.5 * ks * s * (1 - ks * ks / 12), 2.0 * half_sq / k_safe)
    return y, z, sin, half_sq


def arc_yz(s, k):
    """Local (y, z) of the point at arc length s on canonical arcs of curvature k.

    The closed form of the circle, y = (1 - cos ks) / k = 2 sin^2(ks / 2) / k and
    z = sin(ks) / k, written with the half-angle so that nothing cancels; where |ks| is
    below ``_SERIES_TURN`` (and at k = 0, a straight lash) their series
    y = ks s / 2 (1 - (ks)^2 / 12), z = s (1 - (ks)^2 / 6), exact there to double precision.

    Parameters
    ----------
    s : (...) float, mm; k : (...) float, rad/mm (broadcast with s)

    Returns
    -------
    y, z : (...) float, mm (the arc starts at the origin along +z and curls to +y)
    """
    y, z, _, _ = _arc_terms(s, k)
    return y, z


def arc_local(length, curvature, samples):
    """Points and unit tangents of canonical arcs (initial direction +z, curling to +y).

    Parameters
    ----------
    length : (n,) float, mm
    curvature : (n,) float, deg/mm; 0 gives a straight lash
    samples : int >= 2, points per lash, equally spaced in arc length

    Returns
    -------
    points : (n, samples, 3) float, mm; tangents : (n, samples, 3) float
    """
    length = np.asarray(length, dtype=np.float64)
    k = np.radians(np.asarray(curvature, dtype=np.float64))[:, None]
    s = length[:, None] * np.linspace(0.0, 1.0, int(samples))[None, :]
    y, z, sin, half_sq = _arc_terms(s, k)
    zero = np.zeros_like(s)
    points = np.stack([zero, y, z], axis=-1)
    tangents = np.stack([zero, sin, 1.0 - 2.0 * half_sq], axis=-1)  # (0, sin ks, cos ks)
    return points, tangents


def root_rotation(yaw, pitch, roll):
    """Rotation (n, 3, 3) in root-frame coordinates: R_y(-yaw) R_x(-pitch) R_z(roll).
    Angles (n,) in degrees."""
    y, p, r = (np.radians(np.asarray(a, dtype=np.float64)) for a in (yaw, pitch, roll))
    cy, sy, cp, sp, cr, sr = np.cos(y), np.sin(y), np.cos(p), np.sin(p), np.cos(r), np.sin(r)
    # closed form of the product, written out to keep it one array operation per entry
    rows = [cy * cr + sy * sp * sr, sy * sp * cr - cy * sr, -sy * cp,
            cp * sr, cp * cr, sp,
            sy * cr - cy * sp * sr, -sy * sr - cy * sp * cr, cy * cp]
    return np.stack(rows, axis=-1).reshape(-1, 3, 3)


def lash_curves(roots, frames, length, curvature, yaw, pitch, roll, *, samples=16):
    """Centre lines of lashes in the eye frame.

    Parameters
    ----------
    roots : (n, 3) float, mm
    frames : (n, 3, 3) float, columns b_x, b_y, b_z
    length : (n,) mm; curvature : (n,) deg/mm; yaw, pitch, roll : (n,) deg
    samples : int >= 2

    Returns
    -------
    points : (n, samples, 3) float, mm; tangents : (n, samples, 3) float, unit
    """
    if int(samples) < 2:
        raise ValueError(f"samples must be >= 2, got {samples}")
    local_p, local_t = arc_local(length, curvature, samples)
    m = np.asarray(frames) @ root_rotation(yaw, pitch, roll)  # (n, 3, 3)
    mt = np.swapaxes(m, 1, 2)
    points = local_p @ mt + np.asarray(roots)[:, None, :]
    tangents = local_t @ mt
    return points, tangents


def along_lash(control, samples):
    """Profile control points along the lash (n, p[, c]) evaluated at ``samples`` points
    equally spaced root -> tip: (n, samples[, c])."""
    control = np.asarray(control, dtype=np.float64)
    x = np.linspace(0.0, 1.0, int(samples))
    if control.ndim == 2:
        return profiles.evaluate(control, x)
    return np.moveaxis(profiles.evaluate(np.moveaxis(control, 1, -1), x), -1, 1)
