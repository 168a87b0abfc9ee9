"""Mitsuba scenes of an eye region with lashes.

``build_scene`` turns an EyeRegion, a LashSet, cameras, a light rig and a ``Look`` into a
Mitsuba scene: eye meshes with skin, sclera, conjunctiva, iris and a refractive cornea,
lashes as one ``bsplinecurve`` shape (radius per control point; per-segment colour through
a bitmap indexed by the curve's global uv.y), rectangle area lights and an environment,
and one thin-lens sensor per camera.
"""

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

LASH_SAMPLES = 16  # centre-line points per lash -> 15 curve segments
TEXTURE_BANK = 6  # procedural skin / sclera / iris textures per kind, reused across samples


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
    lash_model: str = "hair"
    lash_longitudinal_roughness: float = 0.25
    lash_azimuthal_roughness: float = 0.3

    def __post_init__(self):
        if self.lash_model not in LASH_MODELS:
            raise LashgenError(f"lash_model: {self.lash_model!r} is not one of {', '.join(LASH_MODELS)}")
        if self.iris_colour not in textures.IRIS_COLOURS:
            raise LashgenError(f"iris_colour: {self.iris_colour!r} is not one of "
                               f"{', '.join(textures.IRIS_COLOURS)}")


@dataclass
class SceneInfo:
    """What the label pass needs to know about a built scene."""

    lash_shape: object = None  # the mitsuba curve shape holding all lashes (or None)
    lash_count: int = 0
    segments_per_lash: int = LASH_SAMPLES - 1
    eyelid: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int8))
    occluders: list = field(default_factory=list)
    tmpdir: str = ""
    sentinel: np.ndarray | None = None  # (k, 4) control points of the sentinel curve, if any


# -- procedural texture banks (deterministic, cached per process) -------------------------

@lru_cache(maxsize=TEXTURE_BANK)
def _skin_bank(variant):
    rng = np.random.default_rng([7001, variant])
    mod, rough, height = textures.skin_textures(rng, np.ones(3, np.float32), size=1024)
    return mod, rough, height


@lru_cache(maxsize=TEXTURE_BANK)
def _sclera_bank(variant):
    return textures.sclera_texture(np.random.default_rng([7002, variant]), redness=0.3)


@lru_cache(maxsize=4 * TEXTURE_BANK)
def _iris_bank(colour, variant):
    return textures.iris_texture(np.random.default_rng([7003, variant]), colour)


@lru_cache(maxsize=TEXTURE_BANK)
def _conjunctiva_bank(variant):
    return textures.conjunctiva_texture(np.random.default_rng([7004, variant]))


def bitmap_texture(mi, array, *, raw=False, nearest=False, wrap="repeat"):
    d = {"type": "bitmap", "bitmap": mi.Bitmap(np.ascontiguousarray(array, dtype=np.float32)),
         "wrap_mode": wrap}
    if raw:
        d["raw"] = True
    if nearest:
        d["filter_type"] = "nearest"
    return d


def material_dicts(mi, look):
    """Mitsuba BSDF dicts for each eye-region material name."""
    v = int(look.texture_variant) % TEXTURE_BANK
    mod, rough, height = _skin_bank(v)
    tone = np.asarray(look.skin_tone, dtype=np.float32)
    skin = {"type": "principled", "base_color": bitmap_texture(mi, np.clip(mod * tone, 0, 1)),
            "roughness": bitmap_texture(mi, np.clip(rough * look.skin_roughness, 0.05, 1.0), raw=True),
            "specular": 0.35, "sheen": 0.2}
    skin = {"type": "bumpmap", "arbitrary": bitmap_texture(mi, height, raw=True), "scale": 0.015, "bsdf": skin}
    sclera = _sclera_bank(v).copy()
    if look.sclera_redness != 0.3:  # re-tint the veins: pull red towards white or deeper red
        sclera[..., 1:] *= (1.0 - 0.15 * (look.sclera_redness - 0.3))
    return {
        "skin": skin,
        "sclera": {"type": "principled", "base_color": bitmap_texture(mi, np.clip(sclera, 0, 1)), "roughness": 0.25,
                   "specular": 0.5, "clearcoat": 1.0, "clearcoat_gloss": 0.95},
        "conjunctiva": {"type": "principled", "base_color": bitmap_texture(mi, _conjunctiva_bank(v)), "roughness": 0.3,
                        "clearcoat": 1.0, "clearcoat_gloss": 0.9},
        "iris": {"type": "principled", "base_color": bitmap_texture(mi, _iris_bank(look.iris_colour, v)),
                 "roughness": 0.6, "specular": 0.3},
        "pupil": {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.004, 0.004, 0.004]}},
        # a slightly rough dielectric: light sources reflected in the cornea (catchlights)
        # then come from light sampling, not from rare specular bounces, so they render
        # without speckle; alpha 0.02 blurs the iris by well under a pixel
        "cornea": {"type": "roughdielectric", "distribution": "ggx", "alpha": 0.02, "int_ior": 1.376,
                   "ext_ior": 1.0},
        # tear meniscus: a wet, glossy film over pink tissue
        "tear": {"type": "principled", "base_color": {"type": "rgb", "value": [0.55, 0.30, 0.27]},
                 "roughness": 0.04, "specular": 0.6, "clearcoat": 1.0, "clearcoat_gloss": 1.0},
    }


def mesh_shape(mi, mesh, bsdf):
    """A mitsuba Mesh from a lashgen Mesh (vertex normals recomputed; uv if present)."""
    props = mi.Properties()
    props["bsdf"] = mi.load_dict(bsdf) if isinstance(bsdf, dict) else bsdf
    has_uv = mesh.uv is not None
    m = mi.Mesh(mesh.name, len(mesh.vertices), len(mesh.faces), props=props, has_vertex_normals=True,
                has_vertex_texcoords=has_uv)
    params = mi.traverse(m)
    params["vertex_positions"] = np.ravel(mesh.vertices.astype(np.float32))
    params["faces"] = np.ravel(mesh.faces.astype(np.uint32))
    if has_uv:
        params["vertex_texcoords"] = np.ravel(mesh.uv.astype(np.float32))
    params.update()
    m.recompute_vertex_normals()
    return m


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
                "azimuthal_roughness": look.lash_azimuthal_roughness, "scale_tilt": 2.0}
    return {"type": "diffuse", "reflectance": tex}


def write_lash_curves(lashes, path, *, samples=LASH_SAMPLES, sentinel=None):
    """Write all lashes as one curve file; append a tiny sentinel curve at ``sentinel``
    (a point no ray can reach) so that no lash ends the shape (see mitsuba-notes.md: hits
    at the very end of a shape's last segment read out of bounds). Returns the number of
    real segments."""
    pts, _ = lashes.curves(samples)
    ctrl = control_points(pts, lashes.radii(samples))
    if sentinel is not None:
        c = np.asarray(sentinel, dtype=np.float64)
        dummy = np.stack([c + [0, 0, 0.001 * i] for i in range(samples + 2)])
        ctrl = np.concatenate([ctrl, np.concatenate([dummy, np.full((samples + 2, 1), 1e-4)], axis=1)[None]])
    with open(path, "w") as f:
        f.write(curve_file_text(ctrl))
    return len(lashes) * (samples - 1)


def _colour(temperature):
    """Linear sRGB of a black body / daylight at a colour temperature (K), luminance 1."""
    return np.asarray(_colour_cached(int(round(float(temperature)))))


@lru_cache(maxsize=64)
def _colour_cached(t):
    import colour

    t = min(max(t, 1500), 25000)
    xy = colour.temperature.CCT_to_xy_CIE_D(t) if t >= 4000 else colour.temperature.CCT_to_xy_Kang2002(t)
    xyz = colour.xy_to_XYZ(xy)
    rgb = colour.XYZ_to_RGB(xyz, colour.RGB_COLOURSPACES["sRGB"], apply_cctf_encoding=False)
    rgb = np.clip(rgb, 0, None)
    return tuple(float(x) for x in rgb / (0.2126 * rgb[0] + 0.7152 * rgb[1] + 0.0722 * rgb[2]))


def light_dicts(mi, rig_lights, target, *, scale=1.0):
    """Mitsuba emitters (and emitter shapes) of rig lights."""
    out = {}
    for i, light in enumerate(rig_lights):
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
                                    "emitter": {"type": "area", "radiance": {
                                        "type": "rgb", "value": (np.asarray(rgb) * float(light["radiance"]) * scale).tolist()}},
                                    "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0, 0, 0]}}}
        else:  # environment: vertical gradient from bottom to top radiance
            hgt, wid = 32, 64
            t = np.linspace(1, 0, hgt)[:, None, None]  # row 0 = up
            rad = (float(light["bottom"]) + (float(light["top"]) - float(light["bottom"])) * t) * np.asarray(rgb) * scale
            env = np.broadcast_to(rad, (hgt, wid, 3)).astype(np.float32)
            # Mitsuba envmaps are +y up in their local frame already
            out[f"env_{name}"] = {"type": "envmap", "bitmap": mi.Bitmap(np.ascontiguousarray(env))}
    return out


def sensor_dict(mi, camera, *, spp, sampler="independent", seed=0):
    d = {"type": "thinlens" if camera.aperture_radius > 0 else "perspective", "fov": float(camera.fov),
         "fov_axis": "x", "to_world": mi.ScalarTransform4f(camera.to_world.tolist()),
         "near_clip": 1.0, "far_clip": 10000.0,
         "film": {"type": "hdrfilm", "width": int(camera.width), "height": int(camera.height),
                  "rfilter": {"type": "box"}, "pixel_format": "rgb"},
         "sampler": {"type": sampler, "sample_count": int(spp), "seed": int(seed)}}
    if camera.aperture_radius > 0:
        d["aperture_radius"] = float(camera.aperture_radius)
        d["focus_distance"] = float(camera.focus_distance)
    return d


def build_scene(mi, eye, lashes, cameras, lights, look, *, spp=64, max_depth=8, light_scale=1.0,
                include_eye=True, include_lashes=True, hide_emitters=False, target=None, workdir=None,
                sampler="independent", rr_depth=5):
    """Build the Mitsuba scene. Returns (scene, SceneInfo).

    lashes may be None or empty; cameras a list of Camera (one sensor each); lights a list
    of rig light dicts.
    """
    workdir = workdir or tempfile.mkdtemp(prefix="lashgen-")
    os.makedirs(workdir, exist_ok=True)
    target = np.asarray(target if target is not None else [0, 1.5, 11.0])
    scene = {"type": "scene", "integrator": {"type": "path", "max_depth": int(max_depth), "rr_depth": int(rr_depth),
                                             "hide_emitters": bool(hide_emitters)}}
    for i, cam in enumerate(cameras):
        scene[f"sensor_{i:02d}"] = sensor_dict(mi, cam, spp=spp, sampler=sampler)
    scene.update(light_dicts(mi, lights, target, scale=light_scale))
    info = SceneInfo(tmpdir=workdir)
    if include_eye:
        mats = material_dicts(mi, look)
        for name, mesh in eye.meshes.items():
            bsdf = mats.get(mesh.material)
            if bsdf is None:
                raise LashgenError(f"eye mesh {name!r}: unknown material {mesh.material!r}")
            scene[f"eye_{name}"] = mesh_shape(mi, mesh, bsdf)
    if include_lashes and lashes is not None and len(lashes):
        path = os.path.join(workdir, "lashes.txt")
        write_lash_curves(lashes, path, sentinel=eye.eyeball_center)
        rows = lash_segment_colours(lashes, look)
        rows = np.concatenate([rows, np.repeat(rows[-1:], LASH_SAMPLES - 1, axis=0)])  # sentinel rows
        scene["lashes"] = {"type": "bsplinecurve", "filename": path, "bsdf": lash_bsdf(mi, look, rows)}
        info.lash_count = len(lashes)
        info.eyelid = np.asarray(lashes.eyelid).copy()
    sc = mi.load_dict(scene)
    for shape in sc.shapes():
        if not shape.is_mesh() and shape.id() == "lashes":
            info.lash_shape = shape
    if info.lash_count and info.lash_shape is None:
        for shape in sc.shapes():
            if not shape.is_mesh() and "curve" in type(shape).__name__.lower():
                info.lash_shape = shape
    return sc, info
