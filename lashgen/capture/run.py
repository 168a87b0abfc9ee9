"""``lashgen capture``: one individual seen by every camera of a multi-view rig, with the
ground truth to score fits and reconstructions against.

Output folder:
  capture.json     views (image paths, intrinsics K, extrinsics, to_world, fov, focus
                   distance, aperture radius), exposure, lights, eye mesh and strands paths
  views/<cam>.png  sRGB 8-bit photo;  views/<cam>.exr  the same, linear float (RGB)
  strands.json     lash geometry only (points and eyelid: what a reconstruction gives)
  truth.json       full ground truth: strands file with radius, albedo and melanin per
                   point and every lash's model parameters, plus the lash model used and
                   the brow and vellus hair's settings and counts (``skin_hair``: in the
                   photos, never in the strands, mattes or instances)
  eye.obj          the eye region (all meshes); eye_skin.obj + eye_skin.lashgen.json the
                   skin as a registered mesh (loadable with --eye)
  views/<cam>.repeat.exr       with --repeats: a second shot of the view (another render
                   seed), from which fit-appearance measures the photos' noise floor
  truth/matte_<cam>.png        the label pass's alpha matte (16-bit, alpha = value / 65535)
  truth/instances_<cam>.png    its lash ids (16-bit, 0 = no lash, lash i of truth.json -> i + 1)
  truth/background_<cam>.exr   with --backgrounds: each view behind its lashes (camera
                   rays pass through them, their shadows are kept), to evaluate fits
"""

import dataclasses
import json

import numpy as np

from lashgen.capture.format import Capture, View
from lashgen.errors import LashgenError
from lashgen.fileio import atomic_write_text, make_output_folder, output_lock
from lashgen.progress import Bar
from lashgen.seeds import render_seed, stream

DEFAULT_RESOLUTION = (2048, 1536)


def capture_individual(seed, *, params=None, eye=None):
    """(params, eye, lashes) of the capture's individual, drawn from the seed."""
    from lashgen.eye import build_eye_region, load_eye
    from lashgen.eye.morphology import random_morphology
    from lashgen.model import default_prior, load_params, sample_lashes

    rng = stream(seed, "capture.person")
    person = default_prior().random_person(rng) if params is None else load_params(params)
    morph_rng = stream(seed, "capture.morphology")
    region = build_eye_region(random_morphology(morph_rng).replace(aperture=1.0)) if eye is None else load_eye(eye)
    lashes = sample_lashes(person, region, int(rng.integers(2 ** 31)))
    return person, region, lashes


def capture_look(seed, lash_model="hair"):
    """The capture's skin tone, iris colour and texture variant, drawn from the seed."""
    from lashgen.render.scene import Look
    from lashgen.render.textures import skin_tone

    rng = stream(seed, "capture.look")
    return Look(skin_tone=tuple(float(x) for x in skin_tone(rng.uniform(0, 0.8))),
                iris_colour=str(rng.choice(["brown", "dark-brown", "hazel", "green", "blue", "grey"])),
                texture_variant=int(rng.integers(6)), lash_model=lash_model)


def capture_hairs(seed, region, lashes, cameras):
    """(drawn, hairs): the individual's brow and vellus settings, drawn from
    eye.brow.HAIR_RANGES (synth's defaults) with the seed's ``capture.skin`` stream, and the
    hairs (eye.brow.Hairs) grown with ``capture.hair``, only those ``cameras`` may see (and,
    of the vellus hairs, resolve: eye.brow.VELLUS_MIN_PIXELS).
    A registered eye gets none."""
    from lashgen.eye.brow import draw_hair, person_hairs

    drawn = draw_hair(stream(seed, "capture.skin"))
    hairs = person_hairs(region, drawn, stream(seed, "capture.hair"),
                         lash_melanin=lashes.melanin if len(lashes) else None, cameras=cameras)
    return drawn, hairs


def write_backgrounds(mi, scene, info, cams, *, spp, seed, scale, out):
    """truth/background_<cam>.exr: each view of the capture's scene behind its lashes, their
    shadows kept."""
    from lashgen.render.behind import render_behind_lashes
    from lashgen.image import write_exr

    for i, cam in enumerate(cams):
        linear = render_behind_lashes(mi, scene, info, sensor_index=i, spp=spp, seed=render_seed(seed, "capture.background", i))
        write_exr(out / f"background_{cam.name}.exr", {"RGB": linear * scale})


def write_truth_labels(mi, scene, info, view, *, sensor_index, seed, out):
    """truth/matte_<cam>.png and truth/instances_<cam>.png of one view from the label pass,
    recorded in its View."""
    from lashgen.image import write_png
    from lashgen.render.labels import label_pass

    labels = label_pass(mi, scene, info, view.camera, sensor_index=sensor_index,
                        seed=render_seed(seed, "capture.labels", sensor_index))
    (out / "truth").mkdir(exist_ok=True)
    write_png(out / "truth" / f"matte_{view.name}.png", np.round(labels.alpha * 65535).astype(np.uint16))
    write_png(out / "truth" / f"instances_{view.name}.png", labels.instances)
    view.truth_matte_file = f"truth/matte_{view.name}.png"
    view.truth_instances_file = f"truth/instances_{view.name}.png"


def write_repeats(mi, scene, views, *, spp, seed, scale, out, quiet=True):
    """views/<cam>.repeat.exr: every view rendered again with another seed (same scene,
    exposure and spp), recorded in its View as ``repeat_file``."""
    from lashgen.image import write_exr
    from lashgen.render.denoise import render_rgb

    with Bar("capture: second shots", len(views), unit="view", quiet=quiet) as bar:
        for i, view in enumerate(views):
            linear = render_rgb(mi, scene, sensor=i, spp=spp, seed=render_seed(seed, "capture.repeat", i))
            write_exr(out / "views" / f"{view.name}.repeat.exr", {"RGB": linear * scale})
            view.repeat_file = f"views/{view.name}.repeat.exr"
            bar.update(i + 1)


def run_capture(out_dir, *, seed=0, resolution=None, spp=16, lash_model="hair", rig="capture12", eye=None,
                params=None, views=None, backgrounds=False, repeats=False, skin_hair=True, quiet=False):
    """Render the capture into ``out_dir`` (see the module's docstring); ``skin_hair``: the
    individual's brows and vellus hair (``capture_hairs``), seen in the photos, never in the
    truth. One run at a time writes a folder (fileio.output_lock)."""
    out = make_output_folder(out_dir, what="capture folder")
    with output_lock(out):
        return _render_capture(out, seed=seed, resolution=resolution, spp=spp, lash_model=lash_model, rig=rig,
                               eye=eye, params=params, views=views, backgrounds=backgrounds, repeats=repeats,
                               skin_hair=skin_hair, quiet=quiet)


def _render_capture(out, *, seed, resolution, spp, lash_model, rig, eye, params, views, backgrounds, repeats,
                    skin_hair, quiet):
    from lashgen.eye.loading import export_registered, write_eye_mesh
    from lashgen.model import Strands, write_strands
    from lashgen.render.backend import mitsuba
    from lashgen.image import auto_exposure, to_png8, write_exr, write_png
    from lashgen.render.denoise import render_rgb
    from lashgen.render.rigs import load_rig
    from lashgen.render.scene import build_scene

    (out / "views").mkdir(parents=True, exist_ok=True)
    w, h = resolution or DEFAULT_RESOLUTION
    person, region, lashes = capture_individual(seed, params=params, eye=eye)
    r = load_rig(rig)
    cams = r.cameras_at(w, h, names=views)
    if not cams:
        raise LashgenError(f"rig {r.name}: no cameras to render")
    look = capture_look(seed, lash_model)
    drawn, hairs = capture_hairs(seed, region, lashes, cams) if skin_hair else (None, None)
    mi = mitsuba()
    scene, info = build_scene(mi, region, lashes, cams, r.lights, look, spp=spp, target=r.target,
                              workdir=str(out / ".work"), skin_hairs=hairs)
    view_rows, scale = [], None
    bar = Bar("capture", len(cams), unit="view", quiet=quiet)
    for i, cam in enumerate(cams):
        linear = render_rgb(mi, scene, sensor=i, spp=spp, seed=render_seed(seed, "capture.photo", i))
        if scale is None:  # one exposure for the whole rig, set on the first view
            scale = auto_exposure(linear)
        img = linear * scale
        write_png(out / "views" / f"{cam.name}.png", to_png8(img))
        write_exr(out / "views" / f"{cam.name}.exr", {"RGB": img})
        view_rows.append(View(cam.name, cam, image_file=f"views/{cam.name}.png",
                              linear_file=f"views/{cam.name}.exr"))
        write_truth_labels(mi, scene, info, view_rows[-1], sensor_index=i, seed=seed, out=out)
        bar.update(i + 1)
    bar.close()
    if repeats:
        write_repeats(mi, scene, view_rows, spp=spp, seed=seed, scale=scale, out=out, quiet=quiet)
    if backgrounds:
        # what each photo shows behind its lashes (their shadows included)
        (out / "truth").mkdir(exist_ok=True)
        write_backgrounds(mi, scene, info, cams, spp=spp, seed=seed, scale=scale, out=out / "truth")
    write_eye_mesh(region, out / "eye.obj")
    registered = None
    if region.implantation_vertices:
        export_registered(region, out / "eye_skin.obj")
        registered = "eye_skin.obj"
    truth = Strands.from_lashset(lashes, samples=16, appearance=True, params=True)
    write_strands(truth.without_appearance(), out / "strands.json")
    t = truth.to_dict()
    t["lash_model"] = lash_model
    t["look"] = {"skin_tone": list(look.skin_tone), "iris_colour": look.iris_colour}
    t["person"] = person.to_dict()
    if hairs is not None:  # not lashes: in the photos only (culled to the rendered views)
        t["skin_hair"] = {"settings": drawn, **{kind: len(k["points"]) for kind, k in hairs.kinds.items()}}
    atomic_write_text(out / "truth.json", json.dumps(t, separators=(",", ":")) + "\n")
    cap = Capture(root=out, views=view_rows, strands="strands.json", eye_mesh="eye.obj", eye_registered=registered,
                  lights=r.lights, light_target=r.target.tolist(), exposure_scale=float(scale), lash_model=lash_model,
                  look=dataclasses.asdict(look), rig=r.name, seed=int(seed), spp=int(spp), lashes=len(lashes))
    cap.write()
    import shutil

    shutil.rmtree(out / ".work", ignore_errors=True)
    return cap
