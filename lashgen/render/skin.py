"""The skin's Mitsuba material and the hair on it (brows, vellus): the pieces of
render.scene that know about skin.

The skin BSDF is a principledthin BSDF whose ``flatness`` (Look.skin_translucency) gives the
diffuse lobe a subsurface-like falloff (or a principled BSDF when it is 0), with skin's oily
sheen (a dielectric specular lobe of ~3 % at normal incidence, refractive index ~1.4) on top
of its diffuse albedo, under two bump maps:
- a coarse one in the skin's planar uv (render.scene.SKIN_TEXTURE_SIZE texels over
  eye.region.SKIN_UV_SPAN mm): the bank's relief plus the individual's wrinkles, placed
  from the eye's own landmarks (textures.skin_regions);
- a fine one (textures.skin_detail: microrelief furrows and pores at 12.5 um per texel)
  repeated over the skin, since no single map could cover the region at the ~20 um a native
  capture resolves (80 mm at 12.5 um would be 6400^2 texels per map).
The albedo is the bank's (tone variation, freckles) times the regional tints (lid margins,
upper-lid fold, under-eye), computed per eye region and cached.
"""

from functools import lru_cache
import hashlib
import json

import numpy as np

from lashgen.eye.region import SKIN_UV_SPAN
from lashgen.eye.skinmap import skin_features
from lashgen.model.prior import melanin_sigma_a
from lashgen.render import textures
from lashgen.render.curves import control_points, curve_file_text
from lashgen.seeds import stream

SKIN_HAIR_SHAPE_ID = "skin_hair"  # the brow and vellus curves: not lashes, never labelled
DETAIL_SIZE = 1024  # texels per side of the tiling fine-relief map
DETAIL_SPAN_MM = 12.8  # mm it covers before it repeats (12.5 um per texel)
DETAIL_SEED = 0  # the fine relief is the same in every run (one map, shared by all variants)
# Skin's specular: the principled BSDF's 'specular' is 0.08 * specular = F0, skin's F0 at its
# refractive index ~1.4 is ((1.4 - 1) / (1.4 + 1))^2 = 0.028, specular 0.35; the sheen of an
# oily film raises it (specular 0.3-0.5 is drawn in synth)
REGION_CACHE = 8  # eye regions whose regional maps are kept per process


@lru_cache(maxsize=1)
def detail_map():
    """The tiling fine-relief height map (DETAIL_SIZE^2, mm)."""
    return textures.skin_detail(stream(DETAIL_SEED, "render.skin_detail", 0), size=DETAIL_SIZE,
                                span=DETAIL_SPAN_MM)


def _features_key(features):
    h = hashlib.sha1()
    for a in (features.upper_margin, features.lower_margin, features.crease):
        h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
    return h.hexdigest()


_REGIONS = {}


def regional_maps(features, size, *, redness, darkening, wrinkles, variant, makeup=None):
    """textures.skin_regions of an eye region's features, cached per process (the capture
    renders every view of one eye; synth builds one scene per sample)."""
    key = (_features_key(features), size, round(redness, 4), round(darkening, 4), round(wrinkles, 4), variant,
           json.dumps(makeup, sort_keys=True) if makeup else None)
    if key not in _REGIONS:
        if len(_REGIONS) >= REGION_CACHE:
            _REGIONS.pop(next(iter(_REGIONS)))
        rng = stream(DETAIL_SEED, "render.skin_regions", variant)
        _REGIONS[key] = textures.skin_regions(features, size=size, redness=redness, darkening=darkening,
                                              wrinkles=wrinkles, rng=rng, makeup=makeup)
    return _REGIONS[key]


def skin_bsdf(mi, look, bank, *, eye=None, bump_scale, min_roughness, sheen):
    """BSDF dict of the skin. ``bank`` (albedo modulation, roughness, height) of the look's
    texture variant; ``eye`` (a procedural EyeRegion) adds the regional tints and wrinkles
    (without it the skin has the bank's maps only, as before)."""
    from lashgen.render.scene import bitmap_texture

    mod, rough, height = bank
    tone = np.asarray(look.skin_tone, dtype=np.float32)
    albedo = mod * tone
    height = height * np.float32(bump_scale)  # mm
    rough = rough * np.float32(look.skin_roughness)
    features = skin_features(eye) if eye is not None else None
    if features is not None:
        factor, h, r = regional_maps(features, len(mod), redness=look.skin_margin_redness,
                                     darkening=look.skin_darkening, wrinkles=look.skin_wrinkles,
                                     variant=int(look.texture_variant), makeup=look.makeup)
        albedo = albedo * factor
        height = height + h
        rough = rough * r
    base = bitmap_texture(mi, np.clip(albedo, 0, 1))
    roughness = bitmap_texture(mi, np.clip(rough, min_roughness, 1.0), raw=True)
    if look.skin_translucency > 0:
        # the subsurface look (docs/performance.md, "Skin subsurface"): principledthin's
        # flatness blends its diffuse lobe towards a Hanrahan-Krueger subsurface lobe
        bsdf = {"type": "principledthin", "base_color": base, "roughness": roughness,
                "eta": specular_to_eta(look.skin_specular), "flatness": float(look.skin_translucency),
                "sheen": float(sheen)}
    else:
        bsdf = {"type": "principled", "base_color": base, "roughness": roughness,
                "specular": float(look.skin_specular), "sheen": float(sheen)}
    if look.skin_detail > 0:
        # the drawn strength scales the map itself: a bump map's own 'scale' would be compiled
        # into the kernel as a constant, different in every sample (make_parameters_opaque)
        fine = bitmap_texture(mi, detail_map() * np.float32(look.skin_detail), raw=True)
        fine["to_uv"] = mi.ScalarTransform4f().scale([SKIN_UV_SPAN / DETAIL_SPAN_MM] * 2 + [1.0])
        bsdf = {"type": "bumpmap", "arbitrary": fine, "scale": 1.0, "bsdf": bsdf}
    return {"type": "bumpmap", "arbitrary": bitmap_texture(mi, height, raw=True), "scale": 1.0, "bsdf": bsdf}


def specular_to_eta(specular):
    """Refractive index whose normal-incidence reflectance is the principled BSDF's
    0.08 * specular (0.35 -> 1.40)."""
    f0 = np.sqrt(0.08 * float(specular))
    return float((1 + f0) / (1 - f0))


def hair_rows(hairs):
    """Per-segment absorption rows (S, 3) of Hairs, in curve-file order."""
    rows = []
    for kind in hairs.kinds.values():
        seg = kind["points"].shape[1] - 1
        sig = melanin_sigma_a(kind["melanin"][:, 0], kind["melanin"][:, 1])
        rows.append(np.repeat(sig, seg, axis=0))
    return np.concatenate(rows) if rows else np.zeros((0, 3))


def write_hair_curves(hairs, path, sentinel):
    """All skin hairs as one curve file, a sentinel curve (k, 4) last (see
    scene.write_lash_curves). Returns the number of segments written, sentinel included."""
    parts = [control_points(k["points"], k["radii"]) for k in hairs.kinds.values() if len(k["points"])]
    text = "".join(curve_file_text(c) for c in parts) + curve_file_text(np.asarray(sentinel)[None])
    with open(path, "w") as f:
        f.write(text)
    return sum(c.shape[0] * (c.shape[1] - 3) for c in parts) + len(sentinel) - 3


def hair_shape(mi, hairs, path, sentinel_at, *, scale_tilt):
    """Scene dict entry of the skin hairs: a bsplinecurve with Mitsuba's hair BSDF, each
    segment's absorption from its hair's melanin; the sentinel curve at ``sentinel_at`` (a
    point no ray reaches) pads the shape (scene.padding_sentinel)."""
    from lashgen.render.scene import bitmap_texture, padding_sentinel

    rows = hair_rows(hairs)  # one per segment of the real hairs
    sentinel = padding_sentinel(sentinel_at, len(rows), 5)
    write_hair_curves(hairs, path, sentinel)
    rows = np.concatenate([rows, np.repeat(rows[-1:], len(sentinel) - 3, axis=0)])
    tex = bitmap_texture(mi, np.repeat(rows[:, None, :], 2, axis=1), raw=True, nearest=True, wrap="clamp")
    return {"type": "bsplinecurve", "filename": path,
            "bsdf": {"type": "hair", "sigma_a": tex, "longitudinal_roughness": 0.3, "azimuthal_roughness": 0.4,
                     "scale_tilt": scale_tilt}}
