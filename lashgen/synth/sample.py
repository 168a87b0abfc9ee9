"""One synthetic sample: drawn from (seed, index) alone, rendered and written to disk.

``draw_spec`` (numpy only) decides everything random about sample i: the person (random
prior), eye morphology, look (skin, iris, sclera), lighting, camera pose, focus, aperture,
exposure and noise. ``render_spec`` renders the RGB image and its labels from one scene
and writes the files; its return value is the sample's manifest row. The pair is the unit
of work a distributed engine can dispatch: it needs only (config, seed, index, out_dir).
"""

from dataclasses import asdict, dataclass
import gzip
import hashlib
import json
import os
from pathlib import Path
import shutil
import tempfile
import time

import numpy as np

from lashgen.eye import APERTURES, Morphology, build_eye_region
from lashgen.eye.brow import VELLUS_MIN_PIXELS
from lashgen.eye.morphology import fissure_height_for
from lashgen.fileio import atomic_write_bytes, read_json
from lashgen.model import default_prior, load_prior, sample_lashes
from lashgen.camera import Camera, look_at
from lashgen.seeds import stream

FILES = {  # manifest key -> (folder, extension)
    "image": ("images", ".png"),
    "matte": ("mattes", ".png"),
    "instances": ("instances", ".png"),
    "classes": ("classes", ".png"),
    "depth": ("depth", ".exr"),
    "meta": ("meta", ".json.gz"),
}
# encodings, chosen by measurement (docs/performance.md, "Output size"): the noisy RGB PNG is
# smallest and fastest at zlib level 1; the label PNGs shrink by a third at level 9; depth
# as 24-bit float EXR (PXR24: relative error <= 2^-16, about 3 um at 200 mm) is 1/4 of
# float32 ZIP; the meta JSON is gzipped (mtime 0, so equal content gives equal bytes)
IMAGE_PNG_LEVEL, LABEL_PNG_LEVEL, DEPTH_EXR = 1, 9, "pxr24"
META_DIGITS = 6  # significant digits of per-lash parameters in the meta
LINEAR = ("linear", ".exr")


@dataclass
class SampleSpec:
    index: int
    seed: int
    params: dict           # lash-set parameter file content of the person
    lash_seed: int
    morphology: dict
    look: dict
    camera: dict           # Camera.to_dict()
    lights: list           # rig lights after rotation / scaling
    light_target: list
    light_scale: float
    exposure_ev: float
    full_well: float
    read_noise: float
    render_seed: int
    light_kind: str = "rig"  # lighting kind (config lighting.kinds)
    hair: dict | None = None  # brow and vellus settings (eye.brow.BrowSettings fields), None: no skin hair
    stray: dict | None = None  # scalp hair across the eye (eye.brow.stray_hairs), None: none
    fringe: dict | None = None  # a fringe over the brow (eye.brow.fringe_hairs), None: none
    cosmetics: dict | None = None  # scales on the sampled lashes (apply_cosmetics), None: as sampled
    glasses: dict | None = None  # a glasses frame in front of the eye (eye.brow.glasses_frame), None: none


def _u(rng, r):
    return float(rng.uniform(r[0], r[1])) if r[1] > r[0] else float(r[0])


def _rotate_about(points, center, yaw, pitch):
    """Rotate points (n, 3) about center: yaw about +y, then pitch about +x (deg)."""
    y, p = np.radians(yaw), np.radians(pitch)
    ry = np.array([[np.cos(y), 0, np.sin(y)], [0, 1, 0], [-np.sin(y), 0, np.cos(y)]])
    rx = np.array([[1, 0, 0], [0, np.cos(p), -np.sin(p)], [0, np.sin(p), np.cos(p)]])
    return (np.asarray(points) - center) @ (ry @ rx).T + center


def draw_spec(config, seed, index):
    """Everything random about sample ``index`` of a run with ``seed``; depends only on
    (config, seed, index)."""
    from lashgen.render.rigs import load_rig

    rng = stream(seed, "synth.sample", index)
    prior = default_prior() if config["person"]["prior"] is None else load_prior(config["person"]["prior"])
    params = prior.random_person(rng)
    e = config["eye"]
    u = rng.random()
    if u < e["open"]:
        aperture = float(rng.uniform(*e["open_aperture"]))  # one draw even for an empty range
    elif u < e["open"] + e["half_closed"]:
        aperture = e["half_closed_aperture"] + e["half_closed_aperture_sd"] * rng.normal()
    else:
        aperture = APERTURES["closed"]
    width = _u(rng, e["fissure_width"])
    # the fissure height drawn here before the lid covers existed: one draw either way, so
    # every later draw of a seed (camera, lights, ...) stays what it was
    height = _u(rng, e["fissure_height"]) if e["fissure_height"] is not None else rng.uniform()
    tilt = _u(rng, e["canthal_tilt"])
    # the iris and the lid covers, from their own stream; they set the fissure height
    er = stream(seed, "synth.eye", index)
    iris, upper, lower = _u(er, e["iris_radius"]), _u(er, e["upper_lid_cover"]), _u(er, e["lower_lid_cover"])
    if e["fissure_height"] is None:
        height = float(np.clip(fissure_height_for(iris, upper, lower), *Morphology.spec()["fissure_height"][1:3]))
    morph = Morphology(fissure_width=width, fissure_height=height, canthal_tilt=tilt,
                       aperture=float(np.clip(aperture, 0, 1)), pupil_radius=_u(rng, e["pupil_radius"]),
                       side="left" if rng.random() < e["left"] else "right", iris_radius=iris, upper_lid_cover=upper)
    lk = config["look"]
    from lashgen.render.textures import skin_tone
    from lashgen.render.scene import TEXTURE_BANK

    names = sorted(lk["iris"])
    w = np.array([lk["iris"][n] for n in names], dtype=float)
    look = {"skin_tone": [float(x) for x in skin_tone(_u(rng, lk["skin_tone"]))],
            "iris_colour": names[int(rng.choice(len(names), p=w / w.sum()))],
            "sclera_redness": _u(rng, lk["sclera_redness"]), "texture_variant": int(rng.integers(TEXTURE_BANK)),
            "lash_model": lk["lash_model"], "lash_longitudinal_roughness": _u(rng, lk["lash_roughness"])}
    # camera: on a sphere around the (jittered) lid-margin target
    rig = load_rig(config["lighting"]["rig"])
    c = config["camera"]
    target = np.asarray(rig.target, float)
    jit = rng.normal(size=3)
    target = target + jit / max(np.linalg.norm(jit), 1e-9) * _u(rng, c["target_jitter"])
    dist = _u(rng, c["distance"])
    yaw, pitch, roll = _u(rng, c["yaw"]), _u(rng, c["pitch"]), _u(rng, c["roll"])
    pos = _rotate_about((target + np.array([0.0, 0.0, dist]))[None], target, yaw, -pitch)[0]
    up = np.array([np.sin(np.radians(roll)), np.cos(np.radians(roll)), 0.0])
    img = config["image"]
    cam = Camera(img["width"], img["height"], _u(rng, c["fov"]), look_at(pos, target, up),
                 _u(rng, c["aperture_radius"]), dist + _u(rng, c["focus_offset"]), f"sample{index}")
    lt = config["lighting"]
    lyaw, lpitch, temp = _u(rng, lt["yaw"]), _u(rng, lt["pitch"]), _u(rng, lt["colour_temperature"])
    lights = []
    for light in rig.lights:
        light = dict(light)
        if light["type"] == "rectangle":
            light["position"] = _rotate_about(np.asarray(light["position"], float)[None], rig.target, lyaw,
                                              -lpitch)[0].tolist()
        light["colour_temperature"] = float(temp * np.exp(0.05 * rng.normal()))
        lights.append(light)
    x = config["exposure"]
    # new draws come from their own streams, so the draws above stay what they were
    skin_rng = stream(seed, "synth.skin", index)
    look.update(_draw_skin(config, skin_rng))
    hair = _draw_hair(config, skin_rng)
    kind, extra = _draw_lights(config, stream(seed, "synth.light", index), cam, temp)
    if kind != "rig":
        lights = extra
    stray = _draw_stray(config["hair"], stream(seed, "synth.stray", index))
    glasses = _draw_glasses(config["hair"], stream(seed, "synth.glasses", index))
    fringe = _draw_fringe(config["hair"], stream(seed, "synth.fringe", index))
    cosmetics, clumping = _draw_cosmetics(config["lashes"], stream(seed, "synth.cosmetics", index))
    look["makeup"] = _draw_makeup(config["makeup"], stream(seed, "synth.makeup", index))
    for lid in (params.upper, params.lower):
        lid.clumping, lid.clump_size = clumping
    return SampleSpec(light_kind=kind, hair=hair, stray=stray, fringe=fringe, cosmetics=cosmetics, glasses=glasses,
                      index=int(index),
                      seed=int(seed), params=params.to_dict(), lash_seed=int(rng.integers(2 ** 31)),
                      morphology=morph.to_dict(), look=look, camera=cam.to_dict(), lights=lights,
                      light_target=[float(v) for v in rig.target], light_scale=_u(rng, lt["intensity"]),
                      exposure_ev=_u(rng, x["ev"]), full_well=_u(rng, x["full_well"]),
                      read_noise=_u(rng, x["read_noise"]), render_seed=int(rng.integers(2 ** 31)))


EYE_KEYPOINTS = ("pupil_centre", "limbus", "upper_margin_posterior", "lower_margin_posterior")


def eye_keypoints(region, cam):
    """Eye keypoints of a region seen by a camera, from the geometry alone: {name: (k, 2)
    pixel coordinates} for the pupil centre (1 point), the visible limbus (k points from the
    lateral side over the top, ``region._pupil_and_limbus``) and both lids' posterior margins
    (inner to outer corner). Projections, not visibility: a margin point behind the
    lashes is still given. A region without these landmarks (a loaded mesh) gives the ones
    it has."""
    out = {}
    for name in EYE_KEYPOINTS:
        if name not in region.landmarks:
            continue
        pts = np.atleast_2d(region.landmarks[name])
        out[name] = cam.project(pts)[0]
    return out


def _ray_hits_polyline(origin, direction, polyline):
    """Smallest t >= 0 with origin + t direction on the 2D polyline (k, 2), or nan."""
    a, b = polyline[:-1], polyline[1:]
    e = b - a
    den = direction[0] * e[:, 1] - direction[1] * e[:, 0]
    w = a - origin
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (w[:, 0] * e[:, 1] - w[:, 1] * e[:, 0]) / den
        s = (w[:, 0] * direction[1] - w[:, 1] * direction[0]) / den
    ok = (np.abs(den) > 1e-12) & (t >= 0) & (s >= 0) & (s <= 1)
    return float(t[ok].min()) if ok.any() else float("nan")


def lid_covers(keypoints, cornea_half_height):
    """How far each lid overlaps the visible cornea (mm), measured in the image: along the
    line from the projected pupil centre to the limbus's top (bottom) point, the part of the
    cornea's half-height beyond the upper (lower) posterior margin, scaled by the known
    half-height (mm). Returns (upper, lower); nan where the line misses a margin."""
    c = np.asarray(keypoints["pupil_centre"], dtype=np.float64)[0]
    limbus = np.asarray(keypoints["limbus"], dtype=np.float64)
    n = len(limbus)
    out = []
    for k, lid in ((n // 4, "upper"), (3 * n // 4, "lower")):
        d = limbus[k] - c  # the cornea's half-height in the image, towards this lid
        t = _ray_hits_polyline(c, d, np.asarray(keypoints[f"{lid}_margin_posterior"], dtype=np.float64))
        out.append((1.0 - t) * cornea_half_height)
    return tuple(out)


def _draw_skin(config, rng):
    """The look's skin fields (render.scene.Look) from the config's skin section."""
    sk = config["skin"]
    return {"skin_specular": _u(rng, sk["specular"]), "skin_roughness": _u(rng, sk["roughness"]),
            "skin_detail": _u(rng, sk["detail"]), "skin_wrinkles": _u(rng, sk["wrinkles"]),
            "skin_margin_redness": _u(rng, sk["margin_redness"]), "skin_darkening": _u(rng, sk["darkening"]),
            "skin_translucency": _u(rng, sk["translucency"])}


def _draw_hair(config, rng):
    """Brow and vellus settings (eye.brow.draw_hair from the config's ``hair`` ranges)."""
    from lashgen.eye.brow import draw_hair

    return draw_hair(rng, config["hair"])


def _draw_stray(hair, rng):
    """Scalp hair across the eye for a share ``hair['stray']`` of the samples: its locks, hairs
    per lock, length and melanin (eye.brow.stray_hairs builds them), or None."""
    if rng.random() >= hair["stray"]:
        return None
    return {"locks": int(round(_u(rng, hair["stray_locks"]))), "hairs": int(round(_u(rng, hair["stray_hairs"]))),
            "length": _u(rng, hair["stray_length"]), "eumelanin": _u(rng, hair["stray_eumelanin"]),
            "pheomelanin": _u(rng, [0.0, 1.5]), "seed": int(rng.integers(2 ** 31))}


def _draw_glasses(hair, rng):
    """A glasses frame for a share ``hair['glasses']`` of the samples (eye.brow.glasses_frame
    builds it), or None."""
    if rng.random() >= hair["glasses"]:
        return None
    return {"width": float(rng.uniform(44.0, 56.0)), "height": float(rng.uniform(28.0, 42.0)),
            "radius": float(rng.uniform(0.8, 2.5)), "distance": float(rng.uniform(8.0, 16.0)),
            "eumelanin": float(rng.choice([8.0, 3.0, 1.0]))}


def _draw_cosmetics(lashes, rng):
    """A person's lash type and cosmetics from the config's ``lashes`` ranges: the scales
    ``apply_cosmetics`` puts on the sampled lashes (None for none), and both lids' (clumping,
    clump size). Mascara, extensions and light lashes exclude one another, in that order."""
    clumping, size = _u(rng, lashes["clumping"]), _u(rng, lashes["clump_size"])
    u = rng.random()
    if u < lashes["mascara"]:
        clumping = max(clumping, _u(rng, lashes["mascara_clumping"]))
        out = {"kind": "mascara", "thickness": _u(rng, lashes["mascara_thickness"]), "eumelanin": 1.0,
               "eumelanin_add": float(rng.uniform(2.0, 6.0)), "upper_length": float(rng.uniform(1.0, 1.15))}
    elif u < lashes["mascara"] + lashes["extensions"]:
        out = {"kind": "extensions", "thickness": float(rng.uniform(1.3, 1.8)), "eumelanin": 1.0,
               "eumelanin_add": float(rng.uniform(3.0, 8.0)), "upper_length": _u(rng, lashes["extension_length"]),
               "upper_curl": float(rng.uniform(1.0, 4.0))}
    elif u < lashes["mascara"] + lashes["extensions"] + lashes["light"]:
        out = {"kind": "light", "thickness": 1.0, "eumelanin": _u(rng, lashes["light_melanin"]), "eumelanin_add": 0.0}
    else:
        out = None
    return out, (clumping, size)


def _draw_fringe(hair, rng):
    """A fringe for a share ``hair['fringe']`` of the samples: its hairs, hem, slant and
    melanin, and the seed of its geometry (eye.brow.fringe_hairs), or None."""
    if rng.random() >= hair["fringe"]:
        return None
    return {"hairs": int(round(_u(rng, hair["fringe_hairs"]))), "hem": _u(rng, hair["fringe_hem"]),
            "slant": _u(rng, hair["fringe_slant"]), "eumelanin": _u(rng, hair["fringe_eumelanin"]),
            "pheomelanin": float(rng.uniform(0.1, 1.5)), "seed": int(rng.integers(2 ** 31))}


def _draw_makeup(makeup, rng):
    """Eyeliner, eye shadow and freckles from the config's ``makeup`` shares and ranges, as
    render.textures.makeup_tints takes them, or None for a bare face."""
    from lashgen.render.textures import EYELINER_COLOURS, EYESHADOW_COLOURS

    out = {}
    if rng.random() < makeup["eyeliner"]:
        out.update(eyeliner=_u(rng, makeup["eyeliner_strength"]), eyeliner_width=_u(rng, makeup["eyeliner_width"]),
                   eyeliner_colour=str(rng.choice(sorted(EYELINER_COLOURS))),
                   eyeliner_smudge=float(rng.uniform(0.1, 0.6)))
        if rng.random() < makeup["eyeliner_wing"]:
            out["eyeliner_wing"] = _u(rng, makeup["eyeliner_wing_length"])
        if rng.random() < makeup["eyeliner_lower"]:
            out["eyeliner_lower"] = float(rng.uniform(0.4, 1.0))
    if rng.random() < makeup["eyeshadow"]:
        out.update(eyeshadow=_u(rng, makeup["eyeshadow_strength"]),
                   eyeshadow_colour=str(rng.choice(sorted(EYESHADOW_COLOURS))),
                   eyeshadow_height=float(rng.uniform(0.0, 0.8)))
    if rng.random() < makeup["freckles"]:
        out.update(freckles=_u(rng, makeup["freckle_density"]), freckle_seed=int(rng.integers(2 ** 31)))
    return out or None


def apply_cosmetics(lashes, cosmetics):
    """The sampled lashes as a person's cosmetics change them (``_draw_cosmetics``): radius and
    eumelanin scaled, eumelanin added (mascara is black), the upper lashes lengthened and curled
    (extensions). Applied after sampling, so values beyond the prior's natural ranges stay."""
    if not cosmetics:
        return lashes
    out = lashes.subset(np.ones(len(lashes), bool))  # a copy: the natural lashes stay as sampled
    upper = out.eyelid == 0
    out.thickness = out.thickness * cosmetics["thickness"]
    out.melanin[..., 0] = out.melanin[..., 0] * cosmetics["eumelanin"] + cosmetics["eumelanin_add"]
    out.length = np.where(upper, out.length * cosmetics.get("upper_length", 1.0), out.length)
    out.curvature = np.where(upper, out.curvature + cosmetics.get("upper_curl", 0.0), out.curvature)
    return out


def _draw_lights(config, rng, cam, temperature):
    """The sample's lighting kind and, unless it is the rig, its lights (rig light dicts)."""
    lt = config["lighting"]
    names = sorted(lt["kinds"])
    w = np.array([lt["kinds"][n] for n in names], dtype=float)
    kind = names[int(rng.choice(len(names), p=w / w.sum()))]
    cam_pos = cam.origin
    eye_pos = cam_pos + cam.forward * cam.focus_distance  # the focused point: about the lid margin
    if kind == "ring":
        d = _u(rng, lt["ring_diameter"])
        return kind, [{"name": "ring", "type": "ring", "position": cam_pos.tolist(), "target": eye_pos.tolist(),
                       "radius": d / 2, "width": _u(rng, lt["ring_width"]), "radiance": 4.0,
                       "colour_temperature": _u(rng, lt["ring_temperature"])},
                      {"name": "room", "type": "environment", "top": 0.05, "bottom": 0.02,
                       "colour_temperature": float(temperature)}]
    if kind == "window":
        dist, width = _u(rng, lt["window_distance"]), _u(rng, lt["window_size"])
        az = np.radians(_u(rng, lt["window_azimuth"])) * (1 if rng.random() < 0.5 else -1)
        el = np.radians(_u(rng, lt["window_elevation"]))
        view = cam_pos - eye_pos
        yaw0 = np.arctan2(view[0], view[2])
        direction = np.array([np.sin(yaw0 + az) * np.cos(el), np.sin(el), np.cos(yaw0 + az) * np.cos(el)])
        level = _u(rng, lt["room_level"])
        return kind, [{"name": "window", "type": "rectangle", "position": (eye_pos + dist * direction).tolist(),
                       "target": eye_pos.tolist(), "size": [width, width * rng.uniform(1.0, 1.6)], "radiance": 6.0,
                       "colour_temperature": _u(rng, lt["window_temperature"])},
                      {"name": "room", "type": "environment", "top": 6.0 * level, "bottom": 6.0 * level * 0.6,
                       "colour_temperature": float(temperature)}]
    if kind == "environment":
        return kind, [{"name": "interior", "type": "procedural_environment", "seed": int(rng.integers(2 ** 31)),
                       "strength": 1.0, "colour_temperature": float(temperature),
                       "windows": int(round(_u(rng, lt["environment_windows"]))),
                       "lamps": int(round(_u(rng, lt["environment_lamps"])))}]
    return kind, []


def sample_paths(out_dir, index, *, linear=False, flat=False):
    """Relative and absolute paths of sample ``index``'s files: ``images/000007.png`` etc.
    in a dataset, or ``image.png`` etc. directly in out_dir when flat."""
    stem = f"{index:06d}"
    keys = dict(FILES)
    if linear:
        keys["linear"] = LINEAR
    if flat:
        return {k: (f"{k}{ext}", Path(out_dir) / f"{k}{ext}") for k, (_, ext) in keys.items()}
    return {k: (f"{folder}/{stem}{ext}", Path(out_dir) / folder / f"{stem}{ext}") for k, (folder, ext) in keys.items()}


def file_digest(path):
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest(), os.path.getsize(path)


def significant(x, digits):
    """x (numbers, nested lists and dicts of them) with floats rounded to ``digits``
    significant digits."""
    if isinstance(x, dict):
        return {k: significant(v, digits) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [significant(v, digits) for v in x]
    if isinstance(x, float):
        return float(f"{x:.{digits}g}")
    return x


def encode_meta(meta):
    """The bytes of a sample's meta file: compact JSON, gzipped with mtime 0 so equal
    content gives equal bytes."""
    return gzip.compress((json.dumps(meta, separators=(",", ":")) + "\n").encode("utf-8"), 6, mtime=0)


def read_meta(path):
    """A sample's meta dict; a missing, damaged or malformed file is a one-line LashgenError."""
    return read_json(path, what="sample meta")


def _skin_hairs(spec, eye, lashes, *, cull=True, vellus_min_pixels=VELLUS_MIN_PIXELS):
    """The sample's brows and vellus hair (eye.brow.person_hairs), its stray scalp hair and
    glasses frame, None when its spec has none of them; with ``cull``, only the brows and
    vellus hairs its camera may see (eye.brow.visible_hairs) and, of the vellus hairs, resolves
    (eye.brow.resolved_hairs at ``vellus_min_pixels``). The stray hair's geometry is drawn from
    its spec's seed, the frame's from the synth.glasses stream that drew its spec."""
    from lashgen.eye.brow import Hairs, fringe_hairs, glasses_frame, person_hairs, stray_hairs

    if not spec.hair and not spec.stray and not spec.glasses and not spec.fringe:
        return None
    hairs = Hairs()
    if spec.hair:
        hairs = person_hairs(eye, spec.hair, stream(spec.seed, "synth.hair", spec.index),
                             lash_melanin=lashes.melanin if len(lashes) else None,
                             cameras=[Camera.from_dict(spec.camera)] if cull else None,
                             vellus_min_pixels=vellus_min_pixels)
    if spec.stray:
        stray = stray_hairs(eye, np.random.default_rng(spec.stray["seed"]), spec.stray)
        if stray is not None:
            hairs.kinds["stray"] = stray
    if spec.fringe:
        fringe = fringe_hairs(eye, np.random.default_rng(spec.fringe["seed"]), spec.fringe)
        if fringe is not None:
            hairs.kinds["fringe"] = fringe
    if spec.glasses:
        frame = glasses_frame(eye, stream(spec.seed, "synth.glasses", spec.index), spec.glasses)
        if frame is not None:
            hairs.kinds["glasses"] = frame
    return hairs


@dataclass
class EncodedSample:
    """A rendered sample as encoded files, not yet on disk: what a worker (a local process or
    a Ray actor) hands to the driver, which alone writes files and the manifest."""
    index: int
    seed: int
    files: dict            # manifest key -> (path relative to the dataset folder, bytes)
    lashes: int
    seconds: float = 0.0   # wall time the worker spent rendering and encoding it


def encode_sample(spec, config, *, scratch, timings=None, eye=None, flat=False):
    """Render one sample and encode its files in memory. ``scratch`` is a private folder of
    the calling process for the scene's temporary files (textures, curves); nothing is
    written to the dataset. ``eye`` overrides the spec's procedural morphology (e.g. a
    registered mesh); ``timings`` (a dict) receives the seconds of each stage."""
    from lashgen.model.params import LashSetParams
    from lashgen.render.backend import mitsuba
    from lashgen.image import add_sensor_noise, auto_exposure, encode_exr, encode_png, to_png8
    from lashgen.render.denoise import render_rgb
    from lashgen.render.labels import label_pass, point_visibility
    from lashgen.render.extra_samples import REFRACTIVE_SHAPES, extra_sample_counts, lash_pixels, pixels_through
    from lashgen.render.scene import Look, build_scene, LASH_SAMPLES

    clock = [time.perf_counter()]
    stages = {}

    def lap(name):
        now = time.perf_counter()
        stages[name] = stages.get(name, 0.0) + now - clock[0]
        clock[0] = now

    mi = mitsuba()
    params = LashSetParams.from_dict(spec.params)
    eye = eye if eye is not None else build_eye_region(Morphology.from_dict(spec.morphology))
    natural = sample_lashes(params, eye, spec.lash_seed)
    hairs = _skin_hairs(spec, eye, natural)  # brows take the lashes' own colour, not the mascara's
    lashes = apply_cosmetics(natural, spec.cosmetics)
    cam = Camera.from_dict(spec.camera)
    look = Look(**spec.look)
    img = config["image"]
    lap("geometry")
    Path(scratch).mkdir(parents=True, exist_ok=True)
    scene, info = build_scene(mi, eye, lashes, [cam], spec.lights, look, spp=img["spp"], max_depth=img["max_depth"],
                              rr_depth=img["rr_depth"], sampler=img["sampler"], light_scale=spec.light_scale,
                              target=spec.light_target, workdir=str(scratch), skin_hairs=hairs,
                              light_sampling=img["light_sampling"])
    lap("scene")
    labels = label_pass(mi, scene, info, cam, subsamples=img["label_samples"], seed=spec.render_seed)
    lap("labels")
    # the noisiest pixels get more samples than the rest (render.extra_samples)
    eye_px = pixels_through(mi, scene, REFRACTIVE_SHAPES, spec.render_seed) if img["eye_spp"] else []
    extra = extra_sample_counts(labels.alpha.size, [(lash_pixels(labels.alpha, img["lash_threshold"]), img["lash_spp"]),
                                                    (eye_px, img["eye_spp"])])
    linear = render_rgb(mi, scene, spp=img["spp"], seed=spec.render_seed, denoise_mode=img["denoise"],
                        max_depth=img["max_depth"], rr_depth=img["rr_depth"], extra=extra)
    lap("render")
    pts, _ = lashes.curves(LASH_SAMPLES)
    vis, uv, depth = point_visibility(mi, scene, info, cam, pts)
    lap("keypoints")
    rng = stream(spec.seed, "synth.sensor_noise", spec.index)
    exposed = linear * auto_exposure(linear) * 2.0 ** spec.exposure_ev
    noisy = add_sensor_noise(exposed, rng, full_well=spec.full_well, read_noise=spec.read_noise)
    photo = to_png8(noisy)
    if any(v > 0 for k, v in config["photo"].items() if k.startswith("p_")):
        from lashgen.photo import PhotoSettings, degrade

        look = degrade(photo.astype(np.float32) / 255.0, stream(spec.seed, "synth.photo", spec.index),
                       PhotoSettings.from_dict(config["photo"]), sensor=False)
        photo = np.round(look * 255.0).astype(np.uint8)
    lap("noise")
    rel = {k: r for k, (r, _) in sample_paths("", spec.index, linear=img["exr"], flat=flat).items()}
    data = {"image": encode_png(photo, level=IMAGE_PNG_LEVEL),
            "matte": encode_png(np.round(labels.alpha * 65535).astype(np.uint16), level=LABEL_PNG_LEVEL),
            "instances": encode_png(labels.instances, level=LABEL_PNG_LEVEL),
            "classes": encode_png(labels.classes, level=LABEL_PNG_LEVEL)}
    lap("encode_png")
    data["depth"] = encode_exr({"Z": labels.depth}, compression=DEPTH_EXR)
    if img["exr"]:
        data["linear"] = encode_exr({"RGB": exposed})
    lap("encode_exr")
    meta = {
        "version": 1, "index": spec.index, "seed": spec.seed,
        "camera": cam.to_dict(), "spec": asdict(spec),
        "labels": {"matte": "16-bit PNG, alpha = value / 65535 (fractional lash coverage)",
                   "instances": "16-bit PNG, 0 = no lash, lash i -> i + 1",
                   "classes": "8-bit PNG, 0 none, 1 upper lash, 2 lower lash",
                   "depth": "EXR channel Z (24-bit float), mm along the view axis, 0 = nothing",
                   "meta": "gzipped JSON; lash parameters to 6 significant digits, image points to 0.01 px, "
                           "3D points to 0.1 um",
                   "eye": "pixel xy of the pupil centre, the visible limbus (from the lateral side over the top) "
                          "and both lids' posterior margins (inner to outer corner), projected from the geometry"},
        "lashes": [{"id": i + 1, "eyelid": "upper" if lashes.eyelid[i] == 0 else "lower",
                    "params": significant(lashes.params_of(i), META_DIGITS),
                    "root": {"xy": uv[i, 0].round(2).tolist(), "depth": round(float(depth[i, 0]), 4),
                             "visible": bool(vis[i, 0])},
                    "tip": {"xy": uv[i, -1].round(2).tolist(), "depth": round(float(depth[i, -1]), 4),
                            "visible": bool(vis[i, -1])},
                    "centerline": {"xy": uv[i].round(2).tolist(), "visible": vis[i].astype(int).tolist(),
                                   "points_mm": pts[i].round(4).tolist()}}
                   for i in range(len(lashes))],
        "eye": {name: xy.round(2).tolist() for name, xy in eye_keypoints(eye, cam).items()},
    }
    data["meta"] = encode_meta(meta)
    lap("meta")
    if timings is not None:
        timings.update(stages, total=sum(stages.values()))
    return EncodedSample(index=spec.index, seed=spec.seed, files={k: (rel[k], data[k]) for k in rel},
                         lashes=len(lashes), seconds=sum(stages.values()))


def write_sample(out_dir, sample):
    """Write an encoded sample's files into out_dir (each atomically). Returns its manifest
    row (paths, sizes and sha256 of the bytes written)."""
    row = {"index": sample.index, "seed": sample.seed}
    files = {}
    for key, (rel, data) in sample.files.items():
        atomic_write_bytes(Path(out_dir) / rel, data)
        row[key] = rel
        files[key] = {"size": len(data), "sha256": hashlib.sha256(data).hexdigest()}
    row["files"] = files
    row["lashes"] = sample.lashes
    return row


def render_spec(spec, config, out_dir, *, timings=None, eye=None, flat=False):
    """Render one sample and write its files (each atomically). Returns its manifest row."""
    scratch = tempfile.mkdtemp(prefix="lashgen-sample-")
    try:
        t = {}
        sample = encode_sample(spec, config, scratch=scratch, timings=t, eye=eye, flat=flat)
        t0 = time.perf_counter()
        row = write_sample(out_dir, sample)
        t["write"] = time.perf_counter() - t0
        t["total"] += t["write"]
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    if timings is not None:
        timings.update(t)
    return row
