"""Procedural, parametric eye region.

Geometry in mm in lashgen's eye frame: origin at the eyeball centre, +z out of the face
(straight gaze), +y up, +x towards the subject's left. Everything is built for a left eye
(outer corner at +x) and mirrored for a right eye.

Pieces (each a ``Mesh`` tagged with the material it should get):
- ``sclera``, ``cornea`` (closed dielectric volume: cap + back), ``iris``, ``pupil``;
- ``conjunctiva``: the wet tissue filling the eye corners where the fissure is wider
  than the eyeball (with the caruncle at the inner corner);
- ``skin``: upper and lower lid skin with their margins, joined at the corners;
- the lash implantation areas (one ``ImplantationArea`` per lid): the lid-margin strip
  from its posterior edge (on the eyeball, v = 0) to just past its anterior edge, where
  the lashes grow. It is part of the skin mesh, so roots sit on the rendered skin.
"""

import copy
from dataclasses import dataclass, field

import numpy as np

from lashgen.eye.implantation import ImplantationArea
from lashgen.eye.morphology import Morphology

LIDS = ("upper", "lower")


@dataclass
class Mesh:
    """A triangle mesh. vertices (n, 3) mm, faces (m, 3) int, uv (n, 2) or None;
    ``material`` names the appearance the renderer gives it."""

    name: str
    vertices: np.ndarray
    faces: np.ndarray
    uv: np.ndarray | None = None
    material: str = "skin"

    def transformed(self, matrix):
        m = np.asarray(matrix, dtype=np.float64)
        verts = self.vertices @ m[:3, :3].T + m[:3, 3]
        faces = self.faces if np.linalg.det(m[:3, :3]) > 0 else self.faces[:, ::-1].copy()
        return Mesh(self.name, verts, faces, None if self.uv is None else self.uv.copy(), self.material)


@dataclass
class EyeRegion:
    """An eye region: meshes, implantation areas per lid, eyeball centre and radius."""

    meshes: dict
    implantation: dict
    eyeball_center: np.ndarray
    eyeball_radius: float
    morphology: Morphology | None = None
    source: str = "procedural"
    landmarks: dict = field(default_factory=dict)
    # per lid, indices of the implantation-area vertices in meshes["skin"] (when the area
    # is part of the skin mesh), so the region can be exported as a registered mesh
    implantation_vertices: dict = field(default_factory=dict)

    def implantation_area(self, lid):
        if lid not in self.implantation:
            raise KeyError(f"eye region has no implantation area for the {lid} lid")
        return self.implantation[lid]

    def lookup(self, eyelid, u, v, *, return_uv=False):
        """Roots and base frames of lashes on their own lids' implantation areas.

        Parameters
        ----------
        eyelid : (n,) int, index into LIDS (0 upper, 1 lower) of each lash's lid
        u, v : (n,) float, u in [0, 1], v in mm; clamped onto each area's domain
        return_uv : also return the clamped (u, v) actually used

        Returns
        -------
        roots : (n, 3) float, mm; frames : (n, 3, 3) float, columns b_x, b_y, b_z;
        uv : (n, 2) float, only with return_uv
        """
        eyelid = np.asarray(eyelid)
        u, v = np.asarray(u, dtype=np.float64), np.asarray(v, dtype=np.float64)
        n = len(eyelid)
        roots, frames, uv = np.empty((n, 3)), np.empty((n, 3, 3)), np.empty((n, 2))
        for i, lid in enumerate(LIDS):
            sel = eyelid == i
            if sel.any():
                roots[sel], frames[sel], uv[sel] = self.implantation_area(lid).lookup(u[sel], v[sel],
                                                                                      return_uv=True)
        return (roots, frames, uv) if return_uv else (roots, frames)

    def describe(self):
        if self.morphology is not None:
            return {"source": "procedural", "morphology": self.morphology.to_dict()}
        return {"source": self.source}


# --------------------------------------------------------------------------------------
# 2D fissure outline (front view, left eye): posterior lid margins as y(x)

def _bump(t, peak, fullness):
    """Asymmetric bump on [0, 1]: 0 at both ends, 1 at t = peak."""
    gamma = np.log(0.5) / np.log(peak)
    return np.sin(np.pi * np.clip(t, 0, 1) ** gamma) ** fullness


def fissure_outline(m, t):
    """Posterior lid margins in the front view.

    Parameters
    ----------
    m : Morphology
    t : (k,) float in [0, 1], fraction of the canthus-to-canthus chord, inner -> outer

    Returns
    -------
    upper, lower : (k, 2) float, mm, (x, y) of the posterior margins (left eye)
    """
    w, h = m.fissure_width, m.fissure_height
    tilt = np.radians(m.canthal_tilt)
    # pupil roughly centred, a little lateral of the chord's middle (canthi at about
    # -0.53 w and +0.47 w, y ~ -0.6); the tilt turns the chord about its middle
    d = np.array([np.cos(tilt), np.sin(tilt)]) * w
    medial = np.array([-0.03 * w, -0.6]) - d / 2
    chord = medial[None] + t[:, None] * d[None]
    normal = np.array([-np.sin(tilt), np.cos(tilt)])
    # upper lid peak slightly nasal of the pupil (about 1 mm), lower lid lowest slightly
    # lateral; the upper margin sits ~2 mm below the top of the cornea, the lower at its
    # bottom (anthropometry.md, "lid margins"): 41 % of the height above the pupil.
    up = _bump(t, 0.47, 0.72)
    lo = _bump(t, 0.56, 0.95)
    y_chord = chord[:, 1]
    t_peak_u = t[np.argmax(up)]
    t_peak_l = t[np.argmax(lo)]
    chord_y_peak_u = medial[1] + t_peak_u * d[1]
    chord_y_peak_l = medial[1] + t_peak_l * d[1]
    h_up = 0.41 * h - chord_y_peak_u
    h_lo = 0.59 * h + chord_y_peak_l
    upper_open = chord + normal[None] * (h_up * up)[:, None]
    lower = chord - normal[None] * (h_lo * lo)[:, None]
    # closing: the upper margin comes down onto the lower one, keeping a 0.25 mm slit
    a = float(m.aperture)
    gap = 0.25 * np.sin(np.pi * t) ** 0.5
    closed = lower + normal[None] * gap[:, None]
    upper = closed + a * (upper_open - closed)
    del y_chord
    return upper, lower


# --------------------------------------------------------------------------------------
# depth fields (z as a function of x, y)

def _ellipsoid_z(x, y, ax, ay, az):
    q = 1.0 - (x / ax) ** 2 - (y / ay) ** 2
    return np.where(q > 0, az * np.sqrt(np.maximum(q, 0.0)), -np.inf)


def _conjunctiva_z(x, y, m):
    """Wet tissue behind the lids: wider than the eyeball, set back at the centre so
    the eyeball shows in front of it; the caruncle is a bump at the inner corner."""
    r, w = m.eyeball_radius, m.fissure_width
    # wide enough to reach past both canthi, whatever the fissure width and tilt
    ax = np.where(x < 0, np.maximum(1.38 * r, 0.53 * w + 2.5), np.maximum(1.12 * r, 0.47 * w + 2.5))
    z = _ellipsoid_z(x, y, ax, 0.95 * r, 0.90 * r)
    cx = -0.53 * w + 2.2
    caruncle = 1.3 * np.exp(-(((x - cx) / 1.6) ** 2 + ((y + 0.4) / 1.3) ** 2))
    return z + caruncle


def _globe_z(x, y, m):
    q = m.eyeball_radius ** 2 - x ** 2 - y ** 2
    return np.where(q > 0, np.sqrt(np.maximum(q, 0.0)), -np.inf)


def support_z(x, y, m):
    """Depth of what the lid margins rest on: the eyeball or, at the corners, the
    conjunctiva."""
    # smooth max: a hard max would put a kink in the lid margins where they pass from
    # the eyeball onto the conjunctiva
    a, b = _globe_z(x, y, m), _conjunctiva_z(x, y, m)
    hi = np.maximum(a, b)
    k = 2.5
    with np.errstate(invalid="ignore"):
        soft = hi + np.log(np.exp(k * (a - hi)) + np.exp(k * (b - hi))) / k
    return np.where(np.isfinite(hi), soft, hi)


def _support_normal(x, y, m, h=1e-3):
    dzdx = (support_z(x + h, y, m) - support_z(x - h, y, m)) / (2 * h)
    dzdy = (support_z(x, y + h, m) - support_z(x, y - h, m)) / (2 * h)
    n = np.stack([-dzdx, -dzdy, np.ones_like(x)], axis=-1)
    return n / np.linalg.norm(n, axis=-1, keepdims=True)


def _skin_far_z(x, y, m):
    """Skin depth away from the lid margins: lid skin lying on the eyeball (1.2 mm thick)
    blended (smooth max) with the face around the orbit: brow ridge above (at about the
    corneal apex depth), nose side medially, temple receding laterally, cheek below."""
    r = m.eyeball_radius
    q = (r + 1.2) ** 2 - x ** 2 - y ** 2
    lid = np.sqrt(np.maximum(q, 0.0)) - 3.0 * np.maximum(-q, 0.0) / (r + 1.2)
    base = r * 0.8
    brow = 3.6 / (1 + np.exp(-(y - 12.5) / 2.6))
    nose = 4.5 / (1 + np.exp((x + 17.0) / 3.0))
    temple = -0.018 * np.maximum(x - 9.0, 0.0) ** 2 * (1 / (1 + np.exp(-(y + 2) / 4)))
    cheek = -0.012 * np.maximum(-y - 9.0, 0.0) ** 2 - 0.006 * np.maximum(x - 6.0, 0.0) ** 2 / (1 + np.exp(y / 3))
    face = base + brow + nose + temple + cheek
    k = 0.8
    hi = np.maximum(lid, face)
    return hi + np.log(np.exp(k * (lid - hi)) + np.exp(k * (face - hi))) / k


# --------------------------------------------------------------------------------------
# lid margins in 3D, parameterised by arc length (u)

def _resample_by_arclength(points, count):
    """Indices-free resampling of a polyline (k, d) to ``count`` points equally spaced
    in arc length; also returns the fractional parameter of each new point."""
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    target = np.linspace(0, cum[-1], count)
    out = np.stack([np.interp(target, cum, points[:, j]) for j in range(points.shape[1])], axis=1)
    return out, np.interp(target, cum, np.linspace(0, 1, len(points))), cum[-1]


def lid_margin(m, lid, n_u, n_v):
    """Grid of the lid-margin strip.

    Returns
    -------
    grid : (n_u, n_v, 3) float, mm; row j is the strip at u_j, from the posterior edge
        (on the eyeball) to the anterior edge
    v : (n_u, n_v) float, mm, distance across the margin from the posterior edge
    u : (n_u,) float, normalised arc length of the anterior edge, inner -> outer corner
    """
    t_fine = np.linspace(0, 1, 1201)
    upper, lower = fissure_outline(m, t_fine)
    xy = upper if lid == "upper" else lower
    posterior = np.column_stack([xy, support_z(xy[:, 0], xy[:, 1], m) + 0.03])
    normal = _support_normal(xy[:, 0], xy[:, 1], m)
    tangent = np.gradient(posterior, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    away = np.cross(normal, tangent)  # in the support's tangent plane, across the lid
    away /= np.linalg.norm(away, axis=1, keepdims=True)
    # normal x tangent(inner -> outer) points up; the lower lid's margin leans down
    if lid == "lower":
        away = -away
    # margin thickness (radial) and lean away from the fissure, thinning to the corners
    taper = np.sin(np.pi * t_fine) ** 0.35
    thickness = (1.3 if lid == "upper" else 1.05) * taper + 0.45
    lean = (0.85 if lid == "upper" else 0.7) * taper
    # where the support slopes towards the fissure (canthi of tilted eyes), drop the part of
    # its normal that points into the opening, so the margin never folds back over itself
    into = np.minimum(np.einsum("ij,ij->i", normal, away), 0.0)
    normal = normal - into[:, None] * away
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    anterior = posterior + normal * thickness[:, None] + away * lean[:, None]
    _, t_u, _ = _resample_by_arclength(anterior, n_u)
    u = np.linspace(0, 1, n_u)
    # re-evaluate at the arc-length parameters so both edges stay consistent
    post = np.stack([np.interp(t_u, t_fine, posterior[:, j]) for j in range(3)], axis=1)
    ant = np.stack([np.interp(t_u, t_fine, anterior[:, j]) for j in range(3)], axis=1)
    f = np.linspace(0, 1, n_v)
    # the margin is rounded: bulge the strip a little outward in the middle
    nrm = np.stack([np.interp(t_u, t_fine, normal[:, j]) for j in range(3)], axis=1)
    width = np.linalg.norm(ant - post, axis=1)
    bulge = 0.12 * width[:, None, None] * np.sin(np.pi * f)[None, :, None] * nrm[:, None, :]
    grid = post[:, None] + f[None, :, None] * (ant - post)[:, None] + bulge
    steps = np.linalg.norm(np.diff(grid, axis=1), axis=2)
    v = np.concatenate([np.zeros((n_u, 1)), np.cumsum(steps, axis=1)], axis=1)
    return grid, v, u


# --------------------------------------------------------------------------------------
# mesh builders

def grid_faces(n_rows, n_cols, *, flip=False):
    """Two triangles per cell of a row-major (n_rows, n_cols) vertex grid."""
    r, c = np.meshgrid(np.arange(n_rows - 1), np.arange(n_cols - 1), indexing="ij")
    a = (r * n_cols + c).ravel()
    b, d = a + 1, a + n_cols
    e = d + 1
    faces = np.concatenate([np.stack([a, b, e], 1), np.stack([a, e, d], 1)])
    return faces[:, ::-1].copy() if flip else faces


def _outward_orientation(vertices, faces, direction):
    """Flip faces so that their normals agree on average with ``direction`` (n, 3)."""
    p = vertices[faces]
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    if np.einsum("ij,ij->", n, direction[faces].mean(axis=1)) < 0:
        return faces[:, ::-1].copy()
    return faces


def _skin_lid(m, lid, margin_grid, n_rings):
    """Skin of one lid: the margin strip followed by rings out to the region border."""
    n_u = margin_grid.shape[0]
    anterior = margin_grid[:, -1]
    a2 = anterior[:, :2]
    s = np.linspace(0, 1, n_u)
    phi = np.pi * (1 - s) if lid == "upper" else np.pi * (1 + s)
    center = np.array([0.0, 1.0])
    # far enough out that oblique close-ups never see the edge of the region
    border = center + np.stack([56.0 * np.cos(phi), 46.0 * np.sin(phi)], axis=1)
    f = (np.arange(1, n_rings + 1) / n_rings) ** 1.8
    xy = a2[:, None] + f[None, :, None] * (border - a2)[:, None]  # (n_u, K, 2)
    x, y = xy[..., 0], xy[..., 1]
    r = np.linalg.norm(xy - a2[:, None], axis=2)
    far = _skin_far_z(x, y, m)
    offset = anterior[:, 2] - _skin_far_z(a2[:, 0], a2[:, 1], m)
    z = far + offset[:, None] * np.exp(-r / 2.5)
    if lid == "upper":
        # lid crease ~7.5 mm above the open-eye margin, fixed in the face (it does not move
        # when the lid closes), fading out towards the corners, with the skin fold above it
        t = np.linspace(0, 1, 400)
        open_upper, _ = fissure_outline(m.replace(aperture=1.0), t)
        tx = np.interp(x, open_upper[:, 0], t)
        crease_y = np.interp(x, open_upper[:, 0], open_upper[:, 1]) + 7.0 * np.sin(np.pi * tx) ** 0.6 + 0.8
        dy = y - crease_y
        w = np.sin(np.pi * tx) ** 2
        z += w * (-0.9 * np.exp(-(dy / 0.8) ** 2) + 0.25 * np.exp(-((dy - 1.8) / 1.5) ** 2))
    else:
        # a soft lower-lid crease, fading out towards the corners
        w = np.sin(np.pi * s)[:, None] ** 2
        z += w * (-0.3 * np.exp(-((r - 6.0) / 1.6) ** 2))
    rings = np.concatenate([xy, z[..., None]], axis=2)
    grid = np.concatenate([margin_grid, rings], axis=1)  # (n_u, n_v + K, 3)
    return grid


def _tear_meniscus(margin_grid, radius, name):
    """A thin tube of tear fluid along a lid's posterior margin (where lid meets eyeball),
    tapering to nothing at the corners: the wet bright line seen along real lid margins."""
    post = margin_grid[:, 0]
    nxt = margin_grid[:, 1]
    n_u = len(post)
    tangent = np.gradient(post, axis=0)
    tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-12)
    across = nxt - post
    across -= np.einsum("ij,ij->i", across, tangent)[:, None] * tangent
    across /= np.maximum(np.linalg.norm(across, axis=1, keepdims=True), 1e-12)
    other = np.cross(tangent, across)
    r = radius * np.sin(np.pi * np.linspace(0, 1, n_u)) ** 0.5
    theta = np.linspace(0, 2 * np.pi, 9)[:-1]
    ring = np.cos(theta)[None, :, None] * across[:, None] + np.sin(theta)[None, :, None] * other[:, None]
    verts = (post[:, None] + 0.6 * r[:, None, None] * across[:, None] + r[:, None, None] * ring).reshape(-1, 3)
    a = (np.arange(n_u - 1)[:, None] * 8 + np.arange(8)[None]).ravel()
    b = (np.arange(n_u - 1)[:, None] * 8 + (np.arange(8)[None] + 1) % 8).ravel()
    faces = np.concatenate([np.stack([a, b, b + 8], 1), np.stack([a, b + 8, a + 8], 1)])
    center = post.mean(axis=0)
    d = verts - np.repeat(post, 8, axis=0)
    faces = _outward_orientation(verts, faces, d + 1e-9 * (verts - center))
    return Mesh(name, verts, faces, None, "tear")


def _conjunctiva_mesh(m, n_u, n_v):
    t = np.linspace(0, 1, n_u)
    upper, lower = fissure_outline(m, t)
    f = np.linspace(0, 1, n_v)
    # extend a little under the lids so no gap shows at the margins
    up = upper + np.array([0, 0.8]) * np.sin(np.pi * t)[:, None]
    lo = lower - np.array([0, 0.8]) * np.sin(np.pi * t)[:, None]
    xy = lo[:, None] + f[None, :, None] * (up - lo)[:, None]
    # pull the corner columns out a little beyond the canthi
    xy[0, :, 0] -= 0.6
    xy[-1, :, 0] += 0.6
    z = _conjunctiva_z(xy[..., 0], xy[..., 1], m)
    z = np.where(np.isfinite(z), z, 0.0)
    verts = np.concatenate([xy, z[..., None]], axis=2).reshape(-1, 3)
    faces = grid_faces(n_u, n_v)
    faces = _outward_orientation(verts, faces, np.tile([0.0, 0.0, 1.0], (len(verts), 1)))
    # drop the part inside the eyeball (it would show through the cornea)
    inside = np.linalg.norm(verts, axis=1) < m.eyeball_radius - 0.05
    faces = faces[~inside[faces].all(axis=1)]
    uv = np.stack(np.meshgrid(t, f, indexing="ij"), axis=-1).reshape(-1, 2)
    return Mesh("conjunctiva", verts, faces, uv, "conjunctiva")


def _sphere_band(radius, center_z, theta0, theta1, n_theta, n_phi):
    """Sphere patch theta in [theta0, theta1] from +z, closed in phi. Returns vertices,
    faces (outward), uv (phi / 2pi, (theta - theta0) / (theta1 - theta0))."""
    th = np.linspace(theta0, theta1, n_theta)
    ph = np.linspace(0, 2 * np.pi, n_phi + 1)
    T, P = np.meshgrid(th, ph, indexing="ij")
    verts = np.stack([radius * np.sin(T) * np.cos(P), radius * np.sin(T) * np.sin(P),
                      center_z + radius * np.cos(T)], axis=-1).reshape(-1, 3)
    uv = np.stack([P / (2 * np.pi), (T - theta0) / max(theta1 - theta0, 1e-9)], axis=-1).reshape(-1, 2)
    faces = grid_faces(n_theta, n_phi + 1)
    radial = verts - np.array([0, 0, center_z])
    faces = _outward_orientation(verts, faces, radial)
    return verts, faces, uv


def _disk(r0, r1, z, n_r, n_phi, *, facing=1.0, cone=0.0):
    """Annulus r in [r0, r1] at depth z (optionally a shallow cone: z + cone * (r1 - r)),
    normals along +z * facing; uv = (phi / 2pi, (r - r0) / (r1 - r0))."""
    rr = np.linspace(r0, r1, n_r)
    ph = np.linspace(0, 2 * np.pi, n_phi + 1)
    R, P = np.meshgrid(rr, ph, indexing="ij")
    verts = np.stack([R * np.cos(P), R * np.sin(P), z + cone * (r1 - R)], axis=-1).reshape(-1, 3)
    uv = np.stack([P / (2 * np.pi), (R - r0) / max(r1 - r0, 1e-9)], axis=-1).reshape(-1, 2)
    faces = grid_faces(n_r, n_phi + 1)
    faces = _outward_orientation(verts, faces, np.tile([0.0, 0.0, facing], (len(verts), 1)))
    return verts, faces, uv


def globe_meshes(m, detail):
    r = m.eyeball_radius
    rho = m.iris_radius + 0.25  # limbus
    z_limbus = np.sqrt(r ** 2 - rho ** 2)
    theta_l = np.arcsin(rho / r)
    n_phi = 48 * detail
    sv, sf, suv = _sphere_band(r, 0.0, theta_l, np.pi * 0.92, 24 * detail, n_phi)
    meshes = {"sclera": Mesh("sclera", sv, sf, suv, "sclera")}
    # cornea: spherical cap meeting the sclera at the limbus, closed behind the iris
    rc = m.cornea_radius
    zc = z_limbus - np.sqrt(rc ** 2 - rho ** 2)
    cv, cf, cuv = _sphere_band(rc, zc, 0.0, np.arcsin(rho / rc), 10 * detail, n_phi)
    z_iris = z_limbus - 0.75
    z_back = z_iris - 0.15
    # side wall from the limbus down to the back plane (inside the sclera, never seen)
    wall_z = np.linspace(z_limbus, z_back, 3)
    ph = np.linspace(0, 2 * np.pi, n_phi + 1)
    Z, P = np.meshgrid(wall_z, ph, indexing="ij")
    wv = np.stack([rho * np.cos(P), rho * np.sin(P), Z], axis=-1).reshape(-1, 3)
    wf = grid_faces(3, n_phi + 1)
    wf = _outward_orientation(wv, wf, np.concatenate([wv[:, :2], np.zeros((len(wv), 1))], axis=1))
    bv, bf, _ = _disk(0.0, rho, z_back, 4, n_phi, facing=-1.0)
    verts, faces, off = [cv], [cf], len(cv)
    for v_, f_ in ((wv, wf), (bv, bf)):
        verts.append(v_)
        faces.append(f_ + off)
        off += len(v_)
    meshes["cornea"] = Mesh("cornea", np.concatenate(verts), np.concatenate(faces), None, "cornea")
    # iris: a shallow cone (the pupil margin sits a little forward), pupil a dark disk
    iv, if_, iuv = _disk(m.pupil_radius, m.iris_radius + 0.2, z_iris, 8 * detail, n_phi, cone=0.12)
    meshes["iris"] = Mesh("iris", iv, if_, iuv, "iris")
    pv, pf, puv = _disk(0.0, m.pupil_radius + 0.02, z_iris + 0.12 * (m.iris_radius + 0.2 - m.pupil_radius) - 0.02,
                        3, n_phi)
    meshes["pupil"] = Mesh("pupil", pv, pf, puv, "pupil")
    return meshes


def build_eye_region(morphology=None, *, detail=2):
    """Build the procedural eye region of a morphology (default: the average eye).

    Parameters
    ----------
    morphology : Morphology or None
    detail : int >= 1, mesh resolution factor (2 is enough for 640x480 close-ups)
    """
    m = morphology if morphology is not None else Morphology()
    detail = int(detail)
    if detail < 1:
        raise ValueError(f"detail must be >= 1, got {detail}")
    n_u, n_v, n_rings = 64 * detail, 6, 28 * detail
    meshes = globe_meshes(m, detail)
    meshes["conjunctiva"] = _conjunctiva_mesh(m, 40 * detail, 10)
    implantation, skin_parts, landmarks, skin_ids = {}, [], {}, {}
    offset = 0
    for lid in LIDS:
        grid, v, u = lid_margin(m, lid, n_u, n_v)
        uv = np.stack([np.repeat(u, n_v), v.ravel()], axis=1)
        faces = grid_faces(n_u, n_v)
        implantation[lid] = (grid.reshape(-1, 3), faces, uv)
        skin = _skin_lid(m, lid, grid, n_rings)
        skin_parts.append(skin)
        # the margin rows come first in each skin grid row: vertex (i, j) -> i * width + j
        width = skin.shape[1]
        skin_ids[lid] = offset + (np.arange(n_u)[:, None] * width + np.arange(n_v)[None, :]).ravel()
        offset += skin.shape[0] * width
        landmarks[f"{lid}_margin"] = grid[:, -1].copy()
        meshes[f"tear_{lid}"] = _tear_meniscus(grid, 0.22 if lid == "lower" else 0.12, f"tear_{lid}")
    # skin: both lids; orient faces outward (towards +z on average)
    verts, faces, off = [], [], 0
    for g in skin_parts:
        nu, nk, _ = g.shape
        verts.append(g.reshape(-1, 3))
        f = grid_faces(nu, nk)
        faces.append(_outward_orientation(g.reshape(-1, 3), f, np.tile([0.0, 0.0, 1.0], (nu * nk, 1))) + off)
        off += nu * nk
    sv = np.concatenate(verts)
    skin_uv = sv[:, :2] / 80.0 + 0.5  # planar texture coordinates, 80 mm across
    meshes["skin"] = Mesh("skin", sv, np.concatenate(faces), skin_uv, "skin")
    landmarks["inner_corner"] = landmarks["upper_margin"][0].copy()
    landmarks["outer_corner"] = landmarks["upper_margin"][-1].copy()
    center = np.zeros(3)
    areas = {}
    for lid, (v_, f_, uv_) in implantation.items():
        f_ = _outward_orientation(v_, f_, v_ - center)
        areas[lid] = (v_, f_, uv_)
    region = EyeRegion(meshes={}, implantation={}, eyeball_center=center, eyeball_radius=m.eyeball_radius,
                       morphology=m, source="procedural", landmarks=landmarks, implantation_vertices=skin_ids)
    mirror = np.diag([-1.0, 1.0, 1.0, 1.0]) if m.side == "right" else np.eye(4)
    region.meshes = {k: mesh.transformed(mirror) for k, mesh in meshes.items()}
    region.implantation = {
        lid: ImplantationArea(v_, f_, uv_, center, name=f"{lid} implantation area").transformed(mirror)
        for lid, (v_, f_, uv_) in areas.items()}
    region.landmarks = {k: v_ @ mirror[:3, :3].T for k, v_ in landmarks.items()}
    return region


_DEFAULT = {}


def _freeze_arrays(obj):
    """Make every numpy array among obj's attributes (and in its dict attributes) read-only."""
    for value in vars(obj).values():
        for a in (value.values() if isinstance(value, dict) else (value,)):
            if isinstance(a, np.ndarray):
                a.setflags(write=False)


def default_eye(detail=2):
    """The built-in default eye region (average left eye, open).

    Built once per detail and cached. Every call returns its own region, meshes and
    implantation areas (replacing any of them, or a landmark, changes no one else's);
    the arrays they hold are shared and read-only, so changing one in place raises
    instead of changing every caller's eye (copy it first)."""
    if detail not in _DEFAULT:
        region = build_eye_region(Morphology(), detail=detail)
        for part in (region, *region.meshes.values(), *region.implantation.values()):
            _freeze_arrays(part)
        _DEFAULT[detail] = region
    region = copy.copy(_DEFAULT[detail])
    region.meshes = {name: copy.copy(mesh) for name, mesh in region.meshes.items()}
    region.implantation = {lid: copy.copy(area) for lid, area in region.implantation.items()}
    region.landmarks = dict(region.landmarks)
    region.implantation_vertices = dict(region.implantation_vertices)
    return region
