"""Procedural, parametric eye region.

Geometry in mm in lashgen's eye frame: origin at the eyeball centre, +z out of the face
(straight gaze), +y up, +x towards the subject's left. Everything is built for a left eye
(outer corner at +x) and mirrored for a right eye.

Pieces (each a ``Mesh`` tagged with the material it should get):
- ``sclera``, ``cornea`` (closed dielectric volume: cap + back), ``iris``, ``pupil``;
- ``conjunctiva``: the wet tissue filling the eye corners where the fissure is wider
  than the eyeball, blended smoothly into the eyeball and textured as the sclera (no seam),
  with the pink caruncle faded in at the inner corner;
- ``skin``: upper and lower lid skin with their margins, joined at the corners;
- the lash implantation areas (one ``ImplantationArea`` per lid): the lid-margin strip
  from its posterior edge (on the eyeball, v = 0) to just past its anterior edge, where
  the lashes grow. It is part of the skin mesh, so roots sit on the rendered skin.
"""

import copy
from dataclasses import dataclass, field

import numpy as np

from lashgen.eye.implantation import ImplantationArea
from lashgen.eye.morphology import LIMBUS_MARGIN, VISIBLE_CORNEA_ASPECT, Morphology
from lashgen.polyline import resample

LIDS = ("upper", "lower")

# Where the numbers below come from. Anatomical figures are from published measurements
# (cited where used; see eye/morphology.py for the fissure and globe); the rest is modelling choice, said as such, with what it
# was tuned to. "The default eye" is Morphology(): fissure 27.1 x 9.7 mm, eyeball radius 12 mm,
# iris radius 5.625 mm, so the limbus (iris + LIMBUS_MARGIN) has radius 5.875 mm (the visible
# cornea 11.75 mm wide; the sclera overlaps it at the top and bottom, 11 mm tall).

# -- fissure outline (front view), in fractions of the fissure width w / height h
# The canthal chord's middle sits CHORD_CENTRE_X * w lateral of the pupil centre and
# CHORD_CENTRE_Y mm below it: the canthi lie at -0.53 w (medial) and +0.47 w (lateral) from the
# pupil. A choice (no published figure) that puts the pupil a little lateral of the
# fissure's middle, as in front photographs of the average eye.
CHORD_CENTRE_X = -0.03
CHORD_CENTRE_Y = -0.6  # mm
# Peaks of the lid margins along the chord (fraction t, inner -> outer) and their fullness
# (the exponent of the bump: lower is boxier). The upper peak at t = 0.47 lies 0.06 w = 1.6 mm
# nasal of the pupil on the default eye: a clinical study of lid contours gives the upper-lid peak
# 1.1 +- 1.3 mm from the pupil centre. The lower lid's lowest point, 0.8 mm lateral (t = 0.56), and both
# fullness values are choices matching front photographs.
UPPER_PEAK, UPPER_FULLNESS = 0.47, 0.72
LOWER_PEAK, LOWER_FULLNESS = 0.56, 0.95
# The upper margin peaks Morphology.upper_cover below the top of the visible cornea
# (Morphology.cornea_half_height above the pupil centre), the lower margin fissure_height below
# that: on the default eye (centred) 5.5 - 1.15 = 4.35 mm above the pupil centre and 5.35 mm
# below it, 0.15 mm above the cornea's bottom (morphology.py says where the covers come from).
# A closed eye keeps this slit (mm) between the margins at the middle, narrowing as
# sin(pi t)^0.5 to the canthi, so the two lash rows and lid margins never intersect (a choice).
CLOSED_SLIT = 0.25

# -- what the lid margins rest on
# Conjunctiva (the wet tissue in the corners, an ellipsoid set back behind the eyeball): it
# reaches CONJUNCTIVA_REACH mm past each canthus (0.53 w medially, 0.47 w laterally), and at
# least 1.38 / 1.12 eyeball radii medially / laterally; 0.95 r high, 0.90 r deep, so the
# eyeball shows in front of it in the middle. Choices tuned so that no gap opens at the canthi
# for any fissure width and tilt in Morphology's ranges.
CONJUNCTIVA_REACH = 2.5  # mm
CONJUNCTIVA_MEDIAL, CONJUNCTIVA_LATERAL = 1.38, 1.12  # x eyeball radius, half-widths at least
CONJUNCTIVA_HEIGHT, CONJUNCTIVA_DEPTH = 0.95, 0.90  # x eyeball radius
# In the middle the conjunctiva sinks back by CONJUNCTIVA_SINK * exp(-(x / (CONJUNCTIVA_SINK_X
# r))^4) mm, so that around the cornea it lies more than SUPPORT_BLEND behind the eyeball (the
# eyeball alone is the surface there, up to 1.2 mm outside the limbus) while the corners (beyond
# 0.85 r, where the sink is under 0.2 mm) keep their shape (a choice)
CONJUNCTIVA_SINK, CONJUNCTIVA_SINK_X = 1.5, 0.67  # mm, x eyeball radius
# The caruncle, a Gaussian bump CARUNCLE_HEIGHT mm high whose centre is CARUNCLE_INSET mm
# lateral of the medial canthus and 0.4 mm below the pupil's level, with 1/e half-widths
# 1.6 x 1.3 mm (a choice, no published figure).
CARUNCLE_HEIGHT, CARUNCLE_INSET, CARUNCLE_Y = 1.3, 2.2, -0.4  # mm
CARUNCLE_HALF_WIDTHS = (1.6, 1.3)  # mm, x and y
# Width (mm) of the smooth maximum of eyeball and conjunctiva depths (a polynomial smooth
# max: exactly the larger of the two where they differ by more than SUPPORT_BLEND, blended over
# that depth difference where they meet), so the margins pass from one onto the other without
# a kink, and the eyeball is exactly the eyeball away from the corners.
SUPPORT_BLEND = 1.0  # mm
# The conjunctiva mesh is that support surface wherever it is not the eyeball itself (there
# the sclera mesh is the surface); its caruncle weight fades from 0 to 1 as the caruncle's
# bump rises from CARUNCLE_EDGE[0] to CARUNCLE_EDGE[1] of its height (a choice: a soft edge
# about 0.8 mm wide on the default eye, like the pink fading into the white in photographs)
CARUNCLE_EDGE = (0.15, 0.7)

# -- lid-margin strip (the implantation areas)
MARGIN_LIFT = 0.03  # mm off the support, so the margin never dips into the eyeball mesh
# Width of the margin strip from its posterior edge (on the eyeball) to its anterior edge
# (lashes grow on the anterior part): CORNER_MARGIN at the canthi plus the upper / lower lid's
# MARGIN_WIDTH at the middle, tapering as sin(pi t)^0.35; the anterior edge also leans away
# from the fissure by MARGIN_LEAN. Default eye, at the middle: 1.75 / 1.5 mm (upper / lower)
# out from the support and 0.85 / 0.7 mm aside, a strip ~1.9 / 1.7 mm across: the widths
# model/prior.py's lash-root v profiles assume (~2 / 1.7 mm); lid margins are about 2 mm thick
# (a choice: no published figure). The upper lid overhangs the eyeball a little:
# with the studio rig the white 0.2 mm below the margin gets 7-15 % less light than without
# the lids (tests/render/test_scene_eye.py). A margin facing straight down (less lean) would
# shadow more, but its faces then turn edge-on to the eyeball's radial direction and the
# implantation area's outward orientation, hence the lashes' frames, becomes ambiguous.
MARGIN_WIDTH = {"upper": 1.3, "lower": 1.05}  # mm
CORNER_MARGIN = 0.45  # mm
MARGIN_LEAN = {"upper": 0.85, "lower": 0.7}  # mm
MARGIN_TAPER = 0.35  # exponent of sin(pi t)
MARGIN_BULGE = 0.12  # outward bulge of the rounded margin, fraction of its width
# The skin mesh's per-vertex ``margin`` weight (1 on the margin strip) fades out over
# MARGIN_FADE mm of skin in front of the anterior edge: the renderer blends the redder, moister
# margin look in by it (a choice: the margin's colour ends within a few tenths of a mm)
MARGIN_FADE = 0.35  # mm

# -- skin away from the margins (depth z as a function of x, y, mm)
# Lid skin lies on the eyeball LID_SKIN mm thick (upper-lid skin and orbicularis, a choice) and
# falls off by LID_FALLOFF mm per mm beyond the eyeball's rim. Around it, the face:
LID_SKIN = 1.2  # mm
LID_FALLOFF = 3.0
FACE_BASE = 0.8  # x eyeball radius: the face's depth where brow, nose, temple, cheek add nothing
# brow ridge: rises BROW_RISE mm above FACE_BASE (a sigmoid centred BROW_Y mm above the pupil,
# BROW_WIDTH mm wide): 9.6 + 3.6 = 13.2 mm, about the default eye's corneal apex (13.3 mm),
# so the brow's profile lines up with the cornea in side views; BROW_Y puts it above the upper
# lid's crease and fold (crease below). A choice: no published figure.
BROW_RISE, BROW_Y, BROW_WIDTH = 3.6, 12.5, 2.6  # mm
# side of the nose: rises NOSE_RISE mm medial of NOSE_X (2.6 mm medial of the default eye's
# medial canthus at -14.4 mm), over NOSE_WIDTH mm (a choice)
NOSE_RISE, NOSE_X, NOSE_WIDTH = 4.5, -17.0, 3.0  # mm
# temple: recedes quadratically (TEMPLE_CURVE mm per mm^2) lateral of TEMPLE_X, above about
# y = -2 mm (blend over 4 mm); 10 mm further out the skin lies 1.8 mm deeper (a choice)
TEMPLE_CURVE, TEMPLE_X = 0.018, 9.0  # 1/mm, mm
# cheek: recedes quadratically below CHEEK_Y (3.3 mm below the default lower margin), and
# laterally (CHEEK_LATERAL_CURVE beyond CHEEK_X) below the eye (a choice)
CHEEK_CURVE, CHEEK_Y = 0.012, -9.0  # 1/mm, mm
CHEEK_LATERAL_CURVE, CHEEK_X = 0.006, 6.0  # 1/mm, mm
FACE_BLEND = 0.8  # 1/mm, sharpness of the smooth maximum of lid skin and face
# The region ends on an ellipse REGION_HALF_WIDTH x REGION_HALF_HEIGHT mm around
# (0, REGION_CENTRE_Y): 1.7 x 1.9 times the reach of the widest view lashgen renders (synth:
# fov 15.5 deg at 210 mm, a 57 x 43 mm frame, seen from up to 25 deg yaw and 20 deg pitch with
# the aim point jittered 1.5 mm: ~33 x 24 mm from the lid margin; the capture rig: 33 x 25 mm
# frames from up to 34 deg), so oblique close-ups never see the edge of the region.
REGION_HALF_WIDTH, REGION_HALF_HEIGHT, REGION_CENTRE_Y = 56.0, 46.0, 1.0  # mm
RING_SPACING = 1.8  # skin rings at fractions f^1.8 of the way out: dense near the margin
MARGIN_BLEND = 2.5  # mm, the margin's depth offset fades into the face over this distance
# Upper lid crease, fixed in the face (it does not move when the lid closes): CREASE_RISE mm
# above the open-eye margin at the middle, plus CREASE_OFFSET, fading to the corners; a groove
# CREASE_DEPTH mm deep (CREASE_WIDTH wide) with the skin fold FOLD_HEIGHT mm high FOLD_ABOVE mm
# above it (FOLD_WIDTH wide). Lower lid: a soft crease LOWER_CREASE_DEPTH deep LOWER_CREASE_R
# mm from the margin. Choices matching photographs: no published crease figures.
CREASE_RISE, CREASE_OFFSET = 7.0, 0.8  # mm
CREASE_DEPTH, CREASE_WIDTH = 0.9, 0.8  # mm
FOLD_HEIGHT, FOLD_ABOVE, FOLD_WIDTH = 0.25, 1.8, 1.5  # mm
LOWER_CREASE_DEPTH, LOWER_CREASE_R, LOWER_CREASE_WIDTH = 0.3, 6.0, 1.6  # mm
# Tear meniscus (the wet line where lid meets eyeball): tube radius at the middle, mm. The
# lower lid holds the larger meniscus (a choice: ~0.2 mm is the usual lower tear-meniscus size).
TEAR_RADIUS = {"upper": 0.12, "lower": 0.22}

# -- globe (mm)
SCLERA_EXTENT = 0.92  # the sclera covers polar angles up to 0.92 pi from the gaze axis
# the sclera texture's u seam lies straight up (phi = pi / 2), under the upper lid, so that the
# conjunctiva at both canthi, textured with the same mapping, never straddles it
SCLERA_PHI0 = np.pi / 2
IRIS_SETBACK = 0.75  # iris plane behind the limbus plane (the anterior chamber in front)
CORNEA_BACK = 0.15  # the closed cornea volume ends this far behind the iris plane
IRIS_CONE = 0.12  # the pupil margin sits this much forward of the iris root
SKIN_UV_SPAN = 80.0  # mm of skin across the planar texture coordinates
LIMBUS_POINTS = 64  # points of the limbus landmark (the visible cornea's outline)


@dataclass
class Mesh:
    """A triangle mesh. vertices (n, 3) mm, faces (m, 3) int, uv (n, 2) or None;
    ``material`` names the appearance the renderer gives it."""

    name: str
    vertices: np.ndarray
    faces: np.ndarray
    uv: np.ndarray | None = None
    material: str = "skin"
    # per-vertex scalar attributes {name: (n,) float} the material may read (e.g. the
    # conjunctiva's caruncle weight); the renderer hands them over as vertex_<name>
    attributes: dict = field(default_factory=dict)

    def transformed(self, matrix):
        m = np.asarray(matrix, dtype=np.float64)
        verts = self.vertices @ m[:3, :3].T + m[:3, 3]
        faces = self.faces if np.linalg.det(m[:3, :3]) > 0 else self.faces[:, ::-1].copy()
        return Mesh(self.name, verts, faces, None if self.uv is None else self.uv.copy(), self.material,
                    {k: np.array(a, copy=True) for k, a in self.attributes.items()})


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
        out = (np.empty((n, 3)), np.empty((n, 3, 3))) + ((np.empty((n, 2)),) if return_uv else ())
        for i, lid in enumerate(LIDS):
            sel = eyelid == i
            if sel.any():
                for a, part in zip(out, self.implantation_area(lid).lookup(u[sel], v[sel], return_uv=return_uv)):
                    a[sel] = part
        return out

    def closest(self, eyelid, points):
        """Closest point of each lash's own lid's implantation area to a query point.

        eyelid : (n,) int, index into LIDS; points : (n, 3) float, mm
        Returns surface_points (n, 3), uv (n, 2), distance (n,)
        """
        eyelid = np.asarray(eyelid)
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        n = len(points)
        out = (np.empty((n, 3)), np.empty((n, 2)), np.empty(n))
        for i, lid in enumerate(LIDS):
            sel = eyelid == i
            if sel.any():
                for a, part in zip(out, self.implantation_area(lid).closest(points[sel])):
                    a[sel] = part
        return out

    def lid_distances(self, points):
        """(n, len(LIDS)) distance, mm, of each point to each lid's implantation area."""
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        return np.stack([self.implantation_area(lid).closest(points)[2] for lid in LIDS], axis=1)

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
    # pupil a little lateral of the chord's middle (CHORD_CENTRE_*); the tilt turns the
    # chord about its middle
    d = np.array([np.cos(tilt), np.sin(tilt)]) * w
    medial = np.array([CHORD_CENTRE_X * w, CHORD_CENTRE_Y]) - d / 2
    chord = medial[None] + t[:, None] * d[None]
    normal = np.array([-np.sin(tilt), np.cos(tilt)])
    # upper lid peak slightly nasal of the pupil, upper_lid_cover below the visible cornea's
    # top; lower lid lowest slightly lateral, the fissure height below the upper peak
    up = _bump(t, UPPER_PEAK, UPPER_FULLNESS)
    lo = _bump(t, LOWER_PEAK, LOWER_FULLNESS)
    y_chord = chord[:, 1]
    t_peak_u = t[np.argmax(up)]
    t_peak_l = t[np.argmax(lo)]
    chord_y_peak_u = medial[1] + t_peak_u * d[1]
    chord_y_peak_l = medial[1] + t_peak_l * d[1]
    y_up = m.cornea_half_height - m.upper_cover
    h_up = y_up - chord_y_peak_u
    h_lo = h - y_up + chord_y_peak_l
    upper_open = chord + normal[None] * (h_up * up)[:, None]
    lower = chord - normal[None] * (h_lo * lo)[:, None]
    # closing: the upper margin comes down onto the lower one, keeping a CLOSED_SLIT slit
    a = float(m.aperture)
    gap = CLOSED_SLIT * np.sin(np.pi * t) ** 0.5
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
    medial_canthus, lateral_canthus = (CHORD_CENTRE_X - 0.5) * w, (CHORD_CENTRE_X + 0.5) * w
    ax = np.where(x < 0, np.maximum(CONJUNCTIVA_MEDIAL * r, -medial_canthus + CONJUNCTIVA_REACH),
                  np.maximum(CONJUNCTIVA_LATERAL * r, lateral_canthus + CONJUNCTIVA_REACH))
    z = _ellipsoid_z(x, y, ax, CONJUNCTIVA_HEIGHT * r, CONJUNCTIVA_DEPTH * r) \
        - CONJUNCTIVA_SINK * np.exp(-(x / (CONJUNCTIVA_SINK_X * r)) ** 4)
    return z + _caruncle_bump(x, y, m)


def _caruncle_bump(x, y, m):
    """Height (mm) of the caruncle's bump on the conjunctiva at the inner corner."""
    cx = (CHORD_CENTRE_X - 0.5) * m.fissure_width + CARUNCLE_INSET
    hx, hy = CARUNCLE_HALF_WIDTHS
    return CARUNCLE_HEIGHT * np.exp(-(((x - cx) / hx) ** 2 + ((y - CARUNCLE_Y) / hy) ** 2))


def _globe_z(x, y, m):
    q = m.eyeball_radius ** 2 - x ** 2 - y ** 2
    return np.where(q > 0, np.sqrt(np.maximum(q, 0.0)), -np.inf)


def support_z(x, y, m):
    """Depth of what the lid margins rest on: the eyeball or, at the corners, the
    conjunctiva."""
    # smooth max: a hard max would put a kink in the lid margins where they pass from
    # the eyeball onto the conjunctiva
    a, b = _globe_z(x, y, m), _conjunctiva_z(x, y, m)
    return smooth_max(a, b, SUPPORT_BLEND)


def smooth_max(a, b, width):
    """Polynomial smooth maximum of depth fields a, b (either may be -inf): exactly max(a, b)
    where they differ by more than ``width``, C1-continuous, at most width / 4 above it."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    hi = np.maximum(a, b)
    finite = np.isfinite(a) & np.isfinite(b)
    d = np.where(finite, a - b, 0.0)
    h = np.clip(0.5 + 0.5 * d / width, 0.0, 1.0)
    soft = np.where(finite, b + d * h, 0.0) + width * h * (1 - h)
    return np.where(finite, soft, hi)


def _support_normal(x, y, m, h=1e-3):
    dzdx = (support_z(x + h, y, m) - support_z(x - h, y, m)) / (2 * h)
    dzdy = (support_z(x, y + h, m) - support_z(x, y - h, m)) / (2 * h)
    n = np.stack([-dzdx, -dzdy, np.ones_like(x)], axis=-1)
    return n / np.linalg.norm(n, axis=-1, keepdims=True)


def _skin_far_z(x, y, m):
    """Skin depth away from the lid margins: lid skin lying on the eyeball (LID_SKIN thick)
    blended (smooth max) with the face around the orbit: brow ridge above (at about the
    corneal apex depth), nose side medially, temple receding laterally, cheek below (the
    constants at the top say where each number comes from)."""
    r = m.eyeball_radius
    q = (r + LID_SKIN) ** 2 - x ** 2 - y ** 2
    lid = np.sqrt(np.maximum(q, 0.0)) - LID_FALLOFF * np.maximum(-q, 0.0) / (r + LID_SKIN)
    base = r * FACE_BASE
    brow = BROW_RISE / (1 + np.exp(-(y - BROW_Y) / BROW_WIDTH))
    nose = NOSE_RISE / (1 + np.exp((x - NOSE_X) / NOSE_WIDTH))
    temple = -TEMPLE_CURVE * np.maximum(x - TEMPLE_X, 0.0) ** 2 * (1 / (1 + np.exp(-(y + 2) / 4)))
    cheek = -CHEEK_CURVE * np.maximum(-y + CHEEK_Y, 0.0) ** 2 \
        - CHEEK_LATERAL_CURVE * np.maximum(x - CHEEK_X, 0.0) ** 2 / (1 + np.exp(y / 3))
    face = base + brow + nose + temple + cheek
    k = FACE_BLEND
    hi = np.maximum(lid, face)
    return hi + np.log(np.exp(k * (lid - hi)) + np.exp(k * (face - hi))) / k


# --------------------------------------------------------------------------------------
# lid margins in 3D, parameterised by arc length (u)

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
    posterior = np.column_stack([xy, support_z(xy[:, 0], xy[:, 1], m) + MARGIN_LIFT])
    normal = _support_normal(xy[:, 0], xy[:, 1], m)
    tangent = np.gradient(posterior, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    away = np.cross(normal, tangent)  # in the support's tangent plane, across the lid
    away /= np.linalg.norm(away, axis=1, keepdims=True)
    # normal x tangent(inner -> outer) points up; the lower lid's margin leans down
    if lid == "lower":
        away = -away
    # margin thickness (radial) and lean away from the fissure, thinning to the corners
    taper = np.sin(np.pi * t_fine) ** MARGIN_TAPER
    thickness = MARGIN_WIDTH[lid] * taper + CORNER_MARGIN
    lean = MARGIN_LEAN[lid] * taper
    # where the support slopes towards the fissure (canthi of tilted eyes), drop the part of
    # its normal that points into the opening, so the margin never folds back over itself
    into = np.minimum(np.einsum("ij,ij->i", normal, away), 0.0)
    normal = normal - into[:, None] * away
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    anterior = posterior + normal * thickness[:, None] + away * lean[:, None]
    _, t_u = resample(anterior, n_u)
    u = np.linspace(0, 1, n_u)
    # re-evaluate at the arc-length parameters so both edges stay consistent
    post = np.stack([np.interp(t_u, t_fine, posterior[:, j]) for j in range(3)], axis=1)
    ant = np.stack([np.interp(t_u, t_fine, anterior[:, j]) for j in range(3)], axis=1)
    f = np.linspace(0, 1, n_v)
    # the margin is rounded: bulge the strip a little outward in the middle
    nrm = np.stack([np.interp(t_u, t_fine, normal[:, j]) for j in range(3)], axis=1)
    width = np.linalg.norm(ant - post, axis=1)
    bulge = MARGIN_BULGE * width[:, None, None] * np.sin(np.pi * f)[None, :, None] * nrm[:, None, :]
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
    center = np.array([0.0, REGION_CENTRE_Y])
    # far enough out that oblique close-ups never see the edge of the region (REGION_*)
    border = center + np.stack([REGION_HALF_WIDTH * np.cos(phi), REGION_HALF_HEIGHT * np.sin(phi)], axis=1)
    f = (np.arange(1, n_rings + 1) / n_rings) ** RING_SPACING
    xy = a2[:, None] + f[None, :, None] * (border - a2)[:, None]  # (n_u, K, 2)
    x, y = xy[..., 0], xy[..., 1]
    r = np.linalg.norm(xy - a2[:, None], axis=2)
    far = _skin_far_z(x, y, m)
    offset = anterior[:, 2] - _skin_far_z(a2[:, 0], a2[:, 1], m)
    z = far + offset[:, None] * np.exp(-r / MARGIN_BLEND)
    if lid == "upper":
        # lid crease CREASE_RISE + CREASE_OFFSET above the open-eye margin, fixed in the face
        # (it does not move when the lid closes), fading out towards the corners, with the
        # skin fold above it
        t = np.linspace(0, 1, 400)
        open_upper, _ = fissure_outline(m.replace(aperture=1.0), t)
        tx = np.interp(x, open_upper[:, 0], t)
        crease_y = np.interp(x, open_upper[:, 0], open_upper[:, 1]) + CREASE_RISE * np.sin(np.pi * tx) ** 0.6 \
            + CREASE_OFFSET
        dy = y - crease_y
        w = np.sin(np.pi * tx) ** 2
        z += w * (-CREASE_DEPTH * np.exp(-(dy / CREASE_WIDTH) ** 2)
                  + FOLD_HEIGHT * np.exp(-((dy - FOLD_ABOVE) / FOLD_WIDTH) ** 2))
    else:
        # a soft lower-lid crease, fading out towards the corners
        w = np.sin(np.pi * s)[:, None] ** 2
        z += w * (-LOWER_CREASE_DEPTH * np.exp(-((r - LOWER_CREASE_R) / LOWER_CREASE_WIDTH) ** 2))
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
    # tapering to nothing at the corners; the tube's centre sits 0.6 radii off the margin's
    # posterior edge across the lid, so it half fills the lid-eyeball angle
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


def sclera_uv(points, m):
    """Sclera texture coordinates of points (n, 3) mm, from their direction seen from the
    eyeball centre: u = (phi - SCLERA_PHI0) / 2 pi around the gaze axis (0 straight up, 0.25
    medial, 0.5 down, 0.75 lateral for a left eye), v from the limbus (0) to the back of the
    sclera (1), as the sclera mesh maps them."""
    p = np.asarray(points, dtype=np.float64)
    theta_l = np.arcsin(m.cornea_half_height / m.eyeball_radius)
    theta = np.arccos(np.clip(p[:, 2] / np.maximum(np.linalg.norm(p, axis=1), 1e-12), -1, 1))
    u = np.mod(np.arctan2(p[:, 1], p[:, 0]) - SCLERA_PHI0, 2 * np.pi) / (2 * np.pi)
    v = (theta - theta_l) / (np.pi * SCLERA_EXTENT - theta_l)
    return np.stack([u, v], axis=1)


def _conjunctiva_mesh(m, n_u, n_v):
    """The wet surface in the fissure beyond the eyeball: the lid margins' support (the
    eyeball blended smoothly into the conjunctiva at the corners, ``support_z``) wherever it
    is not the eyeball itself, textured as the sclera (same uv mapping, ``sclera_uv``) so
    the white of the eye runs on without a seam from the limbus to the canthi. Its
    ``caruncle`` attribute (0 .. 1) fades in the pink caruncle at the inner corner."""
    t = np.linspace(0, 1, n_u)
    upper, lower = fissure_outline(m, t)
    f = np.linspace(0, 1, n_v)
    # extend 0.8 mm under the lids so no gap shows at the margins, and pull the corner
    # columns 0.6 mm beyond the canthi (choices: just enough at Morphology's extremes)
    up = upper + np.array([0, 0.8]) * np.sin(np.pi * t)[:, None]
    lo = lower - np.array([0, 0.8]) * np.sin(np.pi * t)[:, None]
    xy = lo[:, None] + f[None, :, None] * (up - lo)[:, None]
    xy[0, :, 0] -= 0.6
    xy[-1, :, 0] += 0.6
    x, y = xy[..., 0], xy[..., 1]
    z = support_z(x, y, m)
    z = np.where(np.isfinite(z), z, 0.0)
    verts = np.concatenate([xy, z[..., None]], axis=2).reshape(-1, 3)
    faces = grid_faces(n_u, n_v)
    faces = _outward_orientation(verts, faces, np.tile([0.0, 0.0, 1.0], (len(verts), 1)))
    # where the support is the eyeball itself, the sclera mesh shows: drop those faces
    # (they would only cover it, and the cornea)
    on_globe = (_globe_z(x, y, m) - _conjunctiva_z(x, y, m) >= SUPPORT_BLEND).ravel()
    faces = faces[~on_globe[faces].all(axis=1)]
    uv = sclera_uv(verts, m)
    # faces across the texture's u seam (straight up, under the upper lid) would smear
    # the whole texture across them
    faces = faces[np.ptp(uv[faces, 0], axis=1) < 0.5]
    bump = (_caruncle_bump(x, y, m) / CARUNCLE_HEIGHT).ravel()
    caruncle = np.clip((bump - CARUNCLE_EDGE[0]) / (CARUNCLE_EDGE[1] - CARUNCLE_EDGE[0]), 0, 1)
    caruncle = caruncle * caruncle * (3 - 2 * caruncle)  # smoothstep
    return Mesh("conjunctiva", verts, faces, uv, "conjunctiva", {"caruncle": caruncle})


def _sphere_band(radius, center_z, theta0, theta1, n_theta, n_phi, *, phi0=0.0):
    """Sphere patch theta in [theta0, theta1] from +z, closed in phi (starting at phi0).
    Returns vertices, faces (outward), uv ((phi - phi0) / 2pi, (theta - theta0) / (theta1 -
    theta0))."""
    th = np.linspace(theta0, theta1, n_theta)
    ph = phi0 + np.linspace(0, 2 * np.pi, n_phi + 1)
    T, P = np.meshgrid(th, ph, indexing="ij")
    verts = np.stack([radius * np.sin(T) * np.cos(P), radius * np.sin(T) * np.sin(P),
                      center_z + radius * np.cos(T)], axis=-1).reshape(-1, 3)
    uv = np.stack([(P - phi0) / (2 * np.pi), (T - theta0) / max(theta1 - theta0, 1e-9)], axis=-1).reshape(-1, 2)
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


def _sclera_mesh(m, n_theta, n_phi):
    """The sclera: the eyeball's sphere from the visible limbus, an ellipse rho wide and
    rho * VISIBLE_CORNEA_ASPECT tall (inside the circle where the cornea meets the eyeball, at
    the top and bottom, the sclera runs on under the clear cornea and hides the iris's rim),
    back to SCLERA_EXTENT; uv as ``sclera_uv``."""
    r = m.eyeball_radius
    a = m.iris_radius + LIMBUS_MARGIN
    b = a * VISIBLE_CORNEA_ASPECT
    ph = SCLERA_PHI0 + np.linspace(0, 2 * np.pi, n_phi + 1)
    rho = a * b / np.sqrt((b * np.cos(ph)) ** 2 + (a * np.sin(ph)) ** 2)
    theta0 = np.arcsin(rho / r)
    s = np.linspace(0, 1, n_theta)
    T = theta0[None, :] + s[:, None] ** 1.5 * (np.pi * SCLERA_EXTENT - theta0[None, :])  # denser near the limbus
    P = np.broadcast_to(ph[None, :], T.shape)
    verts = np.stack([r * np.sin(T) * np.cos(P), r * np.sin(T) * np.sin(P), r * np.cos(T)], axis=-1).reshape(-1, 3)
    faces = _outward_orientation(verts, grid_faces(n_theta, n_phi + 1), verts)
    uv = sclera_uv(verts, m)
    uv[:, 0] = ((P - SCLERA_PHI0) / (2 * np.pi)).ravel()  # exactly 0 and 1 at the seam's two copies
    return Mesh("sclera", verts, faces, uv, "sclera")


def globe_meshes(m, detail):
    r = m.eyeball_radius
    rho = m.iris_radius + LIMBUS_MARGIN  # limbus
    z_limbus = np.sqrt(r ** 2 - rho ** 2)
    n_phi = 48 * detail
    meshes = {"sclera": _sclera_mesh(m, 24 * detail, n_phi)}
    # cornea: spherical cap meeting the sclera at the limbus, closed behind the iris
    rc = m.cornea_radius
    zc = z_limbus - np.sqrt(rc ** 2 - rho ** 2)
    cv, cf, cuv = _sphere_band(rc, zc, 0.0, np.arcsin(rho / rc), 10 * detail, n_phi)
    z_iris = z_limbus - IRIS_SETBACK
    z_back = z_iris - CORNEA_BACK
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
    # (the iris disc runs 0.2 mm under the limbus; the pupil disc overlaps the iris by 0.02 mm
    # and sits 0.02 mm behind its margin, so no seam shows)
    iv, if_, iuv = _disk(m.pupil_radius, m.iris_radius + 0.2, z_iris, 8 * detail, n_phi, cone=IRIS_CONE)
    meshes["iris"] = Mesh("iris", iv, if_, iuv, "iris")
    pv, pf, puv = _disk(0.0, m.pupil_radius + 0.02,
                        z_iris + IRIS_CONE * (m.iris_radius + 0.2 - m.pupil_radius) - 0.02, 3, n_phi)
    meshes["pupil"] = Mesh("pupil", pv, pf, puv, "pupil")
    return meshes


def _pupil_and_limbus(m, n=LIMBUS_POINTS):
    """The pupil's centre (3,) and the visible limbus (n, 3), mm: the ellipse where the sclera
    meets the clear cornea, point k at phi = 2 pi k / n from +x (so k = 0, n/4, n/2, 3n/4 are
    its lateral, top, medial and bottom points on a left eye)."""
    r = m.eyeball_radius
    z_limbus = np.sqrt(r ** 2 - (m.iris_radius + LIMBUS_MARGIN) ** 2)
    pupil = np.array([0.0, 0.0, z_limbus - IRIS_SETBACK + IRIS_CONE * (m.iris_radius + 0.2 - m.pupil_radius)])
    a = m.iris_radius + LIMBUS_MARGIN
    b = m.cornea_half_height
    ph = 2 * np.pi * np.arange(n) / n
    x, y = a * np.cos(ph), b * np.sin(ph)
    return pupil, np.stack([x, y, np.sqrt(r ** 2 - x ** 2 - y ** 2)], axis=1)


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
    # mesh resolution: 64 points per detail along each lid (0.5 mm apart on a 30 mm lid at
    # detail 1), 6 across the margin, 28 skin rings per detail out to the region's edge
    n_u, n_v, n_rings = 64 * detail, 6, 28 * detail
    meshes = globe_meshes(m, detail)
    meshes["conjunctiva"] = _conjunctiva_mesh(m, 60 * detail, 24)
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
        landmarks[f"{lid}_margin_posterior"] = grid[:, 0].copy()
        meshes[f"tear_{lid}"] = _tear_meniscus(grid, TEAR_RADIUS[lid], f"tear_{lid}")
    # skin: both lids; orient faces outward (towards +z on average)
    verts, faces, off, margin = [], [], 0, []
    for g in skin_parts:
        nu, nk, _ = g.shape
        # the margin weight: 1 on the margin strip, fading out over MARGIN_FADE mm of skin
        # in front of its anterior edge
        d = np.linalg.norm(g - g[:, n_v - 1:n_v], axis=2)
        d[:, :n_v] = 0.0
        margin.append(np.exp(-(d / MARGIN_FADE) ** 2).ravel())
        verts.append(g.reshape(-1, 3))
        f = grid_faces(nu, nk)
        faces.append(_outward_orientation(g.reshape(-1, 3), f, np.tile([0.0, 0.0, 1.0], (nu * nk, 1))) + off)
        off += nu * nk
    sv = np.concatenate(verts)
    skin_uv = sv[:, :2] / SKIN_UV_SPAN + 0.5  # planar texture coordinates
    meshes["skin"] = Mesh("skin", sv, np.concatenate(faces), skin_uv, "skin", {"margin": np.concatenate(margin)})
    landmarks["pupil_centre"], landmarks["limbus"] = _pupil_and_limbus(m)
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
