"""Hair on the skin around the eye: eyebrow hairs and vellus hair (plain numpy).

These are not lashes: the renderer draws them as their own curve shape, which the labels
treat like skin (they hide what lies behind them and are never part of the matte, the
instances or the lash parameters).

Geometry is built in the left eye's frame (skinmap.SkinFeatures, mm) on the procedural skin
mesh and mirrored for a right eye, as region.build_eye_region does. Given the cameras, only
the hairs one of them may see are built (``visible_hairs``), and of the vellus hairs only those
one of them resolves (``resolved_hairs``): the others are dropped after their random draws,
before the skin lookups that cost most of the time. Every hair is a short
curved centre line leaving the skin at a low angle and bending back towards it.

Figures (no published ones on brows or vellus hair, so each is a choice, set to look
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
import functools

import numpy as np

from lashgen.camera import in_frustum
from lashgen.eye.skinmap import skin_features

HAIR_POINTS = {"brow": 5, "vellus": 3}  # centre-line points per hair (4 and 2 curve segments)
SKIN_LIFT = 0.01  # mm: a hair's points stay at least this far (plus its radius) above the skin
MARGIN_CLEARANCE = 1.5  # mm: no vellus hair grows within this distance of the fissure
VELLUS_REACH = (24.0, 22.0)  # mm, half-axes of the ellipse around the eye holding vellus hair
# a hair's points lie within this many times its length of its root: the bend pulls its tip
# back towards the skin (measured: at most 1.015 L over the 5 k hairs of synth samples 1-8 of
# seed 0, median 0.98 L for brows, 0.89 L for vellus); the rest leaves room for the push
# that keeps every point above the skin
HAIR_REACH = 1.25
# A vellus hair is built only where a camera resolves it: where its diameter spans at least
# this share of one of the camera's pixels at the hair's depth. Vellus is sparse, thin
# (12-25 um) and light, so the hairs under half a pixel change an image less than its render
# noise: at synth's 640x480 (50-75 um per pixel) they changed samples 1 and 3 of seed 0 by
# 0.7-0.9 8-bit levels RMSE against 4.8-6.1 of noise at 42 spp, and cost 6 % of a sample's
# path tracing (docs/performance.md). A capture's 20 um pixels keep them all. Brows (50-90 um)
# are dense and dark, so sub-pixel brow hairs still darken the brow together: they are all kept.
VELLUS_MIN_PIXELS = 0.5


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


# Person-to-person ranges (synth's config ``hair`` section takes them as its defaults;
# ``lashgen capture`` draws its individual from them): each widens BrowSettings' value to a
# spread, brows 1.2-2.0 hairs per mm^2 (230-430 a brow), brow melanin 0.6-1.0 of the lashes'
# (brows read slightly lighter than lashes), vellus 0.2-0.6 per mm^2 (kept below a real
# face's count: each costs render time and is well under a pixel at 640x480). The lengths
# and the vellus eumelanin are per-hair ranges, passed on as they are; the others are drawn
# once per person, uniformly.
HAIR_RANGES = {
    "brow_density": (1.2, 2.0),  # hairs per mm^2 of the brow band
    "brow_length": (4.0, 8.0),  # mm, per hair
    "brow_thickness": (0.7, 1.3),  # scale on the brow band's height
    "brow_arch": (1.0, 4.0),  # mm the brow's lower edge rises at its peak
    "brow_melanin": (0.6, 1.0),  # brow melanin / the lashes' mean melanin
    "vellus_density": (0.2, 0.6),  # hairs per mm^2 of lid and cheek skin
    "vellus_length": (0.4, 1.5),  # mm, per hair
    "vellus_eumelanin": (0.05, 0.4),  # per hair
}
DEFAULT_BROW_MELANIN = (2.0, 0.3)  # (eumelanin, pheomelanin) of a brow beside no lashes


def draw_hair(rng, ranges=None):
    """One person's brow and vellus settings drawn from ``ranges`` (HAIR_RANGES' keys, each
    a (low, high) pair; default HAIR_RANGES): a JSON-ready dict of BrowSettings fields plus
    ``brow_melanin_scale``. A drawn field takes one uniform draw when high > low and none
    when the range is a single value."""
    r = HAIR_RANGES if ranges is None else ranges

    def u(key):
        lo, hi = r[key]
        return float(rng.uniform(lo, hi)) if hi > lo else float(lo)

    return {"brow_density": u("brow_density"), "brow_length": list(r["brow_length"]),
            "brow_thickness": u("brow_thickness"), "brow_arch": u("brow_arch"),
            "vellus_density": u("vellus_density"), "vellus_length": list(r["vellus_length"]),
            "vellus_eumelanin": list(r["vellus_eumelanin"]), "brow_melanin_scale": u("brow_melanin")}


@dataclass
class Hairs:
    """Hair centre lines in the eye frame: points (n, k, 3) mm and radii (n, k) mm per
    kind, and per hair eumelanin / pheomelanin (n,)."""

    kinds: dict = field(default_factory=dict)  # kind -> dict(points, radii, melanin (n, 2))

    def __len__(self):
        return sum(len(k["points"]) for k in self.kinds.values())


def _barycentric_transforms(tri):
    """(m, 3, 2) affine maps of a 2D Delaunay triangulation's triangles to barycentric
    coordinates, laid out as ``Delaunay.transform`` (inverse edge matrix, then the last
    corner; nan for a degenerate triangle), in closed form for all triangles at once."""
    p = tri.points[tri.simplices]  # (m, 3, 2)
    e0, e1 = p[:, 0] - p[:, 2], p[:, 1] - p[:, 2]  # columns of T: T b = x - p2
    det = e0[:, 0] * e1[:, 1] - e1[:, 0] * e0[:, 1]
    scale = np.maximum(np.abs(e0).max(axis=1), np.abs(e1).max(axis=1)) ** 2
    det = np.where(np.abs(det) > 1e-12 * scale, det, np.nan)
    out = np.empty((len(p), 3, 2))
    out[:, 0, 0], out[:, 0, 1] = e1[:, 1] / det, -e1[:, 0] / det
    out[:, 1, 0], out[:, 1, 1] = -e0[:, 1] / det, e0[:, 0] / det
    out[:, 2] = p[:, 2]
    return out


def _give_barycentric_transforms(tri):
    """Hand scipy's Delaunay its barycentric transforms, computed vectorised: scipy builds them
    lazily one triangle at a time (0.3-0.5 s for a skin mesh, most of a sample's geometry
    time) on the first find_simplex. Kept only if point location then still finds each
    triangle from its centroid; otherwise scipy computes its own as before."""
    if getattr(tri, "_transform", False) is not None:  # not this scipy's lazy slot: leave it
        return
    tri._transform = _barycentric_transforms(tri)
    probe = np.linspace(0, len(tri.simplices) - 1, 16).astype(int)
    centroids = tri.points[tri.simplices[probe]].mean(axis=1)
    if not np.array_equal(tri.find_simplex(centroids), probe):
        tri._transform = None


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
        _give_barycentric_transforms(self._tri)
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


def _grow(surface, x, y, z, phi, length, elevation, radius, points, rng, visible=None):
    """Centre lines (m, points, 3) of hairs rooted at (x, y) on the skin (z: its depth
    there), heading at angle phi (rad, in the xy plane, 0 = lateral) and leaving the skin at
    ``elevation`` (rad), bending back towards it; radii (m, points) tapering to 30 % at the
    tip; and keep (n,) bool, the hairs grown (m of the n given): those ``visible`` (a
    function of roots (n, 3), lengths (n,) and root radii (n,) mm, see skin_hairs) keeps, all
    without it.
    Every draw is made for all n hairs, so the kept ones are what they are without culling."""
    bend = rng.uniform(0.6, 1.0, len(x)) * 2 * np.sin(elevation)  # tip ends 0-40 % of L sin(a) above
    keep = np.ones(len(x), bool)
    if visible is not None:
        keep = np.asarray(visible(np.stack([x, y, z], axis=1), length, radius), bool)
        x, y, z, phi, length, elevation, radius, bend = (a[keep] for a in (x, y, z, phi, length, elevation, radius,
                                                                            bend))
    n = surface.normal(x, y)
    root = np.stack([x, y, z], axis=1) + n * SKIN_LIFT
    t = np.stack([np.cos(phi), np.sin(phi), np.zeros_like(phi)], axis=1)
    t -= np.einsum("ij,ij->i", t, n)[:, None] * n
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    d0 = np.cos(elevation)[:, None] * t + np.sin(elevation)[:, None] * n
    s = np.linspace(0.0, 1.0, points)
    L = length[:, None, None]
    pts = root[:, None] + L * (s[None, :, None] * d0[:, None] - 0.5 * bend[:, None, None] * s[None, :, None] ** 2
                               * n[:, None])
    r = radius[:, None] * (1.0 - 0.7 * s[None, :])
    # keep every point above the skin (the skin curves away under the brow, not everywhere)
    # (the root itself sits SKIN_LIFT above it, half sunk in: the hair leaves the skin there)
    floor = surface.z(pts[:, 1:, 0], pts[:, 1:, 1]) + r[:, 1:] + SKIN_LIFT
    pts[:, 1:, 2] = np.where(np.isfinite(floor), np.maximum(pts[:, 1:, 2], floor), pts[:, 1:, 2])
    return pts, r, keep


def brow_hairs(surface, features, rng, s, visible=None):
    """Eyebrow centre lines in the left eye's frame: points (m, 5, 3), radii (m, 5), and
    keep (n,) bool over the n hairs drawn on the skin (``_grow``)."""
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
    z = surface.z(x, y)
    ok = np.isfinite(z)
    return _grow(surface, x[ok], y[ok], z[ok], phi[ok], length[ok], elevation[ok], radius[ok], HAIR_POINTS["brow"],
                 rng, visible)


def vellus_hairs(surface, features, rng, s, visible=None):
    """Vellus centre lines on the lid and cheek skin (left eye's frame): (m, 3, 3), (m, 3)
    and keep (n,) bool as ``brow_hairs``."""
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
    z = surface.z(x, y)
    ok = np.isfinite(z)
    x, y, z = x[ok], y[ok], z[ok]
    m = len(x)
    # a smooth flow: out and down below the eye, out on the upper lid
    phi = np.where(y < 0, np.radians(-45.0), np.radians(-10.0)) + rng.normal(0, 0.5, m)
    length = rng.uniform(*s.vellus_length, m)
    elevation = np.radians(rng.uniform(15.0, 40.0, m))
    radius = rng.uniform(*s.vellus_radius, m)
    return _grow(surface, x, y, z, phi, length, elevation, radius, HAIR_POINTS["vellus"], rng, visible)


def visible_hairs(roots, length, cameras):
    """Which hairs some camera may see: (n,) bool.

    roots : (n, 3) float, mm, in the cameras' frame; length : (n,) float, mm
    cameras : sequence of lashgen.camera.Camera

    A hair's points lie within HAIR_REACH times its length of its root; it is kept when that
    ball, grown by the hair's length once more (its shadow may still fall into the frame
    near the edge) and by the lens's radius (camera.in_frustum), reaches into one of the
    cameras' frustums.
    """
    roots = np.asarray(roots, dtype=np.float64)
    length = np.asarray(length, dtype=np.float64)
    keep = np.zeros(len(roots), bool)
    for cam in cameras:  # a few views; each test is vectorised over the hairs
        keep |= in_frustum(roots, (HAIR_REACH + 1.0) * length + cam.aperture_radius, **cam.view())
    return keep


def resolved_hairs(roots, radius, cameras, min_pixels):
    """Which hairs some camera resolves: (n,) bool, True where the hair's diameter (2 x its
    root ``radius``, mm) spans at least ``min_pixels`` of that camera's pixel at the root's
    depth (the camera's horizontal field of view over its width)."""
    roots = np.asarray(roots, dtype=np.float64)
    diameter = 2.0 * np.asarray(radius, dtype=np.float64)
    keep = np.zeros(len(roots), bool)
    for cam in cameras:
        depth = (roots - cam.origin) @ cam.forward
        pixel = 2.0 * np.maximum(depth, 1e-9) * np.tan(np.radians(cam.fov) / 2.0) / cam.width
        keep |= (depth > 0) & (diameter >= min_pixels * pixel)
    return keep


def skin_hairs(eye, rng, settings=None, *, brow_melanin=DEFAULT_BROW_MELANIN, cameras=None,
               vellus_min_pixels=VELLUS_MIN_PIXELS):
    """Brow and vellus hairs of a procedural eye region (Hairs, eye frame); an empty Hairs
    for a registered mesh. ``brow_melanin`` (eumelanin, pheomelanin) of the brow, each hair
    varying by +-15 %. ``cameras`` (lashgen.camera.Camera, in the eye's frame): only the
    hairs one of them may see (``visible_hairs``) are built, and of the vellus hairs only
    those one of them resolves (``resolved_hairs`` at ``vellus_min_pixels``; 0 keeps every
    vellus hair in view); the others are dropped after their draws and before their
    geometry, so the kept hairs are the same, bit for bit, as without ``cameras``; None keeps
    every hair."""
    s = settings or BrowSettings()
    features = skin_features(eye)
    out = Hairs()
    if features is None or "skin" not in eye.meshes:
        return out
    surface = SkinSurface(eye)
    flip = np.array([-1.0, 1.0, 1.0]) if eye.morphology.side == "right" else np.ones(3)
    visible = None
    if cameras is not None:
        cameras = list(cameras)

        def visible(roots, length, radius, min_pixels):  # roots in the left eye's frame
            roots = roots * flip
            keep = np.zeros(len(roots), bool)
            for cam in cameras:  # in view of, and (at min_pixels > 0) resolved by, the same camera
                seen = visible_hairs(roots, length, [cam])
                keep |= seen & resolved_hairs(roots, radius, [cam], min_pixels) if min_pixels > 0 else seen
            return keep

    for kind, make in (("brow", brow_hairs), ("vellus", vellus_hairs)):
        within = None if visible is None else functools.partial(
            visible, min_pixels=vellus_min_pixels if kind == "vellus" else 0.0)
        pts, radii, keep = make(surface, features, rng, s, within)
        n = len(keep)  # the melanin is drawn for every hair on the skin, kept or not
        if kind == "brow":
            mel = np.asarray(brow_melanin, float)[None] * rng.uniform(0.85, 1.15, (n, 1))
        else:
            mel = np.stack([rng.uniform(*s.vellus_eumelanin, n), np.full(n, 0.1)], axis=1)
        out.kinds[kind] = {"points": pts * flip, "radii": radii, "melanin": mel[keep]}
    return out


def person_hairs(eye, drawn, rng, *, lash_melanin=None, cameras=None, vellus_min_pixels=VELLUS_MIN_PIXELS):
    """The hairs of a person drawn by ``draw_hair`` (``drawn``, its dict): their brow's
    melanin is the mean of ``lash_melanin`` ((n, 2) eumelanin, pheomelanin of the lashes'
    points; DEFAULT_BROW_MELANIN without lashes) times ``brow_melanin_scale``; ``rng`` draws
    the geometry, ``cameras`` culls it (skin_hairs)."""
    h = dict(drawn)
    scale = h.pop("brow_melanin_scale", 1.0)
    settings = BrowSettings(**{k: tuple(v) if isinstance(v, list) else v for k, v in h.items()})
    mel = np.asarray(lash_melanin if lash_melanin is not None else [], dtype=np.float64).reshape(-1, 2)
    mel = mel.mean(axis=0) if len(mel) else np.asarray(DEFAULT_BROW_MELANIN)
    return skin_hairs(eye, rng, settings, brow_melanin=mel * scale, cameras=cameras,
                      vellus_min_pixels=vellus_min_pixels)


STRAY_POINTS = 12  # centre-line points of a stray scalp hair (11 curve segments over 30-90 mm)
STRAY_RADIUS = (0.03, 0.05)  # mm: scalp hair is 60-100 um thick (terminal hair, as the brows)
STRAY_LIFT = (1.0, 6.0)  # mm a lock hangs in front of the skin (and of the cornea) beneath it


def _hair_frame(eye):
    """Where hair in front of a procedural eye lies: (its SkinSurface, the z of the frontmost
    mesh that is not skin, the canthi's middle), or None for a registered mesh."""
    features = skin_features(eye)
    if features is None or "skin" not in eye.meshes:
        return None
    front = max(float(np.asarray(m.vertices)[:, 2].max()) for k, m in eye.meshes.items() if k != "skin")
    return SkinSurface(eye), front, 0.5 * (features.medial_canthus + features.lateral_canthus)


def stray_hairs(eye, rng, drawn):
    """Scalp hair fallen across the eye, for training images whose hair is not lash: ``drawn``
    (``synth``'s per-sample draw: ``locks``, ``hairs`` per lock, ``length`` (mm) and
    ``eumelanin`` / ``pheomelanin``) as locks of near-parallel, gently bent strands through the
    eye region, each hanging a few mm in front of the skin and the cornea beneath it. Returns
    a Hairs kind dict (points (n, STRAY_POINTS, 3), radii, melanin (n, 2)) in the eye frame, or
    None for a registered mesh."""
    frame = _hair_frame(eye)
    if frame is None:
        return None
    surface, front, centre = frame
    s = np.linspace(0.0, 1.0, STRAY_POINTS)
    pts, radii = [], []
    for _ in range(int(drawn["locks"])):
        through = centre + rng.uniform([-14.0, -10.0], [14.0, 14.0])
        # falling from the forehead: near vertical, either way
        angle = np.radians(-90.0 + rng.normal(0.0, 35.0))
        across = np.array([-np.sin(angle), np.cos(angle)])  # each strand runs along its own angle below
        length = float(drawn["length"]) * rng.uniform(0.8, 1.2)
        bend = rng.uniform(-0.15, 0.15) * length
        lift = rng.uniform(*STRAY_LIFT)
        n = max(int(drawn["hairs"]), 1)
        offset = rng.normal(0.0, 0.8, n)  # mm across the lock
        spread = rng.normal(0.0, 0.03, n)  # rad: strands fan out a little
        for k in range(n):
            a = angle + spread[k]
            d = np.array([np.cos(a), np.sin(a)])
            xy = (through + offset[k] * across)[None] + ((s - 0.5) * length)[:, None] * d[None] \
                + (bend * np.sin(np.pi * s))[:, None] * across[None]
            under = surface.z(xy[:, 0], xy[:, 1])
            z = np.where(np.isfinite(under), under, front) + lift + rng.normal(0.0, 0.2)
            # in front of the fissure's contents (cornea, lashes' roots) as well as the skin
            z = np.maximum(z, front + 0.5)
            pts.append(np.column_stack([xy, z]))
            radii.append(np.full(STRAY_POINTS, rng.uniform(*STRAY_RADIUS)))
    if not pts:
        return None
    flip = np.array([-1.0, 1.0, 1.0]) if eye.morphology.side == "right" else np.ones(3)
    melanin = np.tile([float(drawn["eumelanin"]), float(drawn["pheomelanin"])], (len(pts), 1))
    melanin *= rng.uniform(0.85, 1.15, (len(pts), 1))
    return {"points": np.asarray(pts) * flip, "radii": np.asarray(radii), "melanin": melanin}


FRINGE_POINTS = 10  # centre-line points of a fringe hair (from above the frame down to its hem)
FRINGE_LIFT = (0.3, 2.5)  # mm a fringe lies in front of the skin (on the brow, over the lid)


def fringe_hairs(eye, rng, drawn):
    """A fringe (bangs) over the brow, for training images whose dense scalp hair is not lash:
    ``drawn`` (synth's per-sample draw: ``hairs``, ``hem`` (mm above the canthi's middle where
    the fringe ends; low hems hang over the upper lid and lashes), ``slant`` (deg from vertical,
    the way it is combed), ``eumelanin`` / ``pheomelanin``) as near-parallel strands falling from
    30-50 mm above the eye to a ragged hem, lying on the skin a little in front of it, in front of
    the cornea where they hang over the eye. Returns a Hairs kind dict (points (n, FRINGE_POINTS,
    3), radii, melanin (n, 2)) in the eye frame, or None for a registered mesh."""
    frame = _hair_frame(eye)
    if frame is None:
        return None
    surface, front, centre = frame
    n = max(int(drawn["hairs"]), 1)
    slant = np.radians(float(drawn["slant"]))
    # each hair: where it crosses the hem, its own slant and sweep, how far it hangs past the hem
    x_hem = centre[0] + rng.uniform(-24.0, 30.0, n)
    hem = centre[1] + float(drawn["hem"]) + 1.2 * np.sin(x_hem * rng.uniform(0.3, 0.7)) + rng.normal(0.0, 0.8, n)
    angle = slant + rng.normal(0.0, np.radians(4.0), n)
    top = rng.uniform(30.0, 50.0, n)  # mm the hair runs up from its tip, past the frame's top
    sweep = rng.normal(0.0, 1.5, n)  # mm of bow across its length
    lift = rng.uniform(*FRINGE_LIFT, n)
    s = np.linspace(0.0, 1.0, FRINGE_POINTS)[None, :]  # 0 at the tip, 1 at the top
    along = s * top[:, None]
    x = x_hem[:, None] + along * np.sin(angle)[:, None] + sweep[:, None] * np.sin(np.pi * s)
    y = hem[:, None] + along * np.cos(angle)[:, None]
    under = surface.z(x.ravel(), y.ravel()).reshape(x.shape)
    z = np.where(np.isfinite(under), under, front) + lift[:, None]
    over_eye = (y < centre[1] + 8.0) & ~np.isfinite(under)
    z = np.where(over_eye, np.maximum(z, front + 0.5), z)  # hanging over the fissure: in front of it
    pts = np.stack([x, y, z], axis=-1)
    flip = np.array([-1.0, 1.0, 1.0]) if eye.morphology.side == "right" else np.ones(3)
    melanin = np.tile([float(drawn["eumelanin"]), float(drawn["pheomelanin"])], (n, 1))
    melanin *= rng.uniform(0.85, 1.15, (n, 1))
    radii = np.repeat(rng.uniform(*STRAY_RADIUS, (n, 1)), FRINGE_POINTS, axis=1)
    return {"points": pts * flip, "radii": radii, "melanin": melanin}


GLASSES_POINTS = 64  # centre-line points of a glasses rim


def glasses_frame(eye, rng, drawn):
    """A glasses frame's rim and temple in front of the eye, for training images whose frame is
    not lash: ``drawn`` (synth's draw: ``width`` and ``height`` of the rim (mm), its tube
    ``radius`` (mm), ``distance`` in front of the cornea (mm) and ``eumelanin``: dark frames
    high, brown ones low) as a rounded rectangle around the eye and a bar running back from its
    outer side. Returns a Hairs kind dict in the eye frame (drawn with the hair material: a
    glossy dark tube), or None for a registered mesh."""
    features = skin_features(eye)
    if features is None or "skin" not in eye.meshes:
        return None
    front = max(float(np.asarray(m.vertices)[:, 2].max()) for k, m in eye.meshes.items() if k != "skin")
    centre = 0.5 * (features.medial_canthus + features.lateral_canthus) + rng.uniform([-3.0, 0.0], [3.0, 4.0])
    half = np.array([drawn["width"], drawn["height"]]) / 2
    # a superellipse: between an ellipse (2) and a rectangle (large)
    p = rng.uniform(2.5, 5.0)
    t = np.linspace(0.0, 2 * np.pi, GLASSES_POINTS)
    c, s = np.cos(t), np.sin(t)
    xy = centre + half * np.column_stack([np.sign(c) * np.abs(c) ** (2 / p), np.sign(s) * np.abs(s) ** (2 / p)])
    z = front + drawn["distance"] + 1.5 * (1 - np.abs(c))  # the rim curves back a little at its sides
    rim = np.column_stack([xy, z])
    # the temple leaves the rim's outer side (+x: lateral in the left eye's frame) toward the ear
    start = rim[np.argmin(np.abs(t))]
    temple = start + np.outer(np.linspace(0, 1, GLASSES_POINTS), [12.0, 0.0, -40.0])
    flip = np.array([-1.0, 1.0, 1.0]) if eye.morphology.side == "right" else np.ones(3)
    pts = np.stack([rim, temple]) * flip
    radii = np.full((2, GLASSES_POINTS), float(drawn["radius"]))
    melanin = np.tile([float(drawn["eumelanin"]), 0.3], (2, 1))
    return {"points": pts, "radii": radii, "melanin": melanin}
