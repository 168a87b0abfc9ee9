"""Settings of ``lashgen synth``: every randomisation range, with defaults, validated once.

A config file (JSON) holds any subset of these sections and keys; ranges are
``[low, high]``. Unknown keys, wrong types and values outside the allowed bounds are
errors naming the file, the key and the allowed range.

Where the eye-aperture defaults come from (aperture: 1 open in straight gaze, 0.5 half
closed, 0 closed, as ``lashgen.eye.morphology.APERTURES``; the fissure height itself varies
with ``fissure_height``):
- open eyes, aperture 1 (straight gaze): the spread of lid positions in open eyes comes from
  the lid covers, drawn per person uniform over their published ranges (upper lid over the
  top 1-2 mm of the cornea, lower lid at its bottom or up to 1 mm above it:
  ``lashgen/eye/morphology.py`` gives the sources), which with the iris radius (the visible
  cornea 11.75 x 11 mm on average, white-to-white 11.71 +- 0.42 mm drawn uniform over +- 2 sd)
  set the fissure height (8-10 mm, as Dutton's; a config that gives ``fissure_height`` draws
  it from that range instead and the lower lid follows);
- half-closed eyes, normal with mean 0.5 (``APERTURES['half-closed']``) and sd 0.1, so 95 %
  lie in 0.3-0.7, from drowsy to squinting (a choice, no source);
- the shares 0.82 / 0.14 / 0.04 of open / half-closed / closed eyes are a choice that keeps
  most samples useful for lash segmentation while every state is represented.

Lighting kinds (``lighting.kinds``, weights; the photos users segment are taken under all of
them; the shares are a choice):
- rig 0.4: the rig file (studio: key, fill and top softboxes), rotated by yaw / pitch;
- environment 0.25: a procedural interior (render.textures.environment_map): 1-3 windows
  15-35 deg wide near the horizon, 0-4 lamps, walls; its windows are the catchlights;
- window 0.2: one large window (0.6-1.5 m wide, 1-1.6x as tall: a domestic window) 0.8-2.5
  m away, 35-90 deg off the camera axis and -5..30 deg up (side light: a window is rarely
  behind the photographer), 6500-9500 K (daylight from the sky: cooler than D65 in shade and
  overcast), with a dim room (2-8 % of its radiance: indoor fill by the walls);
- ring 0.15: a ring light around the lens, 250-460 mm across (10-18 inch ring lights), its
  LED band 25-45 mm wide, 5000-6500 K (LED ring lights' daylight setting).
Skin and hair (``skin``, ``hair``): the ranges widen the render defaults (render.scene.Look,
eye.brow.BrowSettings, where each number's origin is written) to person-to-person spread:
wrinkles 0-0.8 (from none to deep crow's feet), translucency 0.3-0.7; the hair's ranges are
eye.brow.HAIR_RANGES (written there with their reasons; ``lashgen capture`` draws from them
too): brow densities 1.2-2.0 hairs per mm^2, brow melanin 0.6-1.0 of the lashes', vellus
0.2-0.6 per mm^2.
"""

import copy
import json
import math

from lashgen.errors import LashgenError
from lashgen.eye.brow import HAIR_RANGES
from lashgen.fileio import read_json
from lashgen.model.params import LASH_MODELS
from lashgen.photo import PHOTO_SPEC, SENSOR_STEPS


def _hair(key):
    return list(HAIR_RANGES[key])


SAMPLERS = ("independent", "stratified", "multijitter", "orthogonal", "ldsampler")
LIGHT_KINDS = ("rig", "environment", "window", "ring")
LIGHT_SAMPLING = ("uniform", "power")  # lashgen.render.scene.LIGHT_SAMPLING
DENOISE_MODES = ("off", "color", "guided")  # lashgen.render.denoise.DENOISE_MODES
# The render defaults, multijitter at 16 spp with power light sampling, paths of at most 6
# bounces and no Russian roulette, 25 more samples in the lash pixels (matte > 0.05) and 25
# more in the pixels seen through the cornea or the tear film (lashgen.render.extra_samples),
# were chosen by equal-quality measurement (docs/performance.md, "Equal-quality throughput"
# and its sections, RMSE against 1024-spp references at the defaults' 640x480 over 8
# samples): against the former independent 64 spp with uniform light sampling, depth 8 and
# roulette from depth 5, pooled RMSE 0.97x over the image and 0.96x over the lash pixels.
# Most of the image's noise is in the few pixels seen through the eye's refraction and the
# lash pixels (a lash is about a pixel wide at 640x480), so they get 41 samples and the skin
# 16: path tracing 1.20x as fast as the defaults before, 25 everywhere plus 16 on the lashes
# (pooled RMSE 0.94x / 0.94x the former's, more margin at more cost).
# Roulette adds more noise on the lash pixels (paths through several hairs) than it saves;
# depth 6 loses nothing measurable, depth 5 adds noise. The denoiser (image.denoise) lowers
# the RMSE further at 16 spp but keeps only half of the lashes' fine detail, so it stays off.
SPP_DEFAULT = 16
LASH_SPP_DEFAULT = 25
EYE_SPP_DEFAULT = 25
MAX_DEPTH_DEFAULT = 6
# key -> (default, (min allowed, max allowed), unit / meaning). A list default is a range.
SPEC = {
    "image": {
        "width": (640, (16, 8192), "pixels"),
        "height": (480, (16, 8192), "pixels"),
        "spp": (SPP_DEFAULT, (1, 65536), "samples per pixel of the RGB render"),
        "label_samples": (16, (1, 1024), "rays per pixel of the label pass (matte resolution)"),
        "lash_spp": (LASH_SPP_DEFAULT, (0, 4096), "more RGB samples in each lash pixel (a square number; 0: none)"),
        "lash_threshold": (0.05, (0.0, 1.0), "matte above which a pixel is a lash pixel (for lash_spp)"),
        "eye_spp": (EYE_SPP_DEFAULT, (0, 4096), "more RGB samples in each pixel seen through the cornea or the tear "
                    "film (a square number; 0: none)"),
        "max_depth": (MAX_DEPTH_DEFAULT, (2, 64), "path length"),
        "rr_depth": (MAX_DEPTH_DEFAULT, (1, 64), "path depth at which Russian roulette starts (>= max_depth: none)"),
        "sampler": ("multijitter", None, "RGB sampler: " + ", ".join(SAMPLERS)),
        "light_sampling": ("power", None, "how emitter samples pick a light: " + ", ".join(LIGHT_SAMPLING)),
        "denoise": ("off", None, "Open Image Denoise of the linear render (the [denoise] extra): "
                    + ", ".join(DENOISE_MODES)),
        "exr": (False, None, "also write the linear RGB as EXR"),
    },
    "camera": {
        "distance": ([150.0, 210.0], (30.0, 2000.0), "mm from the lid margin"),
        "yaw": ([-25.0, 25.0], (-80.0, 80.0), "deg, around the eye"),
        "pitch": ([-12.0, 20.0], (-60.0, 60.0), "deg, > 0 from above"),
        "roll": ([-6.0, 6.0], (-45.0, 45.0), "deg"),
        "fov": ([11.0, 15.5], (2.0, 60.0), "deg, horizontal"),
        "aperture_radius": ([0.3, 2.0], (0.0, 20.0), "mm (thin lens; 0 = pinhole)"),
        "focus_offset": ([-1.5, 1.5], (-20.0, 20.0), "mm, focus beyond (+) or before the lid margin"),
        "target_jitter": ([0.0, 1.5], (0.0, 10.0), "mm, random shift of the aim point"),
    },
    "lighting": {
        "rig": ("studio", None, "built-in rig name or path to a rig JSON"),
        "yaw": ([-40.0, 40.0], (-180.0, 180.0), "deg, rotation of the whole rig"),
        "pitch": ([-10.0, 20.0], (-80.0, 80.0), "deg"),
        "intensity": ([0.7, 1.4], (0.01, 100.0), "scale on every light"),
        "colour_temperature": ([3800.0, 6800.0], (1500.0, 20000.0), "K"),
        "kinds": ({"rig": 0.4, "environment": 0.25, "window": 0.2, "ring": 0.15}, None,
                  "weights of the lighting kinds: the rig, a procedural interior, a window, a ring light"),
        "window_distance": ([800.0, 2500.0], (100.0, 20000.0), "mm from the eye to the window's middle"),
        "window_size": ([600.0, 1500.0], (50.0, 10000.0), "mm, width (height 1.0-1.6x)"),
        "window_azimuth": ([35.0, 90.0], (0.0, 180.0), "deg off the camera axis, either side"),
        "window_elevation": ([-5.0, 30.0], (-60.0, 80.0), "deg above the eye"),
        "window_temperature": ([6500.0, 9500.0], (1500.0, 20000.0), "K (cool: daylight from the sky)"),
        "room_level": ([0.02, 0.08], (0.0, 1.0), "window kind: the dim room's radiance / the window's"),
        "ring_diameter": ([250.0, 460.0], (20.0, 2000.0), "mm, the ring's centre line"),
        "ring_width": ([25.0, 45.0], (1.0, 500.0), "mm"),
        "ring_temperature": ([5000.0, 6500.0], (1500.0, 20000.0), "K"),
        "environment_windows": ([1.0, 3.0], (0.0, 8.0), "windows in a procedural interior (rounded)"),
        "environment_lamps": ([0.0, 4.0], (0.0, 12.0), "lamps in a procedural interior (rounded)"),
    },
    "exposure": {
        "ev": ([-0.6, 0.4], (-5.0, 5.0), "stops around auto exposure"),
        "full_well": ([600.0, 6000.0], (10.0, 1e6), "electrons at white (lower = noisier)"),
        "read_noise": ([0.5, 3.0], (0.0, 100.0), "electrons"),
    },
    "eye": {
        "fissure_width": ([24.1, 30.1], (22.0, 33.0), "mm"),
        "fissure_height": (None, (6.0, 14.0), "mm range, or null: it follows from the lid covers and the iris"),
        "upper_lid_cover": ([1.0, 2.0], (-1.0, 4.0), "mm of the cornea's top under the open upper lid"),
        "lower_lid_cover": ([0.0, 1.0], (-2.0, 3.0), "mm the open lower lid sits above the cornea's bottom"),
        "iris_radius": ([5.2, 6.0], (5.0, 6.6), "mm (limbus radius - 0.25)"),
        "canthal_tilt": ([0.0, 8.0], (-4.0, 14.0), "deg"),
        "open": (0.82, (0.0, 1.0), "probability of an open eye"),
        "half_closed": (0.14, (0.0, 1.0), "probability of a half-closed eye (the rest: closed, aperture 0)"),
        "open_aperture": ([1.0, 1.0], (0.0, 1.0), "aperture of an open eye, uniform (1 = straight gaze)"),
        "half_closed_aperture": (0.5, (0.0, 1.0), "mean aperture of a half-closed eye (normal, clipped to [0, 1])"),
        "half_closed_aperture_sd": (0.1, (0.0, 0.5), "sd of a half-closed eye's aperture"),
        "pupil_radius": ([1.2, 3.2], (0.8, 4.0), "mm"),
        "left": (0.5, (0.0, 1.0), "probability of a left eye"),
    },
    "look": {
        "skin_tone": ([0.0, 1.0], (0.0, 1.0), "0 lightest .. 1 darkest"),
        "sclera_redness": ([0.1, 0.6], (0.0, 1.0), ""),
        "iris": ({"brown": 0.35, "dark-brown": 0.2, "hazel": 0.12, "green": 0.08, "blue": 0.17, "grey": 0.08},
                 None, "iris colour weights"),
        "lash_model": ("hair", None, "hair (melanin, Mitsuba hair BSDF) or diffuse (albedo)"),
        "lash_roughness": ([0.2, 0.35], (0.01, 1.0), "hair longitudinal roughness"),
    },
    "skin": {
        "specular": ([0.3, 0.5], (0.0, 1.0), "principled specular (0.35: F0 of skin's refractive index ~1.4; "
                                             "an oily film raises it)"),
        "roughness": ([0.85, 1.2], (0.1, 3.0), "scale on the roughness map"),
        "detail": ([0.5, 1.2], (0.0, 4.0), "scale on the fine relief (microrelief furrows ~12 um, pores ~20 um deep)"),
        "wrinkles": ([0.0, 0.8], (0.0, 1.0), "crow's feet and lid lines, 0 none .. 1 deep (40 um)"),
        "margin_redness": ([0.6, 1.4], (0.0, 3.0), "scale on the lid margins' redness"),
        "darkening": ([0.3, 1.5], (0.0, 3.0), "scale on the upper-lid fold's and under-eye darkening"),
        "translucency": ([0.3, 0.7], (0.0, 1.0), "flatness of the skin's principledthin BSDF (subsurface look)"),
    },
    "hair": {
        "brow_density": (_hair("brow_density"), (0.0, 20.0), "brow hairs per mm^2 of the brow band (230-430 a brow)"),
        "brow_length": (_hair("brow_length"), (0.5, 30.0), "mm, per hair"),
        "brow_thickness": (_hair("brow_thickness"), (0.1, 3.0), "scale on the brow band's height (8 mm at its head)"),
        "brow_arch": (_hair("brow_arch"), (0.0, 10.0), "mm the brow's lower edge rises at its peak"),
        "brow_melanin": (_hair("brow_melanin"), (0.0, 3.0), "brow melanin / the lashes' mean melanin"),
        "vellus_density": (_hair("vellus_density"), (0.0, 20.0), "vellus hairs per mm^2 of lid and cheek skin"),
        "vellus_length": (_hair("vellus_length"), (0.05, 5.0), "mm, per hair"),
        "vellus_eumelanin": (_hair("vellus_eumelanin"), (0.0, 10.0), "per hair (lashes: 1-8)"),
        "stray": (0.3, (0.0, 1.0), "share of samples with scalp hair across the eye (hair that is not lash: "
                  "never in the matte)"),
        "stray_locks": ([1.0, 3.0], (1.0, 10.0), "locks of stray hair (rounded)"),
        "stray_hairs": ([1.0, 12.0], (1.0, 100.0), "hairs per lock (rounded)"),
        "stray_length": ([30.0, 90.0], (5.0, 300.0), "mm, per lock"),
        "stray_eumelanin": ([0.2, 8.0], (0.0, 10.0), "scalp hair, blonde 0.2 .. black 8"),
        "fringe": (0.15, (0.0, 1.0), "share of samples with a fringe (bangs) over the brow (never in the matte)"),
        "fringe_hairs": ([150.0, 600.0], (1.0, 3000.0), "hairs of a fringe (rounded)"),
        "fringe_hem": ([2.0, 18.0], (-6.0, 40.0), "mm above the canthi where the fringe ends (low: over the lashes)"),
        "fringe_slant": ([-30.0, 30.0], (-80.0, 80.0), "deg from vertical the fringe is combed"),
        "fringe_eumelanin": ([0.2, 8.0], (0.0, 10.0), "fringe hair, blonde 0.2 .. black 8"),
        "glasses": (0.1, (0.0, 1.0), "share of samples with a glasses frame in front of the eye (never in the matte)"),
    },
    "person": {
        "prior": (None, None, "prior file (lashgen calibrate) or null for the built-in prior"),
    },
    # cosmetics and lash types on top of the person's sampled lashes (drawn on synth.cosmetics)
    "lashes": {
        "clumping": ([0.0, 0.25], (0.0, 1.0), "natural clumping of both lids (model.clumps), per person"),
        "clump_size": ([3.0, 6.0], (2.0, 20.0), "mean lashes per clump"),
        "mascara": (0.3, (0.0, 1.0), "share of people with mascara: thicker, black, clumped lashes"),
        "mascara_thickness": ([1.4, 2.2], (1.0, 5.0), "mascara: scale on the lashes' radius"),
        "mascara_clumping": ([0.3, 0.9], (0.0, 1.0), "mascara: clumping of both lids"),
        "extensions": (0.08, (0.0, 1.0), "share with lash extensions: upper lashes longer, thicker, more curled"),
        "extension_length": ([1.25, 1.6], (1.0, 3.0), "extensions: scale on the upper lashes' length"),
        "light": (0.1, (0.0, 1.0), "share with light (blonde or grey) lashes"),
        "light_melanin": ([0.05, 0.35], (0.0, 1.0), "light lashes: scale on their eumelanin"),
    },
    # make-up on the skin (render.textures.makeup_tints): liner and shadow are skin, never lash
    "makeup": {
        "eyeliner": (0.2, (0.0, 1.0), "share of people with eyeliner along the upper lid margin"),
        "eyeliner_width": ([0.6, 2.5], (0.1, 6.0), "eyeliner: mm wide at the outer corner"),
        "eyeliner_strength": ([0.6, 1.0], (0.0, 1.0), "eyeliner: 1 opaque"),
        "eyeliner_wing": (0.4, (0.0, 1.0), "share of eyeliners with a wing past the outer corner"),
        "eyeliner_wing_length": ([3.0, 9.0], (0.5, 20.0), "mm"),
        "eyeliner_lower": (0.3, (0.0, 1.0), "share of eyeliners also on the lower lid"),
        "eyeshadow": (0.2, (0.0, 1.0), "share of people with eye shadow on the upper lid"),
        "eyeshadow_strength": ([0.25, 0.8], (0.0, 1.0), "eye shadow: 1 the colour at full strength"),
        "freckles": (0.1, (0.0, 1.0), "share of people with freckles"),
        "freckle_density": ([3.0, 25.0], (0.0, 100.0), "freckles: spots per cm^2"),
    },
    # the camera's lens and a photo's processing after the sensor (lashgen.photo.degrade; the
    # sensor itself is the exposure section): p_* the share of samples that get a step
    "photo": {k: v for k, v in PHOTO_SPEC.items() if k not in SENSOR_STEPS},
}


def defaults():
    return {sec: {k: copy.deepcopy(v[0]) for k, v in keys.items()} for sec, keys in SPEC.items()}


def _check(value, default, bounds, where):
    if default is None and bounds is not None:  # an optional range
        return None if value is None else _check(value, [0.0, 0.0], bounds, where)
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise LashgenError(f"{where}: {value!r} must be true or false")
        return value
    if isinstance(default, list):
        if not (isinstance(value, list) and len(value) == 2 and all(_is_num(x) for x in value)):
            raise LashgenError(f"{where}: {value!r} must be a range [low, high]")
        lo, hi = float(value[0]), float(value[1])
        if lo > hi:
            raise LashgenError(f"{where}: low {lo:g} is above high {hi:g}")
        if bounds and (lo < bounds[0] or hi > bounds[1]):
            raise LashgenError(f"{where}: [{lo:g}, {hi:g}] is outside the allowed range [{bounds[0]:g}, {bounds[1]:g}]")
        return [lo, hi]
    if isinstance(default, (int, float)) and not isinstance(default, bool):
        if not _is_num(value):
            raise LashgenError(f"{where}: {value!r} must be a number")
        if bounds and not bounds[0] <= value <= bounds[1]:
            raise LashgenError(f"{where}: {value:g} is outside the allowed range [{bounds[0]:g}, {bounds[1]:g}]")
        if isinstance(default, int) and float(value) != int(value):
            raise LashgenError(f"{where}: {value!r} must be a whole number")
        return type(default)(value)
    return value


def _is_num(x):
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def validate(cfg, *, source="config"):
    """A full, validated config from a partial one (missing keys take defaults)."""
    if not isinstance(cfg, dict):
        raise LashgenError(f"{source}: a synth config holds a JSON object")
    out = defaults()
    for sec, keys in cfg.items():
        if sec == "version":
            if keys != 1:
                raise LashgenError(f"{source}: version: {keys!r} is not supported (expected 1)")
            continue
        if sec not in SPEC:
            raise LashgenError(f"{source}: {sec}: unknown section (allowed: {', '.join(SPEC)})")
        if not isinstance(keys, dict):
            raise LashgenError(f"{source}: {sec}: must be an object")
        for k, v in keys.items():
            if k not in SPEC[sec]:
                raise LashgenError(f"{source}: {sec}.{k}: unknown key (allowed: {', '.join(SPEC[sec])})")
            default, bounds, _ = SPEC[sec][k]
            out[sec][k] = _check(v, default, bounds, f"{source}: {sec}.{k}")
    for key in ("lash_spp", "eye_spp"):
        n = out["image"][key]
        if round(n ** 0.5) ** 2 != n:
            raise LashgenError(f"{source}: image.{key}: {n} must be a square number (0, 1, 4, 9, 16, 25, ...)")
    if out["image"]["sampler"] not in SAMPLERS:
        raise LashgenError(f"{source}: image.sampler: {out['image']['sampler']!r} is not one of {', '.join(SAMPLERS)}")
    for key, allowed in (("light_sampling", LIGHT_SAMPLING), ("denoise", DENOISE_MODES)):
        if out["image"][key] not in allowed:
            raise LashgenError(f"{source}: image.{key}: {out['image'][key]!r} is not one of {', '.join(allowed)}")
    if out["image"]["denoise"] != "off":
        from lashgen.render.denoise import require_oidn

        try:
            require_oidn()
        except LashgenError as e:
            raise LashgenError(f"{source}: {e}") from None
    look = out["look"]
    if look["lash_model"] not in LASH_MODELS:
        raise LashgenError(f"{source}: look.lash_model: {look['lash_model']!r} is not {' or '.join(LASH_MODELS)}")
    from lashgen.render.textures import IRIS_COLOURS

    iris = look["iris"]
    if not isinstance(iris, dict) or not iris or any(k not in IRIS_COLOURS or not _is_num(w) or w < 0
                                                     for k, w in iris.items()) or sum(iris.values()) <= 0:
        raise LashgenError(f"{source}: look.iris: must map colours ({', '.join(IRIS_COLOURS)}) to weights >= 0")
    if out["eye"]["open"] + out["eye"]["half_closed"] > 1.0 + 1e-9:
        raise LashgenError(f"{source}: eye.open + eye.half_closed: must not exceed 1")
    kinds = out["lighting"]["kinds"]
    if not isinstance(kinds, dict) or not kinds or any(k not in LIGHT_KINDS or not _is_num(w) or w < 0
                                                       for k, w in kinds.items()) or sum(kinds.values()) <= 0:
        raise LashgenError(f"{source}: lighting.kinds: must map kinds ({', '.join(LIGHT_KINDS)}) to weights >= 0")
    if not isinstance(out["lighting"]["rig"], str):
        raise LashgenError(f"{source}: lighting.rig: must be a rig name or a path")
    if out["person"]["prior"] is not None and not isinstance(out["person"]["prior"], str):
        raise LashgenError(f"{source}: person.prior: must be a path or null")
    _check_loadable(out, source)
    return out


def _check_loadable(cfg, source):
    """The rig and the prior a config names must load now, before a run file or a sample
    is written (not in every worker, after the run has started)."""
    from lashgen.model import load_prior
    from lashgen.render.rigs import load_rig

    try:
        load_rig(cfg["lighting"]["rig"])
    except LashgenError as e:
        raise LashgenError(f"{source}: lighting.rig: {e}") from None
    if cfg["person"]["prior"] is not None:
        try:
            load_prior(cfg["person"]["prior"])
        except LashgenError as e:
            raise LashgenError(f"{source}: person.prior: {e}") from None


def load_config(paths):
    """A validated config from one JSON file, or from several (a list) merged in order: a later
    file's keys override an earlier one's, section by section. Each file is checked on its own,
    so an error names the file it is in."""
    paths = [paths] if isinstance(paths, (str, bytes)) or hasattr(paths, "__fspath__") else list(paths)
    merged = {}
    for path in paths:
        cfg = read_json(path, what="synth config")
        validate(cfg, source=str(path))
        for sec, keys in cfg.items():
            merged[sec] = {**merged.get(sec, {}), **keys} if isinstance(keys, dict) else keys
    return validate(merged, source=" + ".join(map(str, paths)))


def documented_defaults():
    """The defaults with their bounds and meaning, as JSON text for the README."""
    lines = {}
    for sec, keys in SPEC.items():
        lines[sec] = {k: v[0] for k, v in keys.items()}
    return json.dumps(lines, indent=2)
