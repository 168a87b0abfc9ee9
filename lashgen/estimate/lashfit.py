"""Per-lash fit of the arc model to 3D strands (section 4.3, 'Eyelash Parameter
Estimation').

Every strand gets the seven parameters of one model lash: root (u, v) on its eyelid's
implantation area, length (mm), curvature (deg/mm) and yaw, pitch, roll (deg), with the
conventions of ``lashgen.model.lash``. As in the paper the fit starts at the (u, v) of
the implantation-area point nearest the strand's root and minimises a Chamfer distance
between the model lash and the strand, with the parameters kept in plausible bounds and
the root on the implantation area (``ImplantationArea.lookup`` clamps (u, v) onto it).

Objective (per lash, mm^2), a Chamfer distance made robust to the gap between strand and
skin: the mean squared distance of the strand's points to the model arc (exact closest
points on a circle, from the strand's own points, never interpolated onto chords), plus
what the other half of the Chamfer distance (model points to the strand) adds to that on
an arc the strand covers: a penalty on the model tip running past the strand's tip (the
normal part of that half would measure the model against the strand's straight chords
and pull curved lashes inwards). The stretch of model lash between the skin and the
strand's first point, which the symmetric Chamfer distance would charge, is free except
for a prior: a half-normal of scale GAP_SCALE weighted by the strand's own noise, zero on
clean strands (a strand whose root part is missing is fitted by the lash that reaches the
skin, exactly), and on noisy ones what stops the roots of lashes that leave the skin at a
grazing angle from sliding along it.

Optimiser: Levenberg-Marquardt on all lashes at once (batched 7 x 7 normal equations),
with forward-difference Jacobians in length, curvature and angles and central
differences of the (u, v) lookup, and an active set for roots on the edge of the
implantation area; it converges in a handful of iterations from the closed-form start
below, which is already exact on noise-free arcs, to the objective's minimum. The paper's
RMSprop (lr 2.5e-2, <= 50 iterations) is replaced by this faster, more accurate method.
At the end each lash's parameters get standard errors from the residual noise and the
Jacobian (``LashFit.theta_sd``).

Closed-form start: the circle through the strand's root, middle and tip points gives
curvature, arc length, initial direction and curl direction; expressed in the base frame
at the start (u, v) they give yaw, pitch and roll.
"""

from dataclasses import dataclass, field

import numpy as np

from lashgen.model.lash import arc_yz, root_rotation
from lashgen.model.params import LIDS
from lashgen.model.profiles import N_CONTROL, hat_basis

THETA = ("u", "v", "length", "curvature", "yaw", "pitch", "roll")
LENGTH_RANGE = (0.2, 25.0)  # mm: the parameter file's physical limits on length
CURVATURE_LIMIT = 60.0      # deg/mm, |curvature|
MAX_TURN = 300.0            # deg, |curvature| x length: an arc never closes into a loop
ANGLE_LIMIT = 85.0          # deg, |yaw| and |pitch|; roll is kept in [-90, 90] by
                            # turning (curvature, roll) into the same arc (-curvature, roll -+ 180)
GAP_SCALE = 0.3             # mm: typical gap between a reconstructed strand and the skin
# finite-difference steps: u (unit u), v (mm), length (mm), curvature (deg/mm), angles (deg)
_STEPS = np.array([1e-4, 2e-3, 1e-4, 1e-4, 1e-4, 1e-4, 1e-4])
# mm^2: a lash has converged when its cost drops by less than this (an RMS distance of
# 0.01 um) or by less than the relative tolerance
_COST_FLOOR = 1e-10


@dataclass
class LashFit:
    """Fitted model parameters of a set of strands (one row per fitted strand).

    eyelid (n,) int8 0 upper / 1 lower; index (n,) int, the strand's position in the input;
    u, v (mm), length (mm), curvature (deg/mm), yaw, pitch, roll (deg) (n,); rms (n,) mm,
    root-mean-square distance of the strand's points to the fitted lash; root_gap (n,) mm, distance from the
    strand's first point to the implantation area; flipped (n,) bool, the strand was
    stored tip first; iterations (n,) int; converged (n,) bool; theta_sd (n, 7) standard
    errors of the seven parameters (THETA order, their units) from the fit's residual
    noise and Jacobian, large where a parameter is barely defined (the roll of a
    straight lash), None when unknown;
    thickness (n, p) mm, albedo (n, p, 3), melanin (n, p, 2): profiles along each lash
    (root -> tip) estimated from the strand's per-point radius / colour, NaN rows where
    the strand has none, None where no strand has any;
    skipped: [(input index, reason)]; relabelled: input indices moved to the other lid;
    n_input: number of input strands.
    """

    eyelid: np.ndarray
    index: np.ndarray
    u: np.ndarray
    v: np.ndarray
    length: np.ndarray
    curvature: np.ndarray
    yaw: np.ndarray
    pitch: np.ndarray
    roll: np.ndarray
    rms: np.ndarray
    root_gap: np.ndarray
    flipped: np.ndarray
    iterations: np.ndarray
    converged: np.ndarray
    theta_sd: np.ndarray | None = None
    thickness: np.ndarray | None = None
    albedo: np.ndarray | None = None
    melanin: np.ndarray | None = None
    skipped: list = field(default_factory=list)
    relabelled: list = field(default_factory=list)
    n_input: int = 0

    _ROWS = ("eyelid", "index", *THETA, "rms", "root_gap", "flipped", "iterations", "converged", "theta_sd",
             "thickness", "albedo", "melanin")

    def __len__(self):
        return len(self.u)

    def lid_mask(self, lid):
        return self.eyelid == LIDS.index(lid)

    def subset(self, mask):
        """Rows selected by a mask or index array (skipped / relabelled lists kept)."""
        rows = {name: (None if getattr(self, name) is None else getattr(self, name)[mask]) for name in self._ROWS}
        return LashFit(**rows, skipped=list(self.skipped), relabelled=list(self.relabelled), n_input=self.n_input)

    @property
    def theta(self):
        """(n, 7) parameters in THETA order."""
        return np.stack([getattr(self, name) for name in THETA], axis=1)

    @staticmethod
    def concatenate(fits):
        """Rows of several fits (of the same subject or of several) in one."""
        rows = {}
        for name in LashFit._ROWS:
            parts = [getattr(f, name) for f in fits]
            if all(p is None for p in parts):
                rows[name] = None
                continue
            if any(p is None for p in parts):
                shape = next(p for p in parts if p is not None).shape[1:]
                parts = [np.full((len(f), *shape), np.nan) if p is None else p for f, p in zip(fits, parts)]
            rows[name] = np.concatenate(parts)
        return LashFit(**rows, skipped=[s for f in fits for s in f.skipped],
                       relabelled=[r for f in fits for r in f.relabelled], n_input=sum(f.n_input for f in fits))


# -- arc geometry ------------------------------------------------------------------------

def closest_arc_length(q, k, length):
    """Arc length of the point of each canonical arc nearest to local points q.

    The nearest point of a circle is the radial projection of the point's projection on
    the circle's plane: its angle from the start is atan2(k z, 1 - k y) for either sign
    of k, and the arc length is that angle over k (z for a straight lash). The distance
    along the circle is unimodal, so outside the arc the nearer end is the closest.

    Parameters
    ----------
    q : (n, m, 3) float, mm, points in the lashes' local frames
    k : (n,) float, rad/mm; length : (n,) float, mm

    Returns
    -------
    (n, m) float in [0, length]
    """
    k = np.asarray(k, dtype=np.float64)[:, None]
    length = np.asarray(length, dtype=np.float64)[:, None]
    y, z = q[..., 1], q[..., 2]
    # the angle k s, on the branch centred on the arc's middle (k L / 2): outside the
    # arc, the nearer end along the circle is then the one the clamp picks, also for
    # arcs turning more than half a circle
    mid = 0.5 * k * length
    ang = mid + (np.arctan2(k * z, 1.0 - k * y) - mid + np.pi) % (2 * np.pi) - np.pi
    k_safe = np.where(k != 0, k, 1.0)
    s = np.where(k != 0, ang / k_safe, z)
    return np.minimum(np.maximum(s, 0.0), length)


def arc_offsets(q, k, length):
    """Offsets of local points from their nearest points on canonical arcs.

    Parameters
    ----------
    q : (n, m, 3) float, mm, points in the lashes' local frames
    k : (n,) float, rad/mm; length : (n,) float, mm

    Returns
    -------
    offsets : (n, m, 3) float, mm, each point minus its nearest arc point (local frame);
    s : (n, m) float, arc length of that nearest point
    """
    s = closest_arc_length(q, k, length)
    y, z = arc_yz(s, np.asarray(k, dtype=np.float64)[:, None])
    offsets = q.copy()
    offsets[..., 1] -= y
    offsets[..., 2] -= z
    return offsets, s


def model_frames(frames, yaw, pitch, roll):
    """(n, 3, 3) lash frames: base frame times root rotation (columns: the local axes)."""
    return frames @ root_rotation(yaw, pitch, roll)


# -- objective ---------------------------------------------------------------------------

class _Objective:
    """Chamfer residuals of model lashes against fixed strands: points (n, k, 3) mm with
    weights (n, k) (0 for repeated points)."""

    def __init__(self, points, weight):
        self.points = points
        self.gap_weight = np.zeros(len(points))  # (n,) 1/mm, see fit_lashes
        total = weight.sum(axis=1, keepdims=True)
        self.w1 = np.sqrt(weight / total)[..., None]
        self.w_tip = 1.0 / np.sqrt(total[:, 0])

    def residuals(self, rows, roots, m, length, curvature):
        """(len(rows), R) residuals (cost = sum of squares, mm^2) and the arc length of
        each strand point's nearest model point (len(rows), k)."""
        pts = self.points[rows]
        k = np.radians(curvature)
        q = np.matmul(pts - roots[:, None], m)  # local coordinates m^T (x - root)
        local, s = arc_offsets(q, k, length)
        r1 = np.matmul(local, np.swapaxes(m, 1, 2))  # strand point - nearest model point, eye frame
        # the model tip must not run past the strand's tip: the model -> strand half of
        # the Chamfer distance, reduced to what it adds to the strand -> model half on a
        # covered arc (see the module docstring)
        ks = k * length
        tip_y, tip_z = arc_yz(length, k)
        tip = roots + tip_y[:, None] * m[:, :, 1] + tip_z[:, None] * m[:, :, 2]
        tangent = np.sin(ks)[:, None] * m[:, :, 1] + np.cos(ks)[:, None] * m[:, :, 2]
        over = np.maximum(np.einsum("nd,nd->n", tip - self.points[rows, -1], tangent), 0.0)
        n = len(rows)
        extra = np.column_stack([over * self.w_tip[rows], self.gap_weight[rows] * s[:, 0]])
        return np.concatenate([(r1 * self.w1[rows]).reshape(n, -1), extra], axis=1), s

    def rms(self, r):
        """RMS distance (mm) of the strand points to the model, from residuals r."""
        k = self.points.shape[1] * 3
        return np.sqrt(np.einsum("nr,nr->n", r[:, :k], r[:, :k]))


# -- bounds ------------------------------------------------------------------------------

def project_shape(length, curvature, yaw, pitch, roll):
    """Parameters moved into the plausible bounds (arrays, copied). Roll outside [-90, 90]
    becomes the same arc with the opposite curvature and roll -+ 180 deg."""
    length = np.clip(length, *LENGTH_RANGE)
    roll = (np.asarray(roll, dtype=np.float64) + 180.0) % 360.0 - 180.0
    flip = np.abs(roll) > 90.0
    curvature = np.where(flip, -curvature, curvature)
    roll = np.where(flip, roll - np.sign(roll) * 180.0, roll)
    kmax = np.minimum(CURVATURE_LIMIT, MAX_TURN / length)
    curvature = np.clip(curvature, -kmax, kmax)
    yaw = np.clip(yaw, -ANGLE_LIMIT, ANGLE_LIMIT)
    pitch = np.clip(pitch, -ANGLE_LIMIT, ANGLE_LIMIT)
    return length, curvature, yaw, pitch, roll


# -- closed-form start -------------------------------------------------------------------

def _unit(v):
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-300)


def three_point_arcs(points):
    """The arc through each strand's root, middle and tip points.

    Parameters
    ----------
    points : (n, k, 3) float, mm, strands, root first

    Returns
    -------
    curvature (n,) rad/mm >= 0; length (n,) mm; initial direction (n, 3) and curl
    direction (n, 3), unit (the curl direction is arbitrary, normal to the initial
    direction, on straight strands)
    """
    a, b, c = points[:, 0], points[:, points.shape[1] // 2], points[:, -1]
    ab, ac, bc = b - a, c - a, c - b
    cross = np.cross(ab, ac)
    norm_cross = np.linalg.norm(cross, axis=1)
    lab, lac, lbc = (np.linalg.norm(x, axis=1) for x in (ab, ac, bc))
    curved = norm_cross > 1e-7 * np.maximum(lab * lac, 1e-300)
    kappa = np.where(curved, 2.0 * norm_cross / np.maximum(lab * lbc * lac, 1e-300), 0.0)
    chord = _unit(ac)
    beta = _unit(np.where(curved[:, None], cross, 0.0))
    # the arc turns by theta from root to tip and the chord lies theta / 2 from the
    # initial direction; beyond a half turn the middle point is 'behind' both ends
    half = np.arcsin(np.clip(kappa * lac / 2.0, 0.0, 1.0))
    beyond = np.einsum("ij,ij->i", ab, bc) < 0
    theta = np.where(beyond & curved, 2 * np.pi - 2 * half, 2 * half)
    t0 = chord * np.cos(theta / 2)[:, None] - np.cross(beta, chord) * np.sin(theta / 2)[:, None]
    # straight strands: any normal works; take the one nearest the eye frame's y axis
    any_normal = np.where(np.abs(t0[:, 1:2]) < 0.9, [[0.0, 1.0, 0.0]], [[1.0, 0.0, 0.0]])
    curl = _unit(np.where(curved[:, None], np.cross(beta, t0),
                          any_normal - np.einsum("ij,ij->i", any_normal, t0)[:, None] * t0))
    length = np.where(curved, theta / np.maximum(kappa, 1e-300), lac)
    return kappa, length, t0, curl


def arc_noise(points, weight):
    """RMS distance (mm) of each strand's points to the arc through its root, middle
    and tip points: an estimate of the strand's noise that no root placement affects.
    points (n, k, 3), weight (n, k) -> (n,)"""
    kappa, length, t0, curl = three_point_arcs(points)
    m = np.stack([np.cross(curl, t0), curl, t0], axis=-1)  # local axes x, y, z as columns
    off, _ = arc_offsets(np.matmul(points - points[:, :1], m), kappa, length)
    d2 = off[..., 0] ** 2 + off[..., 1] ** 2 + off[..., 2] ** 2
    return np.sqrt((d2 * weight).sum(axis=1) / weight.sum(axis=1))


def initial_shape(points, frames):
    """Length, curvature and angles of the arc through each strand's root, middle and
    tip points, expressed in the given base frames.

    Parameters
    ----------
    points : (n, k, 3) float, mm, strands, root first
    frames : (n, 3, 3) float, base frames (columns b_x, b_y, b_z) at the start roots

    Returns
    -------
    length (mm), curvature (deg/mm), yaw, pitch, roll (deg): (n,) each, in the bounds
    """
    kappa, length, t0, curl = three_point_arcs(points)
    straight = kappa == 0
    b_y = frames[:, :, 1]
    # a straight lash's roll is arbitrary: start it at 0 (curl plane through b_y)
    curl = np.where(straight[:, None], _unit(b_y - np.einsum("ij,ij->i", b_y, t0)[:, None] * t0), curl)
    d = np.einsum("nji,nj->ni", frames, t0)  # F^T t0
    pitch = np.degrees(np.arcsin(np.clip(d[:, 1], -1.0, 1.0)))
    yaw = np.degrees(np.arctan2(-d[:, 0], d[:, 2]))
    r0 = root_rotation(yaw, pitch, np.zeros_like(yaw))
    w = np.einsum("nji,nj->ni", frames @ r0, curl)  # (F R0)^T curl
    roll = np.degrees(np.arctan2(-w[:, 0], w[:, 1]))
    return project_shape(length, np.degrees(kappa), yaw, pitch, roll)


# -- the fit -----------------------------------------------------------------------------

def fit_lashes(prepared, eye, *, iterations=30, tolerance=1e-6, gap_scale=GAP_SCALE):
    """Fit the arc model to every prepared strand, all lashes at once.

    Parameters
    ----------
    prepared : PreparedStrands (``lashgen.estimate.prepare.prepare_strands``)
    eye : EyeRegion the strands grew on
    iterations : int >= 0, Levenberg-Marquardt iterations at most (0: the closed-form start)
    tolerance : float, a lash stops when its cost drops by less than this fraction
    gap_scale : float >= 0, mm, scale of the prior on the gap between the strand's first
        point and the skin (0: no prior, a gap costs nothing)

    Returns
    -------
    LashFit
    """
    pts = prepared.points
    n = len(pts)
    lid = prepared.eyelid.astype(np.int8)
    if n == 0:  # every strand skipped
        z = np.empty(0)
        return LashFit(eyelid=lid, index=prepared.index.copy(), u=z, v=z, length=z, curvature=z, yaw=z, pitch=z,
                       roll=z, rms=z, root_gap=z, flipped=np.empty(0, dtype=bool),
                       iterations=np.empty(0, dtype=np.int64), converged=np.empty(0, dtype=bool),
                       skipped=list(prepared.skipped), relabelled=[], n_input=prepared.n_input)
    uv0 = eye.closest(lid, pts[:, 0])[1]
    roots, frames, uv = eye.lookup(lid, uv0[:, 0], uv0[:, 1], return_uv=True)
    theta = np.column_stack([uv, *initial_shape(pts, frames)])
    obj = _Objective(pts, prepared.weight)
    all_rows = np.arange(n)

    def evaluate(rows, th, roots_, frames_):
        m = model_frames(frames_, th[:, 4], th[:, 5], th[:, 6])
        return obj.residuals(rows, roots_, m, th[:, 2], th[:, 3])

    r, _ = evaluate(all_rows, theta, roots, frames)
    # gap prior: a half-normal of scale gap_scale on the stretch of lash before the
    # strand's first point, against the data term's noise sigma estimated by the
    # strand's RMS distance to its three-point arc (a MAP weight sigma / (tau sqrt(k))). Noise-free strands get no prior and
    # fit gaps exactly; on noisy ones it stops roots of lashes that leave the skin at a
    # grazing angle from sliding along it.
    if gap_scale > 0:
        sigma = np.minimum(arc_noise(pts, prepared.weight), 0.2)
        obj.gap_weight = sigma * obj.w_tip / gap_scale
        r, _ = evaluate(all_rows, theta, roots, frames)
    cost = np.einsum("nr,nr->n", r, r)
    lam = np.full(n, 1e-3)
    hess, grad = np.zeros((n, 7, 7)), np.zeros((n, 7))
    at_lo, at_hi = np.zeros((n, 7), dtype=bool), np.zeros((n, 7), dtype=bool)
    fresh = np.ones(n, dtype=bool)  # needs a new Jacobian
    active = np.ones(n, dtype=bool)
    its = np.zeros(n, dtype=np.int64)
    converged = np.zeros(n, dtype=bool)
    for _ in range(int(iterations)):
        rows = np.nonzero(active & fresh)[0]
        if len(rows):
            jac, at_lo[rows], at_hi[rows] = _jacobian(eye, lid[rows], rows, theta[rows], roots[rows],
                                                      frames[rows], r[rows], evaluate)
            hess[rows] = np.einsum("nri,nrj->nij", jac, jac)
            grad[rows] = np.einsum("nri,nr->ni", jac, r[rows])
        rows = np.nonzero(active)[0]
        if not len(rows):
            break
        step = _damped_step(hess[rows], grad[rows], lam[rows], at_lo[rows], at_hi[rows])
        trial = theta[rows] + step
        trial[:, 2:] = np.column_stack(project_shape(*trial[:, 2:].T))
        t_roots, t_frames, t_uv = eye.lookup(lid[rows], trial[:, 0], trial[:, 1], return_uv=True)
        trial[:, :2] = t_uv
        t_r, _ = evaluate(rows, trial, t_roots, t_frames)
        t_cost = np.einsum("nr,nr->n", t_r, t_r)
        better = t_cost < cost[rows]
        acc, rej = rows[better], rows[~better]
        drop = cost[acc] - t_cost[better]
        small = (np.abs(trial[better] - theta[acc]) <= _STEPS * 1e-2).all(axis=1)
        done = (drop <= tolerance * cost[acc] + _COST_FLOOR) | small
        theta[acc], roots[acc], frames[acc], r[acc] = trial[better], t_roots[better], t_frames[better], t_r[better]
        cost[acc] = t_cost[better]
        its[rows] += 1
        lam[acc] = np.maximum(lam[acc] / 3.0, 1e-9)
        lam[rej] *= 4.0
        fresh[:] = False
        fresh[acc] = True
        converged[acc[done]] = True
        converged[rej[lam[rej] > 1e8]] = True  # no step lowers the cost: a (local) minimum
        active &= ~converged
    r, s = evaluate(all_rows, theta, roots, frames)
    rms = obj.rms(r)
    jac, _, _ = _jacobian(eye, lid, all_rows, theta, roots, frames, r, evaluate)
    fit = LashFit(eyelid=lid, index=prepared.index.copy(), u=theta[:, 0], v=theta[:, 1], length=theta[:, 2],
                  curvature=theta[:, 3], yaw=theta[:, 4], pitch=theta[:, 5], roll=theta[:, 6],
                  rms=rms, root_gap=prepared.root_gap.copy(), flipped=prepared.flipped.copy(),
                  iterations=its, converged=converged,
                  theta_sd=_standard_errors(jac, rms, prepared.weight),
                  skipped=list(prepared.skipped), relabelled=list(prepared.relabelled), n_input=prepared.n_input)
    frac = s / np.maximum(theta[:, 2:3], 1e-12)
    if prepared.radius is not None:
        fit.thickness = along_lash_profiles(frac, prepared.radius)
    if prepared.albedo is not None:
        fit.albedo = along_lash_profiles(frac, prepared.albedo)
    if prepared.melanin is not None:
        fit.melanin = along_lash_profiles(frac, prepared.melanin)
    return fit


def _jacobian(eye, lid, rows, theta, roots, frames, r, evaluate):
    """Finite-difference Jacobian (n, R, 7) of the residuals, and which parameters sit
    on a bound (lower, upper: (n, 7) bool each).

    (u, v): central differences of the lookup, one-sided where a side is clamped off the
    domain (that side is then a bound); the shape parameters: forward differences.
    """
    n = len(rows)
    jac = np.empty((n, r.shape[1], 7))
    lo, hi = np.zeros((n, 7), dtype=bool), np.zeros((n, 7), dtype=bool)
    for j in (0, 1):
        out = []
        for sign in (1.0, -1.0):
            th = theta.copy()
            th[:, j] += sign * _STEPS[j]
            p_roots, p_frames, p_uv = eye.lookup(lid, th[:, 0], th[:, 1], return_uv=True)
            th[:, :2] = p_uv
            out.append((evaluate(rows, th, p_roots, p_frames)[0], p_uv[:, j]))
        (r_plus, x_plus), (r_minus, x_minus) = out
        hi[:, j] = x_plus - theta[:, j] < 0.5 * _STEPS[j]
        lo[:, j] = theta[:, j] - x_minus < 0.5 * _STEPS[j]
        dx = x_plus - x_minus
        dx = np.where(dx > 0.25 * _STEPS[j], dx, np.inf)  # both sides clamped: no derivative
        jac[:, :, j] = (r_plus - r_minus) / dx[:, None]
    for j in range(2, 7):
        th = theta.copy()
        th[:, j] += _STEPS[j]
        jac[:, :, j] = (evaluate(rows, th, roots, frames)[0] - r) / _STEPS[j]
    length, curvature = theta[:, 2], theta[:, 3]
    kmax = np.minimum(CURVATURE_LIMIT, MAX_TURN / length)
    lo[:, 2], hi[:, 2] = length <= LENGTH_RANGE[0], length >= LENGTH_RANGE[1]
    lo[:, 3], hi[:, 3] = curvature <= -kmax, curvature >= kmax
    for j in (4, 5):
        lo[:, j], hi[:, j] = theta[:, j] <= -ANGLE_LIMIT, theta[:, j] >= ANGLE_LIMIT
    return jac, lo, hi


def _standard_errors(jac, rms, weight):
    """(n, 7) standard errors of the fitted parameters.

    The residuals are strand-point offsets scaled by 1/sqrt(k) (k points), so for a
    coordinate noise sigma the parameters' covariance is sigma^2 / k (J'J)^-1; sigma^2 is
    estimated from the RMS distance to the arc (two coordinates across the lash) with
    the 7 fitted parameters taken off the 2k degrees of freedom. Directions the data do
    not constrain (J'J singular: the roll of a straight lash) get a large error."""
    k = weight.sum(axis=1)
    sigma2 = rms ** 2 / 2.0 * (2 * k) / np.maximum(2 * k - 7, 1.0)
    jtj = np.einsum("nri,nrj->nij", jac, jac)
    scale = np.sqrt(np.maximum(np.einsum("nii->ni", jtj), 1e-300))
    norm = jtj / scale[:, :, None] / scale[:, None, :] + 1e-10 * np.eye(7)  # scaled to unit diagonal
    inv = np.linalg.inv(norm) / scale[:, :, None] / scale[:, None, :]
    return np.sqrt(np.maximum(np.einsum("nii->ni", inv), 0.0) * (sigma2 / k)[:, None])


def conservative_roll_sd(theta_sd, curvature):
    """(n,) deg: an upper bound on each lash's roll error. Roll is the direction of the
    curl, as undefined as the curl is small, and the linear error of ``theta_sd`` holds
    only while |curvature| >> its error (beyond that the error's tails are far heavier):
    at least the angle 2 sd(curvature) / |curvature| (radians), at most 180 deg."""
    bound = np.degrees(2.0 * theta_sd[:, 3] / np.maximum(np.abs(curvature), 1e-12))
    return np.minimum(np.maximum(theta_sd[:, 6], bound), 180.0)


def _damped_step(hess, grad, lam, at_lo, at_hi):
    """Levenberg-Marquardt steps (n, 7) with parameters that sit on a bound and would
    step out of it held fixed (an active set), so lashes on the edge of the implantation
    area slide along it instead of creeping."""
    diag = np.einsum("nii->ni", hess)
    damp = np.maximum(diag, 1e-9 * diag.max(axis=1, keepdims=True) + 1e-18)
    a = hess + (lam[:, None] * damp)[:, :, None] * np.eye(7)
    free = np.ones_like(at_lo)
    for _ in range(2):
        af = a * (free[:, :, None] & free[:, None, :]) + np.eye(7) * ~free[:, :, None]
        step = -np.linalg.solve(af, (grad * free)[:, :, None])[:, :, 0]
        out = (at_lo & (step < 0)) | (at_hi & (step > 0))
        if not (out & free).any():
            break
        free &= ~out
    return step


def along_lash_profiles(fraction, values, *, smoothing=1e-3):
    """Per-lash control points (root -> tip) of a quantity sampled along each lash.

    Parameters
    ----------
    fraction : (n, k) float in [0, 1], position of each sample along its lash
    values : (n, k) or (n, k, c) float; rows with NaN give NaN control points
    smoothing : float >= 0, second-difference penalty (defines control points the
        samples do not reach, e.g. near the root of a strand with a gap)

    Returns
    -------
    (n, p) or (n, p, c) float
    """
    values = np.asarray(values, dtype=np.float64)
    squeeze = values.ndim == 2
    y = values[..., None] if squeeze else values
    n, k, c = y.shape
    basis = hat_basis(np.ravel(fraction)).reshape(n, k, N_CONTROL)
    d2 = np.diff(np.eye(N_CONTROL), n=2, axis=0)
    a = np.einsum("nki,nkj->nij", basis, basis) + smoothing * k * (d2.T @ d2) + 1e-9 * k * np.eye(N_CONTROL)
    bad = ~np.isfinite(y).all(axis=(1, 2))
    rhs = np.einsum("nki,nkc->nic", basis, np.where(bad[:, None, None], 0.0, y))
    out = np.linalg.solve(a, rhs)
    out[bad] = np.nan
    return out[..., 0] if squeeze else out


def fit_strands(strands, eye, *, samples=24, max_gap=2.0, lids="auto", iterations=30, source="strands"):
    """Prepare and fit strands in one call (see ``prepare_strands`` and ``fit_lashes``).

    Raises LashgenError when there is nothing to fit: an empty set, or every strand
    skipped (the reasons are in the message)."""
    from lashgen.errors import LashgenError
    from lashgen.estimate.prepare import prepare_strands

    prepared = prepare_strands(strands, eye, samples=samples, max_gap=max_gap, lids=lids, source=source)
    if len(prepared) == 0:
        reasons = sorted({reason.split(" (")[0] for _, reason in prepared.skipped})
        raise LashgenError(f"{source}: none of the {prepared.n_input} strands can be fitted "
                           f"({'; '.join(reasons)[:200]}); is the eye the one they grew on, in mm?")
    return fit_lashes(prepared, eye, iterations=iterations)


__all__ = ["LashFit", "THETA", "fit_lashes", "fit_strands", "initial_shape", "along_lash_profiles"]
