"""Hair on the skin around the eye: eyebrow hairs and vellus hair (plain numpy).

These are not lashes: the renderer draws them as their own curve shape, which the labels
treat like skin (they hide what lies behind them and are never part of the matte, the
instances or the lash parameters).

Geometry is built in the left eye's frame (skinmap.SkinFeatures, mm) on the procedural skin
mesh and mirrored for a right eye, as region.build_eye_region does. Every hair is a short
curved centre line leaving the skin at a low angle and bending back towards it.

Figures (anthropometry.md has none on brows or vellus hair, so each is a choice, set to look
right at the 20 um per pixel of a native capture and named as such):
- eyebrow hairs: 4-8 mm long, 50-90 um thick (terminal hair), leaving the skin at 6-20
  deg; the brow's head (medial) hairs point up, its body's up and out, its tail's out and
  slightly down; about 1.2-2.6 hairs per mm^2 in the brow band, which gives 250-550 hairs
  per brow;
- vellus hair: 0.4-1.5 mm long, 12-25 um thick, lightly pigmented (eumelanin 0.05-0.4,
  against 1-8 for dark lashes), about 0.5-1.5 per mm^2 of the lid and cheek skin (fewer than
  a real face carries: a hair well under a pixel wide adds only a sheen at grazing light).
"""

from dataclasses import dataclass, field

import numpy as np

from lashgen.eye.skinmap import skin_features

HAIR_POINTS = {"brow": 5, "vellus": 3}  # centre-line points per hair (4 and 2 curve segments)
SKIN_LIFT = 0.01  # mm: a hair's points stay at least this far (plus its radius) above the skin
MARGIN_CLEARANCE = 1.5  # mm: no vellus hair grows within this distance of the fissure
VELLUS_REACH = (24.0, 22.0)  # mm, half-axes of the ellipse around the eye holding vellus hair


@dataclass
class BrowSettings:
    """Per-person brow and vellus-hair draw (ranges in synth's config ``hair`` section)."""

    brow_density: float = 1.8  # hairs per mm^2 in the brow band
    brow_length: tuple = (4.0, 8.0)  # mm, uniform
    brow_radius: tuple = (0.025, 0.045)  # mm at the root
    brow_thickness: float = 1.0  # scale on the brow band's height (8 mm at its head)
    brow_arch: float = 2.5  # mm the brow's lower edge rises at its peak
    vellus_density: float = 1.0  # hairs per mm^2
    vellus_length: tuple = (0.4, 1.5)  # mm
    vellus_radius: tuple = (0.006, 0.0125)  # mm
    vellus_eumelanin: tuple = (0.05, 0.4)


@dataclass
class Hairs:
    """Hair centre lines in the eye frame: points (n, k, 3) mm and radii (n, k) mm per
    kind, and per hair eumelanin / pheomelanin (n,)."""

    kinds: dict = field(default_factory=dict)  # kind -> dict(points, radii, melanin (n, 2))

    def __len__(self):
        return sum(len(k["points"]) for k in self.kinds.values())


class SkinSurface:
    """Height z(x, y) and normal of the skin mesh away from the lid margins, in the left
    eye's frame (a linear interpolant over the skin vertices, margin strips left out, where
    the mesh folds over itself)."""

    def __init__(self, eye):
        from scipy.spatial import Delaunay

        skin = eye.meshes["skin"]
        v = np.asarray(skin.vertices, dtype=np.float64).copy()
        if eye.morphology is not None and eye.morphology.side == "right":
            v[:, 0] = -v[:, 0]
        keep = np.ones(len(v), bool)
        for ids in eye.implantation_vertices.values():
            keep[np.asarray(ids)] = False
        # the two lids' grids share their corner columns: drop repeated points (qhull's
        # point location falls back to a slow search over all triangles on degenerate ones)
        _, first = np.unique(np.round(v[keep, :2], 6), axis=0, return_index=True)
        pts = v[keep][np.sort(first)]
        self._tri = Delaunay(pts[:, :2])
        self._height = pts[:, 2]

    def z(self, x, y):
        """Skin depth (mm) at (x, y) (arrays of one shape); nan outside the mesh."""
        x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
        q = np.stack([x.ravel(), y.ravel()], axis=1)
        simplex = self._tri.find_simplex(q, bruteforce=False)
        t = self._tri.transform[np.maximum(simplex, 0)]
        b = np.einsum("nij,nj->ni", t[:, :2], q - t[:, 2])
        w = np.concatenate([b, 1.0 - b.sum(axis=1, keepdims=True)], axis=1)
        z = np.einsum("ni,ni->n", w, self._height[self._tri.simplices[np.maximum(simplex, 0)]])
        return np.where(simplex >= 0, z, np.nan).reshape(x.shape)

    def normal(self, x, y, h=0.05):
        dzdx = (self.z(x + h, y) - self.z(x - h, y)) / (2 * h)
        dzdy = (self.z(x, y + h) - self.z(x, y - h)) / (2 * h)
        n = np.stack([-dzdx, -dzdy, np.ones_like(dzdx)], axis=-1)
        return n / np.linalg.norm(n, axis=-1, keepdims=True)


def _grow(surface, x, y, phi, length, elevation, radius, points, rng):
    """Centre lines (n, points, 3) of hairs rooted at (x, y) on the skin, heading at angle
    phi (rad, in the xy plane, 0 = lateral) and leaving the skin at ``elevation`` (rad),
    bending back towards it; radii (n, points) tapering to 30 % at the tip."""
    n = surface.normal(x, y)
    z = surface.z(x, y)
    root = np.stack([x, y, z], axis=1) + n * SKIN_LIFT
    t = np.stack([np.cos(phi), np.sin(phi), np.zeros_like(phi)], axis=1)
    t -= np.einsum("ij,ij->i", t, n)[:, None] * n
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    d0 = np.cos(elevation)[:, None] * t + np.sin(elevation)[:, None] * n
    bend = rng.uniform(0.6, 1.0, len(x)) * 2 * np.sin(elevation)  # tip ends 0-40 % of L sin(a) above
    s = np.linspace(0.0, 1.0, points)
    L = length[:, None, None]
    pts = root[:, None] + L * (s[None, :, None] * d0[:, None] - 0.5 * bend[:, None, None] * s[None, :, None] ** 2
                               * n[:, None])
    r = radius[:, None] * (1.0 - 0.7 * s[None, :])
    # keep every point above the skin (the skin curves away under the brow, not everywhere)
    # (the root itself sits SKIN_LIFT above it, half sunk in: the hair leaves the skin there)
    floor = surface.z(pts[:, 1:, 0], pts[:, 1:, 1]) + r[:, 1:] + SKIN_LIFT
    pts[:, 1:, 2] = np.where(np.isfinite(floor), np.maximum(pts[:, 1:, 2], floor), pts[:, 1:, 2])
    return pts, r


def brow_hairs(surface, features, rng, s):
    """Eyebrow centre lines in the left eye's frame: points (n, 5, 3), radii (n, 5)."""
    x0 = features.medial_canthus[0] - 1.0  # the brow's head, over the inner corner
    x1 = features.lateral_canthus[0] + 9.0  # its tail, past the outer corner
    base_height = 8.0 * s.brow_thickness  # mm at the head, tapering to 35 % at the tail
    band_area = (x1 - x0) * base_height * 0.65
    n = int(rng.poisson(s.brow_density * band_area))
    tx = rng.random(n)  # along the brow, head (0) -> tail (1)
    x = x0 + tx * (x1 - x0)
    # the lower edge rises to its peak 65 % of the way out, then falls towards the tail
    arch = s.brow_arch * np.where(tx < 0.65, np.sin(0.5 * np.pi * tx / 0.65), 1.0 - 0.8 * (tx - 0.65) / 0.35)
    low = features.brow_low + arch
    height = base_height * (1.0 - 0.65 * tx)
    # denser in the middle of the band than at its edges (a soft edge, not a stencil)
    ty = np.clip(rng.beta(1.6, 1.6, n), 0, 1)
    y = low + ty * height
    # head hairs point up (80 deg), the body's up and out (25 deg), the tail's out and down
    phi = np.radians(np.interp(tx, [0.0, 0.2, 0.6, 1.0], [80.0, 40.0, 20.0, -15.0]) + rng.normal(0, 10, n)
                     - 10.0 * (ty - 0.5))
    length = rng.uniform(*s.brow_length, n) * (1.0 - 0.3 * tx)
    elevation = np.radians(rng.uniform(6.0, 20.0, n))
    radius = rng.uniform(*s.brow_radius, n)
    ok = np.isfinite(surface.z(x, y))
    return _grow(surface, x[ok], y[ok], phi[ok], length[ok], elevation[ok], radius[ok], HAIR_POINTS["brow"], rng)


def vellus_hairs(surface, features, rng, s):
    """Vellus centre lines on the lid and cheek skin (left eye's frame): (n, 3, 3), (n, 3)."""
    ax, ay = VELLUS_REACH
    cx = 0.5 * (features.medial_canthus[0] + features.lateral_canthus[0])
    n = int(rng.poisson(s.vellus_density * np.pi * ax * ay))
    r, a = np.sqrt(rng.random(n)), rng.uniform(0, 2 * np.pi, n)
    x, y = cx + ax * r * np.cos(a), ay * r * np.sin(a)
    up = np.interp(x, features.upper_margin[:, 0], features.upper_margin[:, 1], left=np.nan, right=np.nan)
    lo = np.interp(x, features.lower_margin[:, 0], features.lower_margin[:, 1], left=np.nan, right=np.nan)
    inside = (y < up + MARGIN_CLEARANCE) & (y > lo - MARGIN_CLEARANCE)  # in the fissure or on a margin
    near_corner = np.minimum(np.hypot(x - features.medial_canthus[0], y - features.medial_canthus[1]),
                             np.hypot(x - features.lateral_canthus[0], y - features.lateral_canthus[1]))
    ok = ~inside & (near_corner > MARGIN_CLEARANCE) & (y < features.brow_low)
    x, y = x[ok], y[ok]
    ok = np.isfinite(surface.z(x, y))
    x, y = x[ok], y[ok]
    m = len(x)
    # a smooth flow: out and down below the eye, out on the upper lid
    phi = np.where(y < 0, np.radians(-45.0), np.radians(-10.0)) + rng.normal(0, 0.5, m)
    length = rng.uniform(*s.vellus_length, m)
    elevation = np.radians(rng.uniform(15.0, 40.0, m))
    radius = rng.uniform(*s.vellus_radius, m)
    return _grow(surface, x, y, phi, length, elevation, radius, HAIR_POINTS["vellus"], rng)


def skin_hairs(eye, rng, settings=None, *, brow_melanin=(2.0, 0.3)):
    """Brow and vellus hairs of a procedural eye region (Hairs, eye frame); an empty Hairs
    for a registered mesh. ``brow_melanin`` (eumelanin, pheomelanin) of the brow, each hair
    varying by +-15 %."""
    s = settings or BrowSettings()
    features = skin_features(eye)
    out = Hairs()
    if features is None or "skin" not in eye.meshes:
        return out
    surface = SkinSurface(eye)
    mirror = eye.morphology.side == "right"
    for kind, make in (("brow", brow_hairs), ("vellus", vellus_hairs)):
        pts, radii = make(surface, features, rng, s)
        if kind == "brow":
            mel = np.asarray(brow_melanin, float)[None] * rng.uniform(0.85, 1.15, (len(pts), 1))
        else:
            mel = np.stack([rng.uniform(*s.vellus_eumelanin, len(pts)), np.full(len(pts), 0.1)], axis=1)
        if mirror:
            pts = pts * np.array([-1.0, 1.0, 1.0])
        out.kinds[kind] = {"points": pts, "radii": radii, "melanin": mel}
    return out
