"""Mitsuba scenes of an eye region with lashes: the one scene builder of lashgen.

``build_scene`` turns an EyeRegion, lashes, cameras, a light rig and a ``Look`` into a
Mitsuba scene: eye meshes with skin, sclera, conjunctiva, iris and a refractive cornea (or
a grey stand-in occluder read from an OBJ), lashes as one ``bsplinecurve`` shape with the
id ``LASH_SHAPE_ID`` (radius per control point; per-segment colour through a bitmap
indexed by the curve's global uv.y), rectangle area lights and an environment, and one
thin-lens sensor per camera. The capture renders its photos with it and the appearance
fit its forward model (``stand_in_eye``, ``LashCurves`` and ``sentinel_at``).
"""

from contextlib import nullcontext
from dataclasses import dataclass, field
from functools import lru_cache
import os
import tempfile

import numpy as np

from lashgen.errors import LashgenError
from lashgen.model.params import LASH_MODELS
from lashgen.model.prior import melanin_sigma_a
from lashgen.render import textures
from lashgen.render.curves import control_points, curve_file_text
from lashgen.render.lights import ENV_SIZE
from lashgen.seeds import stream

LASH_SAMPLES = 16  # centre-line points per lash -> 15 curve segments
LASH_SHAPE_ID = "lashes"  # id of the curve shape holding every lash (and its parameters' prefix)
TEXTURE_BANK = 6  # procedural skin / sclera / iris textures per kind, reused across samples
TEXTURE_BANK_SEED = 0  # the banks are the same in every run: a sample picks a variant, not a seed
SKIN_TEXTURE_SIZE = 1024  # texels per side of the skin maps: ~0.05 mm per texel over the ~50 mm region
# The point the rig's lights aim at when a rig gives none: the eye's middle in the rigs'
# frame (scenes/rigs/*.json place the eye around x 0, y 1.5, z 11 mm)
DEFAULT_LIGHT_TARGET = (0.0, 1.5, 11.0)
# Sensor clip range (mm): the rigs' cameras stand 60-200 mm from the eye; 1 mm .. 10 m keeps
# every scene point inside it without costing depth precision that a curve hit would notice
NEAR_CLIP_MM, FAR_CLIP_MM = 1.0, 10000.0
# Environment map resolution: that of the procedural interiors (render.lights.ENV_SIZE).
# The gradient rooms need far fewer texels, but Mitsuba compiles an envmap's size into the
# path tracer, so one size lets a gradient-lit and an interior-lit sample share a kernel
ENV_ROWS, ENV_COLUMNS = ENV_SIZE
# The emitters every scene with an eye holds at least: synth's lighting kinds have up to 3
# rectangles (the studio rig) and 1 ring. Dark, never-sampled emitters hidden inside the
# eyeball make up the difference (``dark_lights``), since Mitsuba compiles the number of
# emitters and each one's kind into the path tracer: so padded, the kinds share one kernel
EMITTER_LAYOUT = {"rectangle": 3, "ring": 1}
# A dark emitter's size (mm): far inside the eyeball, which no ray enters
DARK_EMITTER_MM = 1e-3
# Mitsuba's hair BSDF cuticle tilt (degrees): its own default, the 2-3 deg of human hair
# scales in Marschner et al. 2003, "Light scattering from human hair fibers"
HAIR_SCALE_TILT_DEG = 2.0
# The sentinel curve (see write_lash_curves): tiny (radius MIN_CURVE_RADIUS_MM, the curve
# module's floor) with its control points 1 um apart
SENTINEL_STEP_MM = 1e-3
MIN_CURVE_RADIUS_MM = 1e-4
# Every curve shape is padded, by a longer sentinel, to 8192, 16384... segments. Mitsuba
# compiles the size of a curve's colour texture (one row per segment) into the path-tracing
# kernel as a constant; with a few fixed sizes, samples of the same scene structure share one
# compiled kernel instead of compiling their own for 1.3-1.6 s (docs/performance.md, "Kernel
# compilation"). 8192 holds 546 lashes of 15 segments: synth draws 150-320
CURVE_SEGMENT_BUCKET = 8192
# The grey stand-in eye of the appearance fit: a diffuse skin-like reflectance (the middle of
# textures.skin_tone's light-to-medium range) that only occludes and bounces light onto the
# lashes; the light a view sees of the real eye comes from its photo, not from this colour
STAND_IN_EYE_ALBEDO = (0.3, 0.25, 0.22)
# The stand-in's value was chosen by hand when the fit was written (between SKIN_TONES rows 2
# and 3, linear RGB); the diffuse model's measurements in docs/fit-appearance.md used it


@dataclass
class Look:
    """Appearance of an individual's eye region (everything but the lashes' own colour).

    skin_tone linear RGB albedo; iris_colour one of textures.IRIS_COLOURS; texture_variant
    selects the procedural texture variant (0 .. TEXTURE_BANK-1); sclera_redness 0..1.
    """

    skin_tone: tuple = (0.45, 0.28, 0.20)
    iris_colour: str = "brown"
    sclera_redness: float = 0.3
    texture_variant: int = 0
    skin_roughness: float = 1.0  # scale on the roughness map
    skin_specular: float = 0.35  # principled specular (0.08 x this = F0; skin ~0.35, see render.skin)
    skin_detail: float = 1.0  # scale on the fine relief (microrelief, pores); 0 turns it off
    skin_wrinkles: float = 0.3  # crow's feet and lid lines, 0 none .. 1 deep
    skin_margin_redness: float = 1.0  # scale on the lid margins' redness
    skin_darkening: float = 1.0  # scale on the upper-lid fold's and under-eye darkening
    skin_translucency: float = 0.5  # principledthin flatness (subsurface look); 0: principled, no translucency
    makeup: dict | None = None  # eyeliner, eye shadow, freckles (render.textures.makeup_tints); None: none
    lash_model: str = "hair"
    lash_longitudinal_roughness: float = 0.25
    lash_azimuthal_roughness: float = 0.3

    def __post_init__(self):
        if self.lash_model not in LASH_MODELS:
            raise LashgenError(f"lash_model: {self.lash_model!r} is not one of {', '.join(LASH_MODELS)}")
        if self.iris_colour not in textures.IRIS_COLOURS:
            raise LashgenError(f"iris_colour: {self.iris_colour!r} is not one of "
                               f"{', '.join(textures.IRIS_COLOURS)}")

    @classmethod
    def from_dict(cls, d, *, where="look", **overrides):
        """A Look from its ``dataclasses.asdict`` form (as capture.json records it); fields
        it lacks (files written before a field existed) keep their defaults; ``overrides``
        replace fields (e.g. the fit's own lash_model)."""
        import dataclasses

        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise LashgenError(f"{where}: unknown field(s) {', '.join(unknown)} (known: {', '.join(sorted(names))})")
        kw = {**d, **overrides}
        if "skin_tone" in kw:
            kw["skin_tone"] = tuple(float(x) for x in kw["skin_tone"])
        return cls(**kw)


@dataclass
class SceneInfo:
    """What the label pass and the appearance fit need to know about a built scene."""

    lash_shape: object = None  # the mitsuba curve shape holding all lashes (or None)
    lash_count: int = 0
    segments_per_lash: int = LASH_SAMPLES - 1
    eyelid: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int8))
    occluders: list = field(default_factory=list)
    tmpdir: str = ""  # the workdir given to build_scene ("" when it used a temporary one)
    sentinel: np.ndarray | None = None  # (k, 4) control points of the sentinel curve, if any
    lash_texture_key: str = ""  # mi.traverse key of the lashes' colour texture data
    lash_curve_key: str = f"{LASH_SHAPE_ID}.control_points"  # mi.traverse key of their control points

    def curve_parameter(self, ctrl):
        """Flat float32 control points [x, y, z, r] * N of the lash shape for lash control
        points ctrl (n, k, 4) mm, the sentinel curve appended."""
        flat = np.ravel(np.asarray(ctrl, dtype=np.float64))
        if self.sentinel is not None:
            flat = np.concatenate([flat, np.ravel(self.sentinel)])
        return flat.astype(np.float32)

    def texture_rows(self, rows):
        """Colour rows (n * segments, C) of the lashes with the sentinel's rows appended (a
        copy of the last one), as the lash texture holds them."""
        rows = np.asarray(rows)
        if self.sentinel is None:
            return rows
        return np.concatenate([rows, np.repeat(rows[-1:], len(self.sentinel) - 3, axis=0)])


@dataclass
class LashCurves:
    """Lashes given directly as B-spline curves (what the appearance fit renders), instead
    of a LashSet: control_points (n, k, 4) mm (x, y, z, radius), k - 3 segments per lash;
    rows (n * (k - 3), 3) per-segment colour, albedo (diffuse) or absorption sigma_a (hair,
    1/mm) as ``Look.lash_model`` says."""

    control_points: np.ndarray
    rows: np.ndarray
    eyelid: np.ndarray | None = None

    def __len__(self):
        return len(self.control_points)


# -- procedural texture banks (deterministic, cached per process) -------------------------

@lru_cache(maxsize=TEXTURE_BANK)
def _skin_bank(variant):
    rng = stream(TEXTURE_BANK_SEED, "render.skin_texture", variant)
    mod, rough, height = textures.skin_textures(rng, np.ones(3, np.float32), size=SKIN_TEXTURE_SIZE)
    return mod, rough, height


@lru_cache(maxsize=TEXTURE_BANK)
def _sclera_bank(variant):
    return textures.sclera_texture(stream(TEXTURE_BANK_SEED, "render.sclera_texture", variant),
                                   redness=SCLERA_BANK_REDNESS)


@lru_cache(maxsize=4 * TEXTURE_BANK)
def _iris_bank(colour, variant):
    return textures.iris_texture(stream(TEXTURE_BANK_SEED, "render.iris_texture", variant), colour)


@lru_cache(maxsize=TEXTURE_BANK)
def _conjunctiva_bank(variant):
    return textures.conjunctiva_texture(stream(TEXTURE_BANK_SEED, "render.conjunctiva_texture", variant))


def bitmap_texture(mi, array, *, raw=False, nearest=False, wrap="repeat"):
    d = {"type": "bitmap", "bitmap": mi.Bitmap(np.ascontiguousarray(array, dtype=np.float32)),
         "wrap_mode": wrap}
    if raw:
        d["raw"] = True
    if nearest:
        d["filter_type"] = "nearest"
    return d


# Eye-region materials. The procedural textures carry the spatial detail; these scalars set
# the look and were set by hand for plausible renders (no measured source) unless a source is
# named. They do not enter the appearance fit, which sees the eye only through the photos.
SKIN_SHEEN = 0.2  # principled: skin's oily sheen, weak (its specular is Look.skin_specular)
SKIN_BUMP_SCALE = 0.015  # mm of relief per unit of the bank's height map
SKIN_MIN_ROUGHNESS = 0.05  # floor on the roughness map after Look.skin_roughness scales it
SCLERA_BANK_REDNESS = 0.3  # the redness the sclera bank is drawn with (Look's default)
SCLERA_RETINT = 0.15  # green/blue scale per unit of Look.sclera_redness away from the bank's
# Cornea: refractive index 1.376, Gullstrand's schematic eye; GGX alpha 0.02, a slightly rough
# dielectric, so that light sources reflected in it (catchlights) come from light sampling,
# not from rare specular bounces, and render without speckle (blurs the iris well under a px)
CORNEA_IOR, CORNEA_ALPHA = 1.376, 0.02
TEAR_IOR, TEAR_ALPHA = 1.336, 0.03
PUPIL_ALBEDO = 0.004  # nearly black: the retina returns almost nothing at these angles


def material_dicts(mi, look, *, eye=None):
    """Mitsuba BSDF dicts for each eye-region material name; ``eye`` (a procedural region)
    places the skin's regional tints and wrinkles (render.skin)."""
    from lashgen.render.skin import skin_bsdf

    v = int(look.texture_variant) % TEXTURE_BANK
    skin = skin_bsdf(mi, look, _skin_bank(v), eye=eye, bump_scale=SKIN_BUMP_SCALE, min_roughness=SKIN_MIN_ROUGHNESS,
                     sheen=SKIN_SHEEN)
    sclera = _sclera_bank(v).copy()
    if look.sclera_redness != SCLERA_BANK_REDNESS:  # re-tint the veins: pull red towards white or deeper red
        sclera[..., 1:] *= (1.0 - SCLERA_RETINT * (look.sclera_redness - SCLERA_BANK_REDNESS))
    sclera = {"type": "principled", "base_color": bitmap_texture(mi, np.clip(sclera, 0, 1)), "roughness": 0.25,
              "specular": 0.5, "clearcoat": 1.0, "clearcoat_gloss": 0.95}
    caruncle = {"type": "principled", "base_color": bitmap_texture(mi, _conjunctiva_bank(v)), "roughness": 0.3,
                "clearcoat": 1.0, "clearcoat_gloss": 0.9}
    return {
        "skin": skin,
        "sclera": sclera,
        # the conjunctiva is the sclera's white (same texture and mapping) fading into the
        # pink caruncle by the mesh's per-vertex caruncle weight
        "conjunctiva": {"type": "blendbsdf", "weight": {"type": "mesh_attribute", "name": "vertex_caruncle"},
                        "bsdf_0": sclera, "bsdf_1": caruncle},
        "iris": {"type": "principled", "base_color": bitmap_texture(mi, _iris_bank(look.iris_colour, v)),
                 "roughness": 0.6, "specular": 0.3},
        "pupil": {"type": "diffuse", "reflectance": {"type": "rgb", "value": [PUPIL_ALBEDO] * 3}},
        "cornea": {"type": "roughdielectric", "distribution": "ggx", "alpha": CORNEA_ALPHA, "int_ior": CORNEA_IOR,
                   "ext_ior": 1.0},
        # tear meniscus: clear tear fluid (refractive index 1.336, as water) along the
        # posterior lid margins, a thin rough dielectric like the cornea so the lights'
        # reflections in it (the bright wet line) come from light sampling
        "tear": {"type": "roughdielectric", "distribution": "ggx", "alpha": TEAR_ALPHA, "int_ior": TEAR_IOR,
                 "ext_ior": 1.0},
    }


def vertex_normals(vertices, faces):
    """Angle-weighted vertex normals of a triangle mesh (Thuermer and Wuethrich 1998, the
    weighting Mitsuba's ``recompute_vertex_normals`` uses), summed in a fixed order so that
    every build of a scene is bit-identical: Mitsuba's own parallel sum differs in the last
    bit from run to run, which made two builds of one scene render different noise.

    vertices : (n, 3) float; faces : (m, 3) int
    Returns (n, 3) float32, unit length (a vertex on no face gets +z)
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    p = v[f]  # (m, 3 corners, 3)
    face_n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    face_n /= np.maximum(np.linalg.norm(face_n, axis=1, keepdims=True), 1e-30)
    normals = np.zeros_like(v)
    for corner in range(3):
        e1 = p[:, (corner + 1) % 3] - p[:, corner]
        e2 = p[:, (corner + 2) % 3] - p[:, corner]
        cos = np.einsum("ij,ij->i", e1, e2) / np.maximum(np.linalg.norm(e1, axis=1) * np.linalg.norm(e2, axis=1),
                                                        1e-30)
        np.add.at(normals, f[:, corner], face_n * np.arccos(np.clip(cos, -1.0, 1.0))[:, None])
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    normals = np.where(length > 1e-30, normals / np.maximum(length, 1e-30), [0.0, 0.0, 1.0])
    return normals.astype(np.float32)


# Lid margin: the skin's tone pulled a third of the way towards the pink of the moist mucosa at the
# posterior edge (MARGIN_MUCOSA, linear RGB), a little glossier than the skin (set by hand
# against photographs of lid margins: redder and shinier than the lid skin, no measured source;
# a mix of 0.35 read as a saturated pink outline round the eye in 640x480 samples, 0.2 as a
# margin a little redder than its skin)
MARGIN_MUCOSA, MARGIN_MIX = (0.50, 0.19, 0.17), 0.2
MARGIN_SKIN_TINT = (1.03, 0.9, 0.9)  # the skin's own tone, a little redder, under the mucosa
MARGIN_ROUGHNESS, MARGIN_CLEARCOAT = 0.35, 0.5


def lid_margin_blend(skin, look):
    """The skin BSDF dict blended into the lid margins' redder, moister look by the skin
    mesh's per-vertex ``margin`` weight (1 on the margin strip, 0 a few tenths of a mm
    in front of it)."""
    tone = np.asarray(look.skin_tone, dtype=np.float64)
    colour = (1 - MARGIN_MIX) * tone * np.asarray(MARGIN_SKIN_TINT) + MARGIN_MIX * np.asarray(MARGIN_MUCOSA)
    margin = {"type": "principled", "base_color": {"type": "rgb", "value": np.clip(colour, 0, 1).tolist()},
              "roughness": MARGIN_ROUGHNESS, "specular": 0.5, "clearcoat": MARGIN_CLEARCOAT, "clearcoat_gloss": 0.8}
    return {"type": "blendbsdf", "weight": {"type": "mesh_attribute", "name": "vertex_margin"},
            "bsdf_0": skin, "bsdf_1": margin}


def mesh_shape(mi, mesh, bsdf, *, faces=None, normals=None, name=None):
    """A mitsuba Mesh from a lashgen Mesh (angle-weighted vertex normals; uv if present).
    ``faces`` (bool mask or indices) keeps only those faces, with only the vertices they use;
    ``normals`` (n, 3) are the whole mesh's vertex normals (so that the pieces of one mesh
    shade without a seam where they meet)."""
    vertices, tris, uv = mesh.vertices, mesh.faces, mesh.uv
    attributes = dict(getattr(mesh, "attributes", {}))
    normals = vertex_normals(vertices, tris) if normals is None else np.asarray(normals, dtype=np.float32)
    if faces is not None:
        tris = tris[faces]
        used, tris = np.unique(tris, return_inverse=True)
        tris = tris.reshape(-1, 3)
        vertices, normals = vertices[used], normals[used]
        uv = None if uv is None else uv[used]
        attributes = {k: np.asarray(a)[used] for k, a in attributes.items()}
    props = mi.Properties()
    props["bsdf"] = mi.load_dict(bsdf) if isinstance(bsdf, dict) else bsdf
    has_uv = uv is not None
    m = mi.Mesh(name or mesh.name, len(vertices), len(tris), props=props, has_vertex_normals=True,
                has_vertex_texcoords=has_uv)
    params = mi.traverse(m)
    params["vertex_positions"] = np.ravel(vertices.astype(np.float32))
    params["faces"] = np.ravel(tris.astype(np.uint32))
    if has_uv:
        params["vertex_texcoords"] = np.ravel(uv.astype(np.float32))
    params["vertex_normals"] = np.ravel(normals)
    for name, values in attributes.items():
        m.add_attribute(f"vertex_{name}", 1, np.ravel(np.asarray(values, dtype=np.float32)))
    params.update()
    return m


def _blend_pieces(mi, mesh, key, attribute, plain, blend_of):
    """Shapes of a mesh whose material blends ``plain`` (a loaded BSDF) into another by the
    per-vertex weight ``mesh.attributes[attribute]``: a blend evaluates both of its BSDFs
    wherever it is hit, so only the faces with a vertex of weight > 0 get it (shape
    ``<key>_<attribute>``); the others get ``plain`` alone, which is what the blend gives
    there. The pieces share the whole mesh's vertex normals, so they shade without a seam
    where they meet."""
    touched = (np.asarray(mesh.attributes[attribute], dtype=np.float64)[mesh.faces] > 0).any(axis=1)
    if not touched.any():
        return {key: mesh_shape(mi, mesh, plain)}
    if touched.all():
        return {key: mesh_shape(mi, mesh, blend_of(plain))}
    normals = vertex_normals(mesh.vertices, mesh.faces)
    return {key: mesh_shape(mi, mesh, plain, faces=~touched, normals=normals),
            f"{key}_{attribute}": mesh_shape(mi, mesh, blend_of(plain), faces=touched, normals=normals,
                                             name=f"{mesh.name}_{attribute}")}


def load_eye_shapes(mi, eye, look):
    """The eye region's meshes as loaded Mitsuba shapes with their materials, keyed by the
    scene ids ``build_scene`` gives them (``eye_<mesh name>``; the skin's lid margins and the
    conjunctiva's caruncle, which blend two BSDFs, are their own pieces: _blend_pieces)."""
    mats = material_dicts(mi, look, eye=eye)
    loaded = {}  # one instance of each plain BSDF (its textures once) for every mesh using it

    def plain(material):
        if material not in loaded:
            loaded[material] = mi.load_dict(mats[material])
        return loaded[material]

    shapes = {}
    for name, mesh in eye.meshes.items():
        if mesh.material not in mats:
            raise LashgenError(f"eye mesh {name!r}: unknown material {mesh.material!r}")
        attributes = getattr(mesh, "attributes", {})
        key = f"eye_{name}"
        if mesh.material == "skin" and "margin" in attributes:
            shapes.update(_blend_pieces(mi, mesh, key, "margin", plain("skin"),
                                        lambda skin: lid_margin_blend(skin, look)))
        elif mesh.material == "conjunctiva" and "caruncle" in attributes:
            shapes.update(_blend_pieces(mi, mesh, key, "caruncle", plain("sclera"),
                                        lambda sclera: dict(mats["conjunctiva"], bsdf_0=sclera)))
        else:
            shapes[key] = mesh_shape(mi, mesh, plain(mesh.material))
    return shapes


def lash_segment_colours(lashes, look, samples=LASH_SAMPLES):
    """Per-segment lash colour rows for the curve bitmap: (n * (samples - 1), 3).
    Hair model: absorption sigma_a from melanin; diffuse model: albedo."""
    if look.lash_model == "hair":
        mel = lashes.melanins(samples)
        per_point = melanin_sigma_a(mel[..., 0], mel[..., 1])
    else:
        per_point = lashes.albedos(samples)
    per_segment = 0.5 * (per_point[:, 1:] + per_point[:, :-1])
    return per_segment.reshape(-1, 3)


def lash_bsdf(mi, look, rows):
    """BSDF dict of the lash curve shape; ``rows`` (S, 3) per-segment colours."""
    tex = bitmap_texture(mi, np.repeat(rows[:, None, :], 2, axis=1), raw=True, nearest=True, wrap="clamp")
    if look.lash_model == "hair":
        return {"type": "hair", "sigma_a": tex, "longitudinal_roughness": look.lash_longitudinal_roughness,
                "azimuthal_roughness": look.lash_azimuthal_roughness, "scale_tilt": HAIR_SCALE_TILT_DEG}
    return {"type": "diffuse", "reflectance": tex}


def lash_texture_key(look):
    """mi.traverse key of the lash colour texture's data (sigma_a or reflectance)."""
    return f"{LASH_SHAPE_ID}.bsdf.{'sigma_a' if look.lash_model == 'hair' else 'reflectance'}.data"


def padded_segments(segments):
    """The segment count a curve shape of ``segments`` segments is padded to: the
    CURVE_SEGMENT_BUCKET or the next power of two above it."""
    return max(CURVE_SEGMENT_BUCKET, 1 << (max(int(segments), 1) - 1).bit_length())


def padding_sentinel(centre, real_segments, min_points):
    """The sentinel curve (``sentinel_curve``) of a curve shape with ``real_segments``
    segments before it: at least ``min_points`` control points, and as many more as bring the
    shape to ``padded_segments``."""
    total = padded_segments(real_segments + min_points - 3)
    return sentinel_curve(centre, total - real_segments + 3)


def sentinel_curve(centre, points):
    """(points, 4) control points of a tiny curve at ``centre`` (mm), a point no ray reaches
    (see write_lash_curves)."""
    c = np.asarray(centre, dtype=np.float64).reshape(3)
    xyz = c + np.arange(points)[:, None] * np.array([0.0, 0.0, SENTINEL_STEP_MM])
    return np.concatenate([xyz, np.full((points, 1), MIN_CURVE_RADIUS_MM)], axis=1)


def lash_curves(lashes, look, samples=LASH_SAMPLES):
    """LashCurves of a LashSet: control points through ``samples`` centre-line points and
    the per-segment colours of ``look.lash_model``."""
    pts, _ = lashes.curves(samples)
    return LashCurves(control_points(pts, lashes.radii(samples)), lash_segment_colours(lashes, look, samples),
                      np.asarray(lashes.eyelid).copy())


def write_lash_curves(curves, path, *, sentinel=None):
    """Write all lashes (LashCurves) as one curve file, a sentinel curve appended
    (``sentinel_curve``; none if None) so that no lash ends the shape (see mitsuba-notes.md:
    hits at the very end of a shape's last segment read out of bounds). Returns the number
    of real segments."""
    text = curve_file_text(np.asarray(curves.control_points, dtype=np.float64))
    if sentinel is not None:  # its own curve: it may have more points than a lash
        text += curve_file_text(np.asarray(sentinel, dtype=np.float64)[None])
    with open(path, "w") as f:
        f.write(text)
    return len(curves) * (curves.control_points.shape[1] - 3)


# Colour temperature -> RGB: CIE daylight (D series) is defined from 4000 to 25000 K; below
# 4000 K Kang et al. 2002's Planckian-locus fit (valid 1667-25000 K) is used, clamped at
# 1500 K (candle light, the warmest light a rig would hold). Luminance weights: Rec. 709 /
# sRGB's Y row, so every light colour has luminance 1 and radiance alone sets its power.
CCT_RANGE_K = (1500, 25000)
CIE_D_MIN_K = 4000
REC709_LUMINANCE = (0.2126, 0.7152, 0.0722)


def _colour(temperature):
    """Linear sRGB of a black body / daylight at a colour temperature (K), luminance 1."""
    return np.asarray(_colour_cached(int(round(float(temperature)))))


@lru_cache(maxsize=64)
def _colour_cached(t):
    import colour

    t = min(max(t, CCT_RANGE_K[0]), CCT_RANGE_K[1])
    xy = colour.temperature.CCT_to_xy_CIE_D(t) if t >= CIE_D_MIN_K else colour.temperature.CCT_to_xy_Kang2002(t)
    xyz = colour.xy_to_XYZ(xy)
    rgb = colour.XYZ_to_RGB(xyz, colour.RGB_COLOURSPACES["sRGB"], apply_cctf_encoding=False)
    rgb = np.clip(rgb, 0, None)
    return tuple(float(x) for x in rgb / float(np.dot(REC709_LUMINANCE, rgb)))


LIGHT_SAMPLING = ("uniform", "power")


def light_power(light, target):
    """A light's share of the illumination at ``target``: radiance times the solid angle it
    subtends there (a rectangle aimed at the target: area / distance^2, at most 2 pi; the
    environment: its mean radiance times pi, its cosine-weighted hemisphere)."""
    if light["type"] in ("rectangle", "ring"):
        if light["type"] == "rectangle":
            area = float(np.prod([float(x) for x in light["size"]]))
        else:  # an annulus of this mean radius and width
            area = 2.0 * np.pi * float(light["radius"]) * float(light["width"])
        d2 = float(np.sum((np.asarray(light.get("target", target), float) - np.asarray(light["position"], float)) ** 2))
        return float(light["radiance"]) * min(area / max(d2, 1e-12), 2.0 * np.pi)
    if light["type"] == "procedural_environment":
        from lashgen.render.lights import environment_mean

        return float(light.get("strength", 1.0)) * environment_mean(light) * np.pi
    return 0.5 * (float(light["top"]) + float(light["bottom"])) * np.pi


def light_dicts(mi, rig_lights, target, *, scale=1.0, sampling="uniform"):
    """Mitsuba emitters (and emitter shapes) of rig lights. ``sampling`` picks how the path
    tracer chooses the light of each emitter sample: uniform (Mitsuba's default, each light
    equally often) or power (in proportion to ``light_power``)."""
    if sampling not in LIGHT_SAMPLING:
        raise LashgenError(f"light sampling {sampling!r}: not one of {', '.join(LIGHT_SAMPLING)}")
    powers = [light_power(x, target) for x in rig_lights]
    mean = max(sum(powers) / max(len(powers), 1), 1e-12)
    out = {}
    for i, light in enumerate(rig_lights):
        weight = {"sampling_weight": max(powers[i] / mean, 1e-3)} if sampling == "power" else {}
        if light.get("dark"):  # a stand-in that only pads the scene (dark_lights): never sampled
            weight = {"sampling_weight": 0.0}
        name = light.get("name", f"light{i}")
        rgb = _colour(light.get("colour_temperature", 6500))
        if light["type"] == "rectangle":
            pos = np.asarray(light["position"], dtype=float)
            tgt = np.asarray(light.get("target", target), dtype=float)
            w, h = (float(x) for x in light["size"])
            up = [0, 1, 0] if abs(np.dot((tgt - pos) / np.linalg.norm(tgt - pos), [0, 1, 0])) < 0.95 else [0, 0, 1]
            # rectangle spans [-1, 1]^2 in its local xy and emits towards local +z: aim it at the target
            to_world = mi.ScalarTransform4f().look_at(origin=pos.tolist(), target=tgt.tolist(), up=up) \
                @ mi.ScalarTransform4f().scale([w / 2, h / 2, 1])
            out[f"light_{name}"] = {"type": "rectangle", "to_world": to_world,
                                    "emitter": {"type": "area", **weight, "radiance": {
                                        "type": "rgb", "value": (np.asarray(rgb) * float(light["radiance"]) * scale).tolist()}},
                                    "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0, 0, 0]}}}
        elif light["type"] == "ring":
            from lashgen.render.lights import ring_light

            out[f"light_{name}"] = ring_light(mi, light, np.asarray(rgb) * float(light["radiance"]) * scale,
                                              emitter_extra=weight)
        elif light["type"] == "procedural_environment":
            from lashgen.render.lights import procedural_environment

            out[f"env_{name}"] = {**procedural_environment(mi, light, np.asarray(rgb) * scale), **weight}
        else:  # environment: vertical gradient from bottom to top radiance
            hgt, wid = ENV_ROWS, ENV_COLUMNS
            t = np.linspace(1, 0, hgt)[:, None, None]  # row 0 = up
            rad = (float(light["bottom"]) + (float(light["top"]) - float(light["bottom"])) * t) * np.asarray(rgb) * scale
            env = np.broadcast_to(rad, (hgt, wid, 3)).astype(np.float32)
            # Mitsuba envmaps are +y up in their local frame already
            out[f"env_{name}"] = {"type": "envmap", **weight, "bitmap": mi.Bitmap(np.ascontiguousarray(env))}
    return out


# The order in which a scene's lights are handed to Mitsuba: its emitters' ids follow it,
# and Mitsuba compiles the environment's id into the path tracer
LIGHT_ORDER = {"environment": 0, "procedural_environment": 0, "rectangle": 1, "ring": 2}


def dark_lights(rig_lights, at, layout=None):
    """Rig light dicts of the dark lights that bring ``rig_lights`` up to ``layout``
    (EMITTER_LAYOUT: lights of each type): each of radiance 0 and marked ``dark`` (light_dicts
    gives it sampling weight 0, so light sampling never picks it), a DARK_EMITTER_MM speck at
    ``at``, a point inside the opaque eyeball that no ray reaches. The image is unchanged."""
    layout = EMITTER_LAYOUT if layout is None else layout
    at = np.asarray(at, dtype=float)
    out = []
    for kind, wanted in layout.items():
        for i in range(max(wanted - sum(x["type"] == kind for x in rig_lights), 0)):
            light = {"name": f"dark_{kind}{i}", "type": kind, "dark": True, "radiance": 0.0,
                     "position": at.tolist(), "target": (at + [0.0, 0.0, 1.0]).tolist()}
            if kind == "rectangle":
                light["size"] = [DARK_EMITTER_MM, DARK_EMITTER_MM]
            elif kind == "ring":
                light.update(radius=DARK_EMITTER_MM, width=DARK_EMITTER_MM / 2)
            else:
                raise LashgenError(f"dark_lights: no dark stand-in for light type {kind!r}")
            out.append(light)
    return out


def ordered_lights(rig_lights):
    """The lights in LIGHT_ORDER (stable within a type)."""
    return sorted(rig_lights, key=lambda x: LIGHT_ORDER.get(x["type"], len(LIGHT_ORDER)))


def sensor_dict(mi, camera, *, spp, sampler="independent", seed=0):
    d = {"type": "thinlens" if camera.aperture_radius > 0 else "perspective", "fov": float(camera.fov),
         "fov_axis": "x", "to_world": mi.ScalarTransform4f(camera.to_world.tolist()),
         "near_clip": NEAR_CLIP_MM, "far_clip": FAR_CLIP_MM,
         "film": {"type": "hdrfilm", "width": int(camera.width), "height": int(camera.height),
                  "rfilter": {"type": "box"}, "pixel_format": "rgb"},
         "sampler": {"type": sampler, "sample_count": int(spp), "seed": int(seed)}}
    if camera.aperture_radius > 0:
        d["aperture_radius"] = float(camera.aperture_radius)
        d["focus_distance"] = float(camera.focus_distance)
    return d


def build_scene(mi, eye, lashes, cameras, lights, look, *, spp=64, max_depth=8, light_scale=1.0,
                include_eye=True, include_lashes=True, hide_emitters=False, target=None, workdir=None,
                stand_in_eye=None, sentinel_at=None, sampler="independent", rr_depth=5, eye_shapes=None,
                skin_hairs=None, light_sampling="uniform"):
    """Build the Mitsuba scene. Returns (scene, SceneInfo).

    eye : EyeRegion, rendered with its textured materials (may be None with stand_in_eye or
        include_eye=False)
    lashes : LashSet, LashCurves (curves and colour rows given directly, as the appearance
        fit does) or None / empty
    cameras : list of Camera, one sensor each, ``spp`` samples per pixel
    lights : list of rig light dicts; ``target`` the point they aim at (DEFAULT_LIGHT_TARGET)
    look : Look; its lash_model picks the lash BSDF (hair: rows are sigma_a; diffuse: albedo)
    stand_in_eye : path of an OBJ drawn as a grey diffuse occluder (STAND_IN_EYE_ALBEDO)
        instead of the eye's textured meshes
    sentinel_at : (3,) mm, where the sentinel curve sits (a point no ray reaches); default
        the eyeball's centre, inside the opaque globe
    sampler, rr_depth : the sensors' sampler (independent, stratified, multijitter, orthogonal,
        ldsampler) and the path depth where Russian roulette starts
    light_sampling : uniform or power (how emitter samples pick a light, see ``light_dicts``)
    workdir : folder for the curve file (kept); default a temporary folder removed once the
        scene is loaded
    eye_shapes : the eye's shapes already loaded by ``load_eye_shapes`` (for a caller that
        renders one eye under many lash sets, like the editor's preview); default: built here
    skin_hairs : eye.brow.Hairs (brows, vellus) drawn as their own curve shape
        (render.skin.SKIN_HAIR_SHAPE_ID), never a lash in the labels; None for none
    """
    target = np.asarray(target if target is not None else DEFAULT_LIGHT_TARGET, dtype=np.float64)
    has_lashes = include_lashes and lashes is not None and len(lashes)
    if has_lashes and sentinel_at is None:
        if eye is None:
            raise LashgenError("build_scene: lashes without an eye region need sentinel_at")
        sentinel_at = eye.eyeball_center
    if workdir is not None:
        os.makedirs(workdir, exist_ok=True)
    with (nullcontext(workdir) if workdir is not None else tempfile.TemporaryDirectory(prefix="lashgen-")) as work:
        scene = {"type": "scene", "integrator": {"type": "path", "max_depth": int(max_depth),
                                                 "rr_depth": int(rr_depth), "hide_emitters": bool(hide_emitters)}}
        for i, cam in enumerate(cameras):
            scene[f"sensor_{i:02d}"] = sensor_dict(mi, cam, spp=spp, sampler=sampler)
        if include_eye and stand_in_eye is None and eye is not None:
            lights = list(lights) + dark_lights(lights, eye.eyeball_center)
        scene.update(light_dicts(mi, ordered_lights(lights), target, scale=light_scale, sampling=light_sampling))
        info = SceneInfo(tmpdir=workdir or "")
        if stand_in_eye is not None:
            scene["eye"] = {"type": "obj", "filename": str(stand_in_eye),
                            "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb",
                                                                        "value": list(STAND_IN_EYE_ALBEDO)}}}
        elif include_eye:
            scene.update(eye_shapes if eye_shapes is not None else load_eye_shapes(mi, eye, look))
            if skin_hairs is not None and len(skin_hairs):
                from lashgen.render.skin import SKIN_HAIR_SHAPE_ID, hair_shape

                scene[SKIN_HAIR_SHAPE_ID] = hair_shape(mi, skin_hairs, os.path.join(work, "skin_hair.txt"),
                                                       eye.eyeball_center, scale_tilt=HAIR_SCALE_TILT_DEG)
        if has_lashes:
            curves = lashes if isinstance(lashes, LashCurves) else lash_curves(lashes, look)
            k = curves.control_points.shape[1]
            info.sentinel = padding_sentinel(sentinel_at, len(curves) * (k - 3), k)
            info.lash_count = len(curves)
            info.segments_per_lash = k - 3
            info.lash_texture_key = lash_texture_key(look)
            if curves.eyelid is not None:
                info.eyelid = np.asarray(curves.eyelid).copy()
            path = os.path.join(work, "lashes.txt")
            write_lash_curves(curves, path, sentinel=info.sentinel)
            scene[LASH_SHAPE_ID] = {"type": "bsplinecurve", "filename": path,
                                    "bsdf": lash_bsdf(mi, look, info.texture_rows(curves.rows))}
        sc = mi.load_dict(scene)  # reads the curve file: the temporary folder may go after this
    make_parameters_opaque(mi, sc)
    if has_lashes:
        info.lash_shape = find_shape(sc, LASH_SHAPE_ID)
    return sc, info


def make_parameters_opaque(mi, scene):
    """Turn the scene's single-valued parameters (the camera's and lights' transforms, the
    lens, the BSDFs' scalars) from constants compiled into the kernel into values it reads
    from memory, so that scenes differing only in them share one compiled kernel (the
    drawn values change from sample to sample; arrays and textures are data already)."""
    import drjit as dr

    params = mi.traverse(scene)
    for key in params.keys():
        value = params[key]
        if value is None or isinstance(value, (bool, int, float, str)) or type(value).__name__.startswith("Scalar"):
            continue
        if dr.is_tensor_v(value) or dr.width(value) != 1:
            continue
        opaque = type(value)(value)
        dr.make_opaque(opaque)
        params[key] = opaque
    params.update()


def find_shape(scene, shape_id):
    """The shape of a loaded scene with this id; LashgenError if there is none."""
    for shape in scene.shapes():
        if shape.id() == shape_id:
            return shape
    raise LashgenError(f"scene: no shape with id {shape_id!r} (ids: {', '.join(s.id() for s in scene.shapes())})")
