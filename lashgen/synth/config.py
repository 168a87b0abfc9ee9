"""Settings of ``lashgen synth``: every randomisation range, with defaults, validated once.

A config file (JSON) holds any subset of these sections and keys; ranges are
``[low, high]``. Unknown keys, wrong types and values outside the allowed bounds are
errors naming the file, the key and the allowed range.

Where the eye-aperture defaults come from (aperture: 1 open in straight gaze, 0.5 half
closed, 0 closed, as ``lashgen.eye.morphology.APERTURES``; the fissure height itself varies
with ``fissure_height``):
- open eyes, uniform in [0.85, 1]: the upper lid rests 2-3 mm below the top of the cornea
  (``shared/reference/anthropometry.md``, lid margins), a 1 mm spread that is ~10 % of the
  9.7 mm fissure height; the range widens that to 15 % for relaxed, slightly lowered gaze (a
  choice: no source gives the distribution of lid positions);
- half-closed eyes, normal with mean 0.5 (``APERTURES['half-closed']``) and sd 0.1, so 95 %
  lie in 0.3-0.7, from drowsy to squinting (a choice, no source);
- the shares 0.82 / 0.14 / 0.04 of open / half-closed / closed eyes are a choice that keeps
  most samples useful for lash segmentation while every state is represented.
"""

import copy
import json
import math

from lashgen.errors import LashgenError
from lashgen.fileio import read_json
from lashgen.model.params import LASH_MODELS

SAMPLERS = ("independent", "stratified", "multijitter", "orthogonal", "ldsampler")
LIGHT_SAMPLING = ("uniform", "power")  # lashgen.render.scene.LIGHT_SAMPLING
DENOISE_MODES = ("off", "color", "guided")  # lashgen.render.denoise.DENOISE_MODES
# The render defaults, multijitter at 42 spp with power light sampling, were chosen by
# equal-quality measurement (docs/performance.md, "Equal-quality throughput": 320x240, 8
# samples, RMSE against a 1024-spp reference): lower RMSE than the former independent 64 spp
# with uniform light sampling on all 8 samples, over the image (0.66x at the median, worst
# 0.80x) and over the lash pixels (0.79x, worst 0.95x), fine detail kept (1.00x), for 1.38x
# fewer CPU-seconds of path tracing. The denoiser (image.denoise) lowers the RMSE further at
# 16 spp but keeps only half of the lashes' fine detail, so it stays off by default.
SPP_DEFAULT = 42
# key -> (default, (min allowed, max allowed), unit / meaning). A list default is a range.
SPEC = {
    "image": {
        "width": (640, (16, 8192), "pixels"),
        "height": (480, (16, 8192), "pixels"),
        "spp": (SPP_DEFAULT, (1, 65536), "samples per pixel of the RGB render"),
        "label_samples": (16, (1, 1024), "rays per pixel of the label pass (matte resolution)"),
        "max_depth": (8, (2, 64), "path length"),
        "rr_depth": (5, (1, 64), "path depth at which Russian roulette starts"),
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
    },
    "exposure": {
        "ev": ([-0.6, 0.4], (-5.0, 5.0), "stops around auto exposure"),
        "full_well": ([600.0, 6000.0], (10.0, 1e6), "electrons at white (lower = noisier)"),
        "read_noise": ([0.5, 3.0], (0.0, 100.0), "electrons"),
    },
    "eye": {
        "fissure_width": ([24.1, 30.1], (22.0, 33.0), "mm"),
        "fissure_height": ([7.5, 11.9], (6.0, 14.0), "mm"),
        "canthal_tilt": ([0.0, 8.0], (-4.0, 14.0), "deg"),
        "open": (0.82, (0.0, 1.0), "probability of an open eye"),
        "half_closed": (0.14, (0.0, 1.0), "probability of a half-closed eye (the rest: closed, aperture 0)"),
        "open_aperture": ([0.85, 1.0], (0.0, 1.0), "aperture of an open eye, uniform (1 = straight gaze)"),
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
    "person": {
        "prior": (None, None, "prior file (lashgen calibrate) or null for the built-in prior"),
    },
}


def defaults():
    return {sec: {k: copy.deepcopy(v[0]) for k, v in keys.items()} for sec, keys in SPEC.items()}


def _check(value, default, bounds, where):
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


def load_config(path):
    return validate(read_json(path, what="synth config"), source=str(path))


def documented_defaults():
    """The defaults with their bounds and meaning, as JSON text for the README."""
    lines = {}
    for sec, keys in SPEC.items():
        lines[sec] = {k: v[0] for k, v in keys.items()}
    return json.dumps(lines, indent=2)
