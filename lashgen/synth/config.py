"""Settings of ``lashgen synth``: every randomisation range, with defaults, validated once.

Each section is a settings dataclass (``SECTIONS``, fields from ``lashgen.settings``: the
default, bounds, unit and help of each key written once). A config file (JSON) holds any
subset of these sections and keys; ranges are ``[low, high]``. Unknown keys, wrong types
and values outside the allowed bounds are errors naming the file, the key and the allowed
range. ``validate`` and ``load_config`` return the config as a plain dict of sections.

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
from dataclasses import dataclass, fields
import json
import math

from lashgen.errors import LashgenError
from lashgen.eye.brow import HAIR_RANGES
from lashgen.fileio import read_json
from lashgen.model.params import LASH_MODELS
from lashgen.photo import SENSOR_STEPS, PhotoSettings
from lashgen.settings import SETTINGS_VERSION, check, from_dict, range_setting, setting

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


def _square(n):
    return round(n ** 0.5) ** 2 == n


_SQUARE = (_square, "a square number (0, 1, 4, 9, 16, 25, ...)")


class _Checked:
    """A config section: its fields checked when it is built."""

    def __post_init__(self):
        check(self)


@dataclass(frozen=True)
class ImageConfig(_Checked):
    width: int = setting(640, 16, 8192, unit="pixels")
    height: int = setting(480, 16, 8192, unit="pixels")
    spp: int = setting(SPP_DEFAULT, 1, 65536, help="samples per pixel of the RGB render")
    label_samples: int = setting(16, 1, 1024, help="rays per pixel of the label pass (matte resolution)")
    lash_spp: int = setting(LASH_SPP_DEFAULT, 0, 4096, allowed=_SQUARE,
                            help="more RGB samples in each lash pixel (0: none)")
    lash_threshold: float = setting(0.05, 0, 1, help="matte above which a pixel is a lash pixel (for lash_spp)")
    eye_spp: int = setting(EYE_SPP_DEFAULT, 0, 4096, allowed=_SQUARE,
                           help="more RGB samples in each pixel seen through the cornea or the tear film (0: none)")
    max_depth: int = setting(MAX_DEPTH_DEFAULT, 2, 64, help="path length")
    rr_depth: int = setting(MAX_DEPTH_DEFAULT, 1, 64,
                            help="path depth at which Russian roulette starts (>= max_depth: none)")
    sampler: str = setting("multijitter", choices=SAMPLERS, help="RGB sampler")
    light_sampling: str = setting("power", choices=LIGHT_SAMPLING, help="how emitter samples pick a light")
    denoise: str = setting("off", choices=DENOISE_MODES,
                           help="Open Image Denoise of the linear render (the [denoise] extra)")
    exr: bool = setting(False, help="also write the linear RGB as EXR")


@dataclass(frozen=True)
class CameraConfig(_Checked):
    distance: tuple[float, float] = range_setting((150.0, 210.0), 30, 2000, unit="mm", help="from the lid margin")
    yaw: tuple[float, float] = range_setting((-25.0, 25.0), -80, 80, unit="deg", help="around the eye")
    pitch: tuple[float, float] = range_setting((-12.0, 20.0), -60, 60, unit="deg", help="> 0 from above")
    roll: tuple[float, float] = range_setting((-6.0, 6.0), -45, 45, unit="deg")
    fov: tuple[float, float] = range_setting((11.0, 15.5), 2, 60, unit="deg", help="horizontal")
    aperture_radius: tuple[float, float] = range_setting((0.3, 2.0), 0, 20, unit="mm", help="thin lens; 0 = pinhole")
    focus_offset: tuple[float, float] = range_setting((-1.5, 1.5), -20, 20, unit="mm",
                                                      help="focus beyond (+) or before the lid margin")
    target_jitter: tuple[float, float] = range_setting((0.0, 1.5), 0, 10, unit="mm",
                                                       help="random shift of the aim point")


@dataclass(frozen=True)
class LightingConfig(_Checked):
    rig: str = setting("studio", help="built-in rig name or path to a rig JSON")
    yaw: tuple[float, float] = range_setting((-40.0, 40.0), -180, 180, unit="deg", help="rotation of the whole rig")
    pitch: tuple[float, float] = range_setting((-10.0, 20.0), -80, 80, unit="deg")
    intensity: tuple[float, float] = range_setting((0.7, 1.4), 0.01, 100, help="scale on every light")
    colour_temperature: tuple[float, float] = range_setting((3800.0, 6800.0), 1500, 20000, unit="K")
    kinds: dict = setting({"rig": 0.4, "environment": 0.25, "window": 0.2, "ring": 0.15},
                          help="weights of the lighting kinds: the rig, a procedural interior, a window, a ring light")
    window_distance: tuple[float, float] = range_setting((800.0, 2500.0), 100, 20000, unit="mm",
                                                         help="from the eye to the window's middle")
    window_size: tuple[float, float] = range_setting((600.0, 1500.0), 50, 10000, unit="mm",
                                                     help="width (height 1.0-1.6x)")
    window_azimuth: tuple[float, float] = range_setting((35.0, 90.0), 0, 180, unit="deg",
                                                        help="off the camera axis, either side")
    window_elevation: tuple[float, float] = range_setting((-5.0, 30.0), -60, 80, unit="deg", help="above the eye")
    window_temperature: tuple[float, float] = range_setting((6500.0, 9500.0), 1500, 20000, unit="K",
                                                            help="cool: daylight from the sky")
    room_level: tuple[float, float] = range_setting((0.02, 0.08), 0, 1,
                                                    help="window kind: the dim room's radiance / the window's")
    ring_diameter: tuple[float, float] = range_setting((250.0, 460.0), 20, 2000, unit="mm",
                                                       help="the ring's centre line")
    ring_width: tuple[float, float] = range_setting((25.0, 45.0), 1, 500, unit="mm")
    ring_temperature: tuple[float, float] = range_setting((5000.0, 6500.0), 1500, 20000, unit="K")
    environment_windows: tuple[float, float] = range_setting((1.0, 3.0), 0, 8,
                                                             help="windows in a procedural interior (rounded)")
    environment_lamps: tuple[float, float] = range_setting((0.0, 4.0), 0, 12,
                                                           help="lamps in a procedural interior (rounded)")


@dataclass(frozen=True)
class ExposureConfig(_Checked):
    ev: tuple[float, float] = range_setting((-0.6, 0.4), -5, 5, unit="stops", help="around auto exposure")
    full_well: tuple[float, float] = range_setting((600.0, 6000.0), 10, 1000000, unit="electrons",
                                                   help="at white (lower = noisier)")
    read_noise: tuple[float, float] = range_setting((0.5, 3.0), 0, 100, unit="electrons")


@dataclass(frozen=True)
class EyeConfig(_Checked):
    fissure_width: tuple[float, float] = range_setting((24.1, 30.1), 22, 33, unit="mm")
    fissure_height: tuple[float, float] | None = range_setting(
        None, 6, 14, unit="mm", help="or null: it follows from the lid covers and the iris")
    upper_lid_cover: tuple[float, float] = range_setting((1.0, 2.0), -1, 4, unit="mm",
                                                         help="of the cornea's top under the open upper lid")
    lower_lid_cover: tuple[float, float] = range_setting((0.0, 1.0), -2, 3, unit="mm",
                                                         help="the open lower lid sits above the cornea's bottom")
    iris_radius: tuple[float, float] = range_setting((5.2, 6.0), 5, 6.6, unit="mm", help="limbus radius - 0.25")
    canthal_tilt: tuple[float, float] = range_setting((0.0, 8.0), -4, 14, unit="deg")
    open: float = setting(0.82, 0, 1, help="probability of an open eye")
    half_closed: float = setting(0.14, 0, 1, help="probability of a half-closed eye (the rest: closed, aperture 0)")
    open_aperture: tuple[float, float] = range_setting((1.0, 1.0), 0, 1,
                                                       help="aperture of an open eye, uniform (1 = straight gaze)")
    half_closed_aperture: float = setting(0.5, 0, 1,
                                          help="mean aperture of a half-closed eye (normal, clipped to [0, 1])")
    half_closed_aperture_sd: float = setting(0.1, 0, 0.5, help="sd of a half-closed eye's aperture")
    pupil_radius: tuple[float, float] = range_setting((1.2, 3.2), 0.8, 4, unit="mm")
    left: float = setting(0.5, 0, 1, help="probability of a left eye")


@dataclass(frozen=True)
class LookConfig(_Checked):
    skin_tone: tuple[float, float] = range_setting((0.0, 1.0), 0, 1, help="0 lightest .. 1 darkest")
    sclera_redness: tuple[float, float] = range_setting((0.1, 0.6), 0, 1)
    iris: dict = setting({"brown": 0.35, "dark-brown": 0.2, "hazel": 0.12, "green": 0.08, "blue": 0.17, "grey": 0.08},
                         help="iris colour weights")
    lash_model: str = setting("hair", choices=LASH_MODELS,
                              help="hair (melanin, Mitsuba hair BSDF) or diffuse (albedo)")
    lash_roughness: tuple[float, float] = range_setting((0.2, 0.35), 0.01, 1, help="hair longitudinal roughness")


@dataclass(frozen=True)
class SkinConfig(_Checked):
    specular: tuple[float, float] = range_setting(
        (0.3, 0.5), 0, 1, help="principled specular (0.35: F0 of skin's refractive index ~1.4; an oily film raises it)")
    roughness: tuple[float, float] = range_setting((0.85, 1.2), 0.1, 3, help="scale on the roughness map")
    detail: tuple[float, float] = range_setting(
        (0.5, 1.2), 0, 4, help="scale on the fine relief (microrelief furrows ~12 um, pores ~20 um deep)")
    wrinkles: tuple[float, float] = range_setting((0.0, 0.8), 0, 1,
                                                  help="crow's feet and lid lines, 0 none .. 1 deep (40 um)")
    margin_redness: tuple[float, float] = range_setting((0.6, 1.4), 0, 3, help="scale on the lid margins' redness")
    darkening: tuple[float, float] = range_setting((0.3, 1.5), 0, 3,
                                                   help="scale on the upper-lid fold's and under-eye darkening")
    translucency: tuple[float, float] = range_setting(
        (0.3, 0.7), 0, 1, help="flatness of the skin's principledthin BSDF (subsurface look)")


@dataclass(frozen=True)
class HairConfig(_Checked):
    brow_density: tuple[float, float] = range_setting(HAIR_RANGES["brow_density"], 0, 20,
                                                      help="brow hairs per mm^2 of the brow band (230-430 a brow)")
    brow_length: tuple[float, float] = range_setting(HAIR_RANGES["brow_length"], 0.5, 30, unit="mm", help="per hair")
    brow_thickness: tuple[float, float] = range_setting(HAIR_RANGES["brow_thickness"], 0.1, 3,
                                                        help="scale on the brow band's height (8 mm at its head)")
    brow_arch: tuple[float, float] = range_setting(HAIR_RANGES["brow_arch"], 0, 10, unit="mm",
                                                   help="the brow's lower edge rises at its peak")
    brow_melanin: tuple[float, float] = range_setting(HAIR_RANGES["brow_melanin"], 0, 3,
                                                      help="brow melanin / the lashes' mean melanin")
    vellus_density: tuple[float, float] = range_setting(HAIR_RANGES["vellus_density"], 0, 20,
                                                        help="vellus hairs per mm^2 of lid and cheek skin")
    vellus_length: tuple[float, float] = range_setting(HAIR_RANGES["vellus_length"], 0.05, 5, unit="mm",
                                                       help="per hair")
    vellus_eumelanin: tuple[float, float] = range_setting(HAIR_RANGES["vellus_eumelanin"], 0, 10,
                                                          help="per hair (lashes: 1-8)")
    stray: float = setting(0.3, 0, 1, help="share of samples with scalp hair across the eye (hair that is not lash: "
                           "never in the matte)")
    stray_locks: tuple[float, float] = range_setting((1.0, 3.0), 1, 10, help="locks of stray hair (rounded)")
    stray_hairs: tuple[float, float] = range_setting((1.0, 12.0), 1, 100, help="hairs per lock (rounded)")
    stray_length: tuple[float, float] = range_setting((30.0, 90.0), 5, 300, unit="mm", help="per lock")
    stray_eumelanin: tuple[float, float] = range_setting((0.2, 8.0), 0, 10, help="scalp hair, blonde 0.2 .. black 8")
    fringe: float = setting(0.15, 0, 1,
                            help="share of samples with a fringe (bangs) over the brow (never in the matte)")
    fringe_hairs: tuple[float, float] = range_setting((150.0, 600.0), 1, 3000, help="hairs of a fringe (rounded)")
    fringe_hem: tuple[float, float] = range_setting(
        (2.0, 18.0), -6, 40, unit="mm", help="above the canthi where the fringe ends (low: over the lashes)")
    fringe_slant: tuple[float, float] = range_setting((-30.0, 30.0), -80, 80, unit="deg",
                                                      help="from vertical the fringe is combed")
    fringe_eumelanin: tuple[float, float] = range_setting((0.2, 8.0), 0, 10, help="fringe hair, blonde 0.2 .. black 8")
    glasses: float = setting(0.1, 0, 1, help="share of samples with a glasses frame in front of the eye (never in the "
                             "matte)")


@dataclass(frozen=True)
class PersonConfig(_Checked):
    prior: str | None = setting(None, help="prior file (lashgen calibrate) or null for the built-in prior")


@dataclass(frozen=True)
class LashesConfig(_Checked):
    """Cosmetics and lash types on top of the person's sampled lashes (drawn on synth.cosmetics)."""

    clumping: tuple[float, float] = range_setting((0.0, 0.25), 0, 1,
                                                  help="natural clumping of both lids (model.clumps), per person")
    clump_size: tuple[float, float] = range_setting((3.0, 6.0), 2, 20, help="mean lashes per clump")
    mascara: float = setting(0.3, 0, 1, help="share of people with mascara: thicker, black, clumped lashes")
    mascara_thickness: tuple[float, float] = range_setting((1.4, 2.2), 1, 5,
                                                           help="mascara: scale on the lashes' radius")
    mascara_clumping: tuple[float, float] = range_setting((0.3, 0.9), 0, 1, help="mascara: clumping of both lids")
    extensions: float = setting(0.08, 0, 1,
                                help="share with lash extensions: upper lashes longer, thicker, more curled")
    extension_length: tuple[float, float] = range_setting((1.25, 1.6), 1, 3,
                                                          help="extensions: scale on the upper lashes' length")
    light: float = setting(0.1, 0, 1, help="share with light (blonde or grey) lashes")
    light_melanin: tuple[float, float] = range_setting((0.05, 0.35), 0, 1,
                                                       help="light lashes: scale on their eumelanin")


@dataclass(frozen=True)
class MakeupConfig(_Checked):
    """Make-up on the skin (render.textures.makeup_tints): liner and shadow are skin, never lash."""

    eyeliner: float = setting(0.2, 0, 1, help="share of people with eyeliner along the upper lid margin")
    eyeliner_width: tuple[float, float] = range_setting((0.6, 2.5), 0.1, 6, unit="mm",
                                                        help="eyeliner: wide at the outer corner")
    eyeliner_strength: tuple[float, float] = range_setting((0.6, 1.0), 0, 1, help="eyeliner: 1 opaque")
    eyeliner_wing: float = setting(0.4, 0, 1, help="share of eyeliners with a wing past the outer corner")
    eyeliner_wing_length: tuple[float, float] = range_setting((3.0, 9.0), 0.5, 20, unit="mm")
    eyeliner_lower: float = setting(0.3, 0, 1, help="share of eyeliners also on the lower lid")
    eyeshadow: float = setting(0.2, 0, 1, help="share of people with eye shadow on the upper lid")
    eyeshadow_strength: tuple[float, float] = range_setting((0.25, 0.8), 0, 1,
                                                            help="eye shadow: 1 the colour at full strength")
    freckles: float = setting(0.1, 0, 1, help="share of people with freckles")
    freckle_density: tuple[float, float] = range_setting((3.0, 25.0), 0, 100, unit="spots per cm^2", help="freckles")


# section -> its settings class. The photo section is the camera's lens and a photo's
# processing after the sensor (lashgen.photo.degrade; the sensor itself is the exposure
# section): PhotoSettings less its sensor steps, p_* the share of samples that get a step.
SECTIONS = {"image": ImageConfig, "camera": CameraConfig, "lighting": LightingConfig, "exposure": ExposureConfig,
            "eye": EyeConfig, "look": LookConfig, "skin": SkinConfig, "hair": HairConfig, "person": PersonConfig,
            "lashes": LashesConfig, "makeup": MakeupConfig, "photo": PhotoSettings}
_LEFT_OUT = {"photo": SENSOR_STEPS}


def section_fields(section):
    """The dataclass fields a config file's ``section`` holds, in file order."""
    return [f for f in fields(SECTIONS[section]) if f.name not in _LEFT_OUT.get(section, ())]


def _plain(f, value):
    """A field's value as the config dict holds it: a range as a list of floats, a weight map copied."""
    if f.metadata.get("pair") and value is not None:
        return [float(x) for x in value]
    return copy.deepcopy(value)


def _section_dict(section, obj):
    return {f.name: _plain(f, getattr(obj, f.name)) for f in section_fields(section)}


def defaults():
    """The default config: section -> {key: value}, ranges as [low, high] lists."""
    return {sec: _section_dict(sec, cls()) for sec, cls in SECTIONS.items()}


def _is_num(x):
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def validate(cfg, *, source="config"):
    """A full, validated config from a partial one (missing keys take defaults)."""
    if not isinstance(cfg, dict):
        raise LashgenError(f"{source}: a synth config holds a JSON object")
    cfg = dict(cfg)
    version = cfg.pop("version", SETTINGS_VERSION)
    if version != SETTINGS_VERSION:
        raise LashgenError(f"{source}: version: {version!r} is not supported (expected {SETTINGS_VERSION})")
    for sec in cfg:
        if sec not in SECTIONS:
            raise LashgenError(f"{source}: {sec}: unknown section (allowed: {', '.join(SECTIONS)})")
    out = {}
    for sec, cls in SECTIONS.items():
        obj = from_dict(cls, cfg.get(sec, {}), source=source, what=f"section {sec}", versioned=False,
                        label=lambda name, sec=sec: f"{sec}.{name}", names=[f.name for f in section_fields(sec)])
        out[sec] = _section_dict(sec, obj)
    if out["image"]["denoise"] != "off":
        from lashgen.render.denoise import require_oidn

        try:
            require_oidn()
        except LashgenError as e:
            raise LashgenError(f"{source}: {e}") from None
    from lashgen.render.textures import IRIS_COLOURS

    iris = out["look"]["iris"]
    if not iris or any(k not in IRIS_COLOURS or not _is_num(w) or w < 0 for k, w in iris.items()) \
            or sum(iris.values()) <= 0:
        raise LashgenError(f"{source}: look.iris: must map colours ({', '.join(IRIS_COLOURS)}) to weights >= 0")
    if out["eye"]["open"] + out["eye"]["half_closed"] > 1.0 + 1e-9:
        raise LashgenError(f"{source}: eye.open + eye.half_closed: must not exceed 1")
    kinds = out["lighting"]["kinds"]
    if not kinds or any(k not in LIGHT_KINDS or not _is_num(w) or w < 0 for k, w in kinds.items()) \
            or sum(kinds.values()) <= 0:
        raise LashgenError(f"{source}: lighting.kinds: must map kinds ({', '.join(LIGHT_KINDS)}) to weights >= 0")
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
    """The defaults as JSON text for the README (each key's bounds and meaning: its field in SECTIONS)."""
    return json.dumps(defaults(), indent=2)
