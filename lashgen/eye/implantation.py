"""The lash implantation area: a triangle mesh with (u, v) per vertex and the paper's base
frames (section 4.1), and the vectorised (u, v) -> (point, frame) lookup used to place roots.

u runs along the lid from the inner (0) to the outer corner (1); v is the distance from the
eyeball surface across the lid margin, in mm. Base frame at a surface point p:
  b_z = direction from the eyeball centre to p,
  b_x = direction of decreasing u,
  b_y = direction of increasing v,
orthogonalised in that order. Frames are returned as (n, 3, 3) arrays whose *columns* are
b_x, b_y, b_z, so ``frame @ local`` maps root-frame coordinates to the eye frame. On a
mirrored (right) eye the frames come out mirrored too, so the same lash parameters give
mirror-image lashes.
"""

import numpy as np
from scipy.spatial import cKDTree

from lashgen.errors import LashgenError


def _normalize(v, axis=-1):
    n = np.linalg.norm(v, axis=axis, keepdims=True)
    return v / np.maximum(n, 1e-12)


def face_gradients(vertices, faces, values):
    """Gradient of a per-vertex scalar field over each triangle.

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (m, 3) int
    values : (n,) float

    Returns
    -------
    gradients : (m, 3) float, per unit length; areas : (m,) float
    """
    p0, p1, p2 = (vertices[faces[:, i]] for i in range(3))
    e1, e2 = p1 - p0, p2 - p0
    df1 = values[faces[:, 1]] - values[faces[:, 0]]
    df2 = values[faces[:, 2]] - values[faces[:, 0]]
    g11 = np.einsum("ij,ij->i", e1, e1)
    g12 = np.einsum("ij,ij->i", e1, e2)
    g22 = np.einsum("ij,ij->i", e2, e2)
    det = g11 * g22 - g12 * g12
    safe = np.where(det > 1e-18, det, 1.0)
    a = (g22 * df1 - g12 * df2) / safe
    b = (g11 * df2 - g12 * df1) / safe
    grad = a[:, None] * e1 + b[:, None] * e2
    grad[det <= 1e-18] = 0.0
    area = 0.5 * np.sqrt(np.maximum(det, 0.0))
    return grad, area


def orthonormal_frames(b_z, x_dir, y_dir, handedness=None):
    """Frames from a b_z direction and rough b_x / b_y directions, orthogonalised with
    priority b_z, b_x, b_y. All (n, 3); returns (n, 3, 3) with columns b_x, b_y, b_z.

    b_y keeps the side of ``y_dir`` (so a mirrored mesh yields a mirrored frame). With
    ``handedness`` (+1 or -1) b_y = handedness * (b_z x b_x) instead: the same frame
    wherever y_dir is clearly off the b_z-b_x plane, and no sign flips where it is nearly
    in it (the narrow lid corners)."""
    b_z = _normalize(b_z)
    b_x = _normalize(x_dir - np.einsum("ij,ij->i", x_dir, b_z)[:, None] * b_z)
    if handedness is not None:
        b_y = handedness * np.cross(b_z, b_x)
    else:
        b_y = y_dir - np.einsum("ij,ij->i", y_dir, b_z)[:, None] * b_z
        b_y = _normalize(b_y - np.einsum("ij,ij->i", b_y, b_x)[:, None] * b_x)
    return np.stack([b_x, b_y, b_z], axis=-1)


def closest_points_on_triangles(p, a, b, c):
    """Closest point to each p on triangle (a, b, c) (Ericson, Real-Time Collision
    Detection 5.1.5), vectorised. All (n, 3). Returns points (n, 3) and barycentric
    weights (n, 3) of (a, b, c)."""
    ab, ac, ap = b - a, c - a, p - a
    d1 = np.einsum("ij,ij->i", ab, ap)
    d2 = np.einsum("ij,ij->i", ac, ap)
    bp = p - b
    d3 = np.einsum("ij,ij->i", ab, bp)
    d4 = np.einsum("ij,ij->i", ac, bp)
    cp = p - c
    d5 = np.einsum("ij,ij->i", ab, cp)
    d6 = np.einsum("ij,ij->i", ac, cp)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    # interior by default
    denom = va + vb + vc
    denom = np.where(np.abs(denom) > 1e-30, denom, 1e-30)
    v = vb / denom
    w = vc / denom
    bary = np.stack([1 - v - w, v, w], axis=1)

    def setw(mask, wa, wb, wc):
        bary[mask] = np.stack([wa[mask], wb[mask], wc[mask]], axis=1)

    zero = np.zeros_like(d1)
    one = np.ones_like(d1)
    # edge regions (checked before vertices so that vertex regions win where both hold)
    with np.errstate(divide="ignore", invalid="ignore"):
        t_bc = np.clip((d4 - d3) / ((d4 - d3) + (d5 - d6)), 0, 1)
        setw((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0), zero, 1 - t_bc, t_bc)
        t_ac = np.clip(d2 / (d2 - d6), 0, 1)
        setw((vb <= 0) & (d2 >= 0) & (d6 <= 0), 1 - t_ac, zero, t_ac)
        t_ab = np.clip(d1 / (d1 - d3), 0, 1)
        setw((vc <= 0) & (d1 >= 0) & (d3 <= 0), 1 - t_ab, t_ab, zero)
    setw((d6 >= 0) & (d5 <= d6), zero, zero, one)
    setw((d3 >= 0) & (d4 <= d3), zero, one, zero)
    setw((d1 <= 0) & (d2 <= 0), one, zero, zero)
    points = bary[:, :1] * a + bary[:, 1:2] * b + bary[:, 2:] * c
    return points, bary


# distances for clamping out-of-domain (u, v) weigh u 200x more than v (mm), so an
# out-of-range v is clamped at (nearly) the same u rather than sliding along the lid
_CLAMP_METRIC = np.array([200.0, 1.0])


class ImplantationArea:
    """UV-parameterised lid margin of one eyelid.

    Parameters
    ----------
    vertices : (n, 3) float, mm, in the eye frame
    faces : (m, 3) int
    uv : (n, 2) float, u in [0, 1] inner -> outer corner, v in mm from the eyeball surface
    eyeball_center : (3,) float, mm
    """

    def __init__(self, vertices, faces, uv, eyeball_center, *, name="implantation area"):
        self.name = name
        self.vertices = np.asarray(vertices, dtype=np.float64)
        self.faces = np.asarray(faces, dtype=np.int64)
        self.uv = np.asarray(uv, dtype=np.float64)
        self.eyeball_center = np.asarray(eyeball_center, dtype=np.float64).reshape(3)
        n = len(self.vertices)
        if self.vertices.ndim != 2 or self.vertices.shape[1] != 3 or n < 3:
            raise LashgenError(f"{name}: vertices must be an (n >= 3, 3) array, got {self.vertices.shape}")
        if self.uv.shape != (n, 2):
            raise LashgenError(f"{name}: uv must be ({n}, 2), one (u, v) per vertex, got {self.uv.shape}")
        if self.faces.ndim != 2 or self.faces.shape[1] != 3 or len(self.faces) == 0:
            raise LashgenError(f"{name}: faces must be an (m >= 1, 3) array, got {self.faces.shape}")
        if self.faces.min() < 0 or self.faces.max() >= n:
            raise LashgenError(f"{name}: face indices must be in [0, {n - 1}]")
        if not (np.isfinite(self.vertices).all() and np.isfinite(self.uv).all()):
            raise LashgenError(f"{name}: vertices and uv must be finite")
        u = self.uv[:, 0]
        if u.min() < -1e-6 or u.max() > 1 + 1e-6:
            raise LashgenError(f"{name}: u must lie in [0, 1], got [{u.min():.4g}, {u.max():.4g}]")
        uv_area = self._uv_areas()
        if (np.abs(uv_area) < 1e-14).all():
            raise LashgenError(f"{name}: every face is degenerate in (u, v)")
        self._vertex_dirs()
        # one handedness per area (the side increasing v lies on), so b_y cannot flip
        # between neighbouring points where the margin is too narrow to say
        cross = np.cross(self.vertices - self.eyeball_center, self._x_dir)
        side = np.median(np.einsum("ij,ij->i", cross, self._y_dir))
        self._handedness = 1.0 if side >= 0 else -1.0
        self._build_uv_grid()
        self._kdtree = None

    # -- construction helpers ------------------------------------------------------
    def _uv_areas(self):
        a, b, c = (self.uv[self.faces[:, i]] for i in range(3))
        return 0.5 * ((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (b[:, 1] - a[:, 1]))

    def _vertex_dirs(self):
        """Per-vertex -grad(u) and grad(v) (area-weighted face averages)."""
        gu, area = face_gradients(self.vertices, self.faces, self.uv[:, 0])
        gv, _ = face_gradients(self.vertices, self.faces, self.uv[:, 1])
        n = len(self.vertices)
        self._x_dir = np.zeros((n, 3))
        self._y_dir = np.zeros((n, 3))
        for k in range(3):
            np.add.at(self._x_dir, self.faces[:, k], -gu * area[:, None])
            np.add.at(self._y_dir, self.faces[:, k], gv * area[:, None])

    def _build_uv_grid(self):
        """Bucket grid over UV space: each cell lists the faces whose UV box overlaps it."""
        uv = self.uv
        self._uv_lo = uv.min(axis=0)
        self._uv_hi = uv.max(axis=0)
        span = np.maximum(self._uv_hi - self._uv_lo, 1e-9)
        n_faces = len(self.faces)
        tri = uv[self.faces]  # (m, 3, 2)
        # cells about the size of the smaller faces' UV boxes, so each lists only a few
        # faces (at most ~256k cells)
        extent = np.quantile(tri.max(axis=1) - tri.min(axis=1), 0.05, axis=0)
        nu, nv = (int(x) for x in np.clip(2 * span / np.maximum(extent, 1e-9), 1, 512))
        self._grid_shape = (nu, nv)
        self._grid_max = np.array([nu - 1, nv - 1])
        lo = np.floor((tri.min(axis=1) - self._uv_lo) / span * (nu, nv)).astype(int)
        hi = np.floor((tri.max(axis=1) - self._uv_lo) / span * (nu, nv)).astype(int)
        lo = np.clip(lo, 0, [nu - 1, nv - 1])
        hi = np.clip(hi, 0, [nu - 1, nv - 1])
        cells = [[] for _ in range(nu * nv)]
        for f in range(n_faces):  # construction only, once per mesh
            for i in range(lo[f, 0], hi[f, 0] + 1):
                for j in range(lo[f, 1], hi[f, 1] + 1):
                    cells[i * nv + j].append(f)
        k = max(1, max(len(c) for c in cells))
        table = np.full((nu * nv, k), -1, dtype=np.int64)
        for i, c in enumerate(cells):
            table[i, : len(c)] = c
        self._cell_faces = table
        # per face, the affine map (u, v, 1) -> barycentric weights (w1, w2) of corners 1, 2
        a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
        m = np.stack([b - a, c - a], axis=2)  # (F, 2, 2): columns e1, e2
        det = m[:, 0, 0] * m[:, 1, 1] - m[:, 0, 1] * m[:, 1, 0]
        ok = np.abs(det) > 1e-18
        inv = np.zeros_like(m)
        d = np.where(ok, det, 1.0)
        inv[:, 0, 0], inv[:, 0, 1] = m[:, 1, 1] / d, -m[:, 0, 1] / d
        inv[:, 1, 0], inv[:, 1, 1] = -m[:, 1, 0] / d, m[:, 0, 0] / d
        affine = np.concatenate([inv, -(inv @ a[:, :, None])], axis=2)  # (F, 2, 3)
        affine[~ok] = np.nan  # degenerate faces never contain a query
        self._bary_affine = np.concatenate([affine, np.full((1, 2, 3), np.nan)])  # row -1: padding
        # boundary edges in UV (edges used by one face), for clamping outside queries:
        # each with its face and the corner slots of its two end vertices in that face
        corners = np.array([[0, 1], [1, 2], [2, 0]])
        e = self.faces[:, corners].reshape(-1, 2)
        face_of = np.repeat(np.arange(n_faces), 3)
        slot = np.tile(corners, (n_faces, 1))
        _, inv, counts = np.unique(np.sort(e, axis=1), axis=0, return_inverse=True, return_counts=True)
        boundary = counts[inv.ravel()] == 1
        self._boundary_edges = e[boundary]
        self._boundary_face = face_of[boundary]
        self._boundary_slot = slot[boundary]
        mid = 0.5 * (uv[self._boundary_edges[:, 0]] + uv[self._boundary_edges[:, 1]])
        self._boundary_tree = cKDTree(mid * _CLAMP_METRIC)

    # -- queries -----------------------------------------------------------------------
    @property
    def v_range(self):
        return float(self.uv[:, 1].min()), float(self.uv[:, 1].max())

    def clamp_uv(self, u, v):
        """Nearest (u, v) inside the parameter domain (UV triangulation). (n,) each."""
        _, _, uv = self.lookup(u, v, return_uv=True)
        return uv[:, 0], uv[:, 1]

    def _locate(self, u, v):
        """Face index and barycentric weights of each (u, v), clamped onto the domain."""
        q = np.stack([np.ravel(u), np.ravel(v)], axis=1)
        n = len(q)
        span = np.maximum(self._uv_hi - self._uv_lo, 1e-9)
        nu, nv = self._grid_shape
        cell = np.floor((q - self._uv_lo) / span * (nu, nv)).astype(np.int64)
        cell = np.minimum(np.maximum(cell, 0), self._grid_max)
        cand = self._cell_faces[cell[:, 0] * nv + cell[:, 1]]  # (n, k), -1 = padding
        aff = self._bary_affine[cand]  # (n, k, 2, 3)
        w12 = aff[..., 0] * q[:, None, None, 0] + aff[..., 1] * q[:, None, None, 1] + aff[..., 2]
        w1, w2 = w12[..., 0], w12[..., 1]
        w0 = 1 - w1 - w2
        eps = -1e-9
        inside = (w0 >= eps) & (w1 >= eps) & (w2 >= eps)  # NaN rows (padding) are False
        hit = inside.any(axis=1)
        first = np.argmax(inside, axis=1)
        rows = np.arange(n)
        faces = cand[rows, first]
        bary = np.stack([w0[rows, first], w1[rows, first], w2[rows, first]], axis=1)
        if not hit.all():
            miss = ~hit
            faces[miss], bary[miss] = self._clamp_to_boundary(q[miss])
        return faces, np.minimum(np.maximum(bary, 0.0), 1.0)

    def _clamp_to_boundary(self, q):
        """Face and barycentrics of the boundary point each out-of-domain query (n, 2) is
        clamped to: at the same u (the nearest boundary crossing of the line u = const)
        where one exists, else the nearest boundary point. Candidates are the boundary
        edges with the nearest midpoints."""
        k = min(8, len(self._boundary_edges))
        cand = self._boundary_tree.query(q * _CLAMP_METRIC, k=k)[1].reshape(len(q), k)
        e = self._boundary_edges[cand]  # (n, k, 2)
        a, b = self.uv[e[..., 0]], self.uv[e[..., 1]]  # (n, k, 2)
        ab = b - a
        # crossing of the vertical line u = q_u
        du = np.where(np.abs(ab[..., 0]) > 1e-15, ab[..., 0], np.nan)
        t_cross = (q[:, None, 0] - a[..., 0]) / du
        spans = (t_cross >= 0) & (t_cross <= 1)
        gap_cross = np.where(spans, np.abs(q[:, None, 1] - (a[..., 1] + t_cross * ab[..., 1])), np.inf)
        # nearest point, in the u-weighted metric
        qm, am, abm = q[:, None, :] * _CLAMP_METRIC, a * _CLAMP_METRIC, ab * _CLAMP_METRIC
        t_near = np.einsum("nkd,nkd->nk", qm - am, abm) / np.maximum(np.einsum("nkd,nkd->nk", abm, abm), 1e-18)
        t_near = np.minimum(np.maximum(t_near, 0.0), 1.0)
        d = qm - (am + t_near[..., None] * abm)
        gap_near = np.einsum("nkd,nkd->nk", d, d)
        use_cross = spans.any(axis=1)
        t = np.where(use_cross[:, None], np.nan_to_num(t_cross), t_near)
        best = np.where(use_cross, np.argmin(gap_cross, axis=1), np.argmin(gap_near, axis=1))
        rows = np.arange(len(q))
        edge = cand[rows, best]
        tb = np.minimum(np.maximum(t[rows, best], 0.0), 1.0)
        bary = np.zeros((len(q), 3))
        slots = self._boundary_slot[edge]
        bary[rows, slots[:, 0]] = 1 - tb
        bary[rows, slots[:, 1]] = tb
        return self._boundary_face[edge], bary

    def lookup(self, u, v, *, return_uv=False):
        """Surface points and base frames at (u, v), clamped onto the domain.

        Parameters
        ----------
        u, v : (n,) float; u in [0, 1], v in mm
        return_uv : also return the (clamped) (u, v) actually used

        Returns
        -------
        points : (n, 3) float, mm
        frames : (n, 3, 3) float, columns b_x, b_y, b_z
        uv : (n, 2) float, only with return_uv
        """
        faces, bary = self._locate(u, v)
        fv = self.faces[faces]  # (n, 3)
        points = np.einsum("nk,nkd->nd", bary, self.vertices[fv])
        x_dir = np.einsum("nk,nkd->nd", bary, self._x_dir[fv])
        y_dir = np.einsum("nk,nkd->nd", bary, self._y_dir[fv])
        frames = orthonormal_frames(points - self.eyeball_center, x_dir, y_dir, self._handedness)
        if return_uv:
            return points, frames, np.einsum("nk,nkd->nd", bary, self.uv[fv])
        return points, frames

    def vertex_frames(self):
        """(n, 3, 3) base frames at the mesh vertices."""
        return orthonormal_frames(self.vertices - self.eyeball_center, self._x_dir, self._y_dir, self._handedness)

    def closest(self, points):
        """Closest surface point, its (u, v) and distance, for each query point.

        Parameters
        ----------
        points : (n, 3) float, mm

        Returns
        -------
        surface_points : (n, 3), uv : (n, 2), distance : (n,)
        """
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        if self._kdtree is None:
            self._centroids = self.vertices[self.faces].mean(axis=1)
            self._kdtree = cKDTree(self._centroids)
        k = min(12, len(self.faces))
        _, cand = self._kdtree.query(points, k=k)
        cand = np.asarray(cand).reshape(len(points), k)
        tri = self.vertices[self.faces[cand]]  # (n, k, 3, 3)
        p = np.repeat(points, k, axis=0)
        cp, bary = closest_points_on_triangles(p, tri[:, :, 0].reshape(-1, 3), tri[:, :, 1].reshape(-1, 3),
                                               tri[:, :, 2].reshape(-1, 3))
        d = np.linalg.norm(cp - p, axis=1).reshape(len(points), k)
        best = np.argmin(d, axis=1)
        rows = np.arange(len(points))
        cp = cp.reshape(len(points), k, 3)[rows, best]
        bary = bary.reshape(len(points), k, 3)[rows, best]
        uv = np.einsum("nk,nkd->nd", bary, self.uv[self.faces[cand[rows, best]]])
        return cp, uv, d[rows, best]

    def transformed(self, matrix):
        """A copy moved by a 4x4 rigid (or mirroring) transform."""
        m = np.asarray(matrix, dtype=np.float64)
        verts = self.vertices @ m[:3, :3].T + m[:3, 3]
        center = m[:3, :3] @ self.eyeball_center + m[:3, 3]
        faces = self.faces if np.linalg.det(m[:3, :3]) > 0 else self.faces[:, ::-1]
        return ImplantationArea(verts, faces, self.uv, center, name=self.name)
