"""A sample depends only on (seed, index): drawn specs, labels and parameters repeat."""

import json
from dataclasses import asdict

import numpy as np
import pytest

from lashgen.image import read_exr, read_png
from lashgen.synth.config import defaults
from lashgen.synth.sample import draw_spec, read_meta, render_spec


def tiny_config():
    cfg = defaults()
    cfg["image"].update(width=96, height=72, spp=2, label_samples=4)
    return cfg


def test_specs_depend_only_on_seed_and_index():
    cfg = tiny_config()
    a, b = draw_spec(cfg, 5, 17), draw_spec(cfg, 5, 17)
    assert asdict(a) == asdict(b)
    others = [draw_spec(cfg, 5, i) for i in range(6)] + [draw_spec(cfg, 6, 17)]
    assert len({json.dumps(asdict(s)["camera"]) for s in others}) == len(others)
    # the draws vary what the issue lists
    looks = {s.look["iris_colour"] for s in [draw_spec(cfg, 0, i) for i in range(30)]}
    assert len(looks) >= 3


def test_specs_respect_the_config_ranges():
    cfg = tiny_config()
    cfg["camera"]["fov"] = [12.0, 12.5]
    cfg["eye"]["fissure_width"] = [25.0, 25.5]
    for i in range(20):
        s = draw_spec(cfg, 1, i)
        assert 12.0 <= s.camera["fov"] <= 12.5
        assert 25.0 <= s.morphology["fissure_width"] <= 25.5


def test_skin_hair_and_lighting_draws_follow_the_config_and_keep_the_earlier_draws():
    cfg = tiny_config()
    specs = [draw_spec(cfg, 3, i) for i in range(40)]
    kinds = [s.light_kind for s in specs]
    assert set(kinds) == {"rig", "environment", "window", "ring"}
    for s in specs:
        lo, hi = cfg["skin"]["wrinkles"]
        assert lo <= s.look["skin_wrinkles"] <= hi and lo <= s.look["skin_wrinkles"] <= hi
        assert cfg["hair"]["brow_density"][0] <= s.hair["brow_density"] <= cfg["hair"]["brow_density"][1]
        types = {light["type"] for light in s.lights}
        assert types == {"rig": {"rectangle", "environment"}, "ring": {"ring", "environment"},
                         "window": {"rectangle", "environment"},
                         "environment": {"procedural_environment"}}[s.light_kind]
    # the new draws come from their own streams: changing their ranges leaves the rest as it was
    other = tiny_config()
    other["lighting"]["kinds"] = {"ring": 1.0}
    other["skin"]["wrinkles"] = [0.9, 1.0]
    for i in range(5):
        a, b = asdict(draw_spec(cfg, 3, i)), asdict(draw_spec(other, 3, i))
        for key in ("params", "morphology", "camera", "lash_seed", "exposure_ev", "render_seed"):
            assert a[key] == b[key], key
        assert b["light_kind"] == "ring" and b["look"]["skin_wrinkles"] >= 0.9


def test_eye_apertures_follow_the_config():
    cfg = tiny_config()
    cfg["eye"].update(open=1.0, half_closed=0.0, open_aperture=[0.9, 0.95])
    opened = [draw_spec(cfg, 2, i).morphology["aperture"] for i in range(12)]
    assert all(0.9 <= a <= 0.95 for a in opened) and len(set(opened)) == 12
    cfg["eye"].update(open=0.0, half_closed=1.0, half_closed_aperture=0.3, half_closed_aperture_sd=0.0)
    assert {draw_spec(cfg, 2, i).morphology["aperture"] for i in range(4)} == {0.3}
    cfg["eye"].update(half_closed=0.0)
    assert {draw_spec(cfg, 2, i).morphology["aperture"] for i in range(4)} == {0.0}


@pytest.fixture(scope="module")
def rendered_twice(tmp_path_factory):
    cfg = tiny_config()
    a, b = tmp_path_factory.mktemp("a"), tmp_path_factory.mktemp("b")
    ra = render_spec(draw_spec(cfg, 3, 4), cfg, a)
    rb = render_spec(draw_spec(cfg, 3, 4), cfg, b)
    return a, b, ra, rb


def test_rerendering_reproduces_labels_and_parameters(rendered_twice):
    a, b, ra, rb = rendered_twice
    for key in ("matte", "instances", "classes"):
        assert np.array_equal(read_png(a / ra[key]), read_png(b / rb[key])), key
    assert np.array_equal(read_exr(a / ra["depth"])["Z"], read_exr(b / rb["depth"])["Z"])
    ma, mb = (read_meta(d / r["meta"]) for d, r in ((a, ra), (b, rb)))
    assert ma["lashes"] == mb["lashes"] and ma["camera"] == mb["camera"]
    # RGB renders use the same sampler seed and are usually bit-identical, but Mitsuba's
    # LLVM renders were seen to differ now and then under CPU load (same statistics, other
    # noise), and the exposure, set from the render's bright end (catchlights), moves with the
    # noise: 135.4 vs 137.6 mean levels once. Labels and parameters, which the issue requires,
    # are exact; the RGB is the same picture up to noise and exposure. Measured on this sample
    # rendered with other render seeds: mean ratio 1.028-1.034, correlation of 4x4-pixel block
    # means 0.90-0.92; against the next sample's picture -0.13
    ia, ib = read_png(a / ra["image"]).astype(float), read_png(b / rb["image"]).astype(float)
    assert abs(ia.mean() / ib.mean() - 1) < 0.06

    def blocks(img, k=4):
        h, w = img.shape[0] // k * k, img.shape[1] // k * k
        return img[:h, :w].mean(axis=2).reshape(h // k, k, w // k, k).mean(axis=(1, 3))

    assert np.corrcoef(blocks(ia).ravel(), blocks(ib).ravel())[0, 1] > 0.75


def test_meta_holds_cameras_keypoints_and_parameters(rendered_twice):
    a, _, ra, _ = rendered_twice
    meta = read_meta(a / ra["meta"])
    assert set(meta["camera"]) >= {"K", "world_to_camera", "to_world", "fov", "aperture_radius", "focus_distance"}
    lash = meta["lashes"][0]
    assert set(lash) >= {"id", "eyelid", "params", "root", "tip", "centerline"}
    assert len(lash["centerline"]["xy"]) == len(lash["centerline"]["visible"]) == 16
    assert set(lash["params"]) >= {"u", "v", "length", "curvature", "yaw", "pitch", "roll", "thickness"}
    inst = read_png(a / ra["instances"])
    assert inst.dtype == np.uint16 and inst.max() <= len(meta["lashes"])


def test_meta_holds_the_eye_keypoints_and_they_measure_the_drawn_lid_covers(rendered_twice):
    """The meta's eye labels (pupil centre, limbus, posterior lid margins in pixels) give back
    the lid-cornea overlap the sample's person was drawn with, read in the image."""
    from lashgen.eye import Morphology
    from lashgen.synth.sample import lid_covers

    a, _, ra, _ = rendered_twice
    meta = read_meta(a / ra["meta"])
    eye = {k: np.asarray(v) for k, v in meta["eye"].items()}
    assert eye["pupil_centre"].shape == (1, 2) and eye["limbus"].shape[1] == 2
    assert eye["upper_margin_posterior"].shape == eye["lower_margin_posterior"].shape
    m = Morphology.from_dict(meta["spec"]["morphology"])
    up, lo = lid_covers(eye, m.cornea_half_height)
    if m.aperture == 1.0:
        assert up == pytest.approx(m.upper_cover, abs=0.4) and lo == pytest.approx(m.lower_lid_cover, abs=0.4)
    # the pupil centre lies inside the limbus in the image
    lim = eye["limbus"]
    assert lim[:, 0].min() < eye["pupil_centre"][0, 0] < lim[:, 0].max()
    assert lim[:, 1].min() < eye["pupil_centre"][0, 1] < lim[:, 1].max()


def _hair_parts(spec):
    from lashgen.eye import Morphology, build_eye_region
    from lashgen.model import sample_lashes
    from lashgen.model.params import LashSetParams
    from lashgen.synth.sample import _skin_hairs

    eye = build_eye_region(Morphology.from_dict(spec.morphology))
    lashes = sample_lashes(LashSetParams.from_dict(spec.params), eye, spec.lash_seed)
    return (_skin_hairs(spec, eye, lashes, cull=False), _skin_hairs(spec, eye, lashes, vellus_min_pixels=0),
            _skin_hairs(spec, eye, lashes))


def test_culling_keeps_what_the_camera_sees_and_an_in_frame_brow_as_it_was():
    from lashgen.camera import Camera, in_frustum

    cfg = tiny_config()
    spec = draw_spec(cfg, 0, 2)  # seed 0's sample 2: every brow hair has a point in the frame
    full, cut, lod = _hair_parts(spec)
    cam = Camera.from_dict(spec.camera)
    # this tiny image's pixels are ~0.4 mm at the eye: it resolves no vellus hair, so it gets none
    assert len(lod.kinds["vellus"]["points"]) == 0 and len(full.kinds["vellus"]["points"]) > 50
    assert np.array_equal(lod.kinds["brow"]["points"], cut.kinds["brow"]["points"])
    assert in_frustum(full.kinds["brow"]["points"], **cam.view()).any(axis=1).all()
    for key in ("points", "radii", "melanin"):
        assert np.array_equal(cut.kinds["brow"][key], full.kinds["brow"][key])
    # vellus hair below the frame goes; every hair with a point in the frame stays, unchanged
    pts = full.kinds["vellus"]["points"]
    kept = {p.tobytes() for p in cut.kinds["vellus"]["points"]}
    in_frame = in_frustum(pts, **cam.view()).any(axis=1)
    is_kept = np.array([p.tobytes() in kept for p in pts])
    assert (is_kept >= in_frame).all() and len(kept) == is_kept.sum() < len(pts)
    assert np.array_equal(full.kinds["vellus"]["radii"][is_kept], cut.kinds["vellus"]["radii"])
    assert np.array_equal(full.kinds["vellus"]["melanin"][is_kept], cut.kinds["vellus"]["melanin"])


def test_skin_hairs_stay_out_of_the_labels(tmp_path):
    """A sample rendered with and without its brows and vellus hair: the hairs are in the
    image's depth but never in the matte, the instances or the classes."""
    cfg = tiny_config()
    spec = draw_spec(cfg, 0, 4)
    bare = draw_spec(cfg, 0, 4)
    bare.hair = None
    rows = {name: (render_spec(s, cfg, tmp_path / name), tmp_path / name) for name, s in (("hair", spec),
                                                                                           ("bare", bare))}
    lab = {name: {k: read_png(d / r[k]) for k in ("matte", "instances", "classes")} | {"depth": read_exr(d / r["depth"])["Z"]}
           for name, (r, d) in rows.items()}
    hair_px = np.abs(lab["hair"]["depth"] - lab["bare"]["depth"]) > 1e-3  # a ray met a hair first
    assert hair_px.sum() > 20
    # no label where the hair-free sample has none; elsewhere a hair may only hide a lash
    # (on this sample none does: its labels were measured equal to the hair-free ones)
    for key in ("matte", "instances", "classes"):
        assert (lab["hair"][key][lab["bare"][key] == 0] == 0).all(), key
    m_hair, m_bare = (lab[n]["matte"].astype(float) / 65535 for n in ("hair", "bare"))
    assert np.abs(m_hair - m_bare)[~hair_px].mean() < 0.01 and m_hair.sum() <= 1.01 * m_bare.sum()
    assert set(np.unique(lab["hair"]["instances"])) <= set(np.unique(lab["bare"]["instances"])) | {0}


def test_the_photo_steps_change_the_image_and_no_label(tmp_path):
    """The same sample with every photo step on and with none: labels and meta identical, the
    image its degraded self (the steps drawn from their own stream, synth.photo)."""
    plain = tiny_config()
    plain["photo"].update({k: 0.0 for k in plain["photo"] if k.startswith("p_")})
    every = tiny_config()
    every["photo"].update({k: 1.0 for k in every["photo"] if k.startswith("p_")}, p_motion=0.0)
    a, b = tmp_path / "plain", tmp_path / "every"
    ra = render_spec(draw_spec(plain, 3, 1), plain, a)
    rb = render_spec(draw_spec(every, 3, 1), every, b)
    for key in ("matte", "instances", "classes"):
        assert np.array_equal(read_png(a / ra[key]), read_png(b / rb[key])), key
    assert read_meta(a / ra["meta"])["lashes"] == read_meta(b / rb["meta"])["lashes"]
    ia, ib = read_png(a / ra["image"]).astype(float), read_png(b / rb["image"]).astype(float)
    assert ia.shape == ib.shape
    # defocus, resizing and JPEG remove fine detail: less energy in the neighbour differences
    assert np.abs(np.diff(ib, axis=1)).mean() < 0.8 * np.abs(np.diff(ia, axis=1)).mean()
    assert np.abs(ia - ib).mean() > 2


def test_cosmetics_and_stray_hair_follow_the_config_on_their_own_streams():
    from lashgen.model import sample_lashes
    from lashgen.model.params import LashSetParams
    from lashgen.synth.sample import apply_cosmetics

    cfg = tiny_config()
    specs = [draw_spec(cfg, 7, i) for i in range(60)]
    kinds = [s.cosmetics["kind"] if s.cosmetics else "natural" for s in specs]
    assert 8 <= kinds.count("mascara") <= 30 and "natural" in kinds  # 30 % mascara by default
    assert 6 <= sum(s.stray is not None for s in specs) <= 30      # 30 % with stray hair
    for s in specs:
        c = s.params["upper"].get("clumping", 0.0)
        assert 0.0 <= c <= 0.9 and c == s.params["lower"].get("clumping", 0.0)
        if s.cosmetics and s.cosmetics["kind"] == "mascara":
            assert c >= 0.3
    # every other draw of a sample is what it was without them (their own streams)
    off = tiny_config()
    off["lashes"].update(mascara=0.0, extensions=0.0, light=0.0, clumping=[0.0, 0.0])
    off["hair"]["stray"] = 0.0
    for i in range(5):
        a, b = asdict(draw_spec(cfg, 7, i)), asdict(draw_spec(off, 7, i))
        for key in ("morphology", "camera", "lights", "look", "lash_seed", "render_seed", "hair"):
            assert a[key] == b[key], key
    # mascara: thicker and darker lashes, the natural ones left as sampled
    spec = next(s for s in specs if s.cosmetics and s.cosmetics["kind"] == "mascara")
    natural = sample_lashes(LashSetParams.from_dict(spec.params), None, spec.lash_seed)
    before = natural.thickness.copy()
    made_up = apply_cosmetics(natural, spec.cosmetics)
    np.testing.assert_array_equal(natural.thickness, before)
    np.testing.assert_allclose(made_up.thickness, before * spec.cosmetics["thickness"])
    assert (made_up.melanin[..., 0] > natural.melanin[..., 0] + 1.9).all()


def test_makeup_follows_the_config_on_its_own_stream_and_stays_out_of_the_labels(tmp_path):
    cfg = tiny_config()
    specs = [draw_spec(cfg, 7, i) for i in range(60)]
    made_up = [s.look["makeup"] for s in specs]
    assert 5 <= sum(bool(m and "eyeliner" in m) for m in made_up) <= 22  # 20 % eyeliner by default
    assert 5 <= sum(bool(m and "eyeshadow" in m) for m in made_up) <= 22
    assert 1 <= sum(bool(m and "freckles" in m) for m in made_up) <= 14
    off = tiny_config()
    off["makeup"].update(eyeliner=0.0, eyeshadow=0.0, freckles=0.0)
    for i in range(5):
        a, b = asdict(draw_spec(cfg, 7, i)), asdict(draw_spec(off, 7, i))
        assert b["look"]["makeup"] is None
        a["look"].pop("makeup"), b["look"].pop("makeup")
        assert a == b  # every other draw is what it was without make-up
    # a sample with and without its make-up: the same labels, another image
    i = next(k for k, m in enumerate(made_up) if m and "eyeliner" in m)
    ra = render_spec(draw_spec(cfg, 7, i), cfg, tmp_path / "a")
    rb = render_spec(draw_spec(off, 7, i), off, tmp_path / "b")
    for key in ("matte", "instances", "classes"):
        assert np.array_equal(read_png(tmp_path / "a" / ra[key]), read_png(tmp_path / "b" / rb[key])), key
    assert not np.array_equal(read_png(tmp_path / "a" / ra["image"]), read_png(tmp_path / "b" / rb["image"]))


def test_a_fringe_follows_the_config_on_its_own_stream_and_stays_out_of_the_labels(tmp_path):
    cfg = tiny_config()
    specs = [draw_spec(cfg, 7, i) for i in range(60)]
    assert 3 <= sum(s.fringe is not None for s in specs) <= 18  # 15 % by default
    off = tiny_config()
    off["hair"]["fringe"] = 0.0
    for i in range(5):
        a, b = asdict(draw_spec(cfg, 7, i)), asdict(draw_spec(off, 7, i))
        a.pop("fringe"), b.pop("fringe")
        assert a == b
    # a low fringe over the lashes: it hides some, and adds no label where there was none (but
    # the label rays' noise: stepping through a hair draws other random numbers)
    cfg["image"]["label_samples"] = 64
    spec = draw_spec(cfg, 7, 0)
    spec.fringe = {"hairs": 400, "hem": 0.0, "slant": 10.0, "eumelanin": 6.0, "pheomelanin": 0.5, "seed": 1}
    bare = draw_spec(cfg, 7, 0)
    bare.fringe = None
    ra, rb = render_spec(spec, cfg, tmp_path / "a"), render_spec(bare, cfg, tmp_path / "b")
    depth_a, depth_b = read_exr(tmp_path / "a" / ra["depth"])["Z"], read_exr(tmp_path / "b" / rb["depth"])["Z"]
    assert (np.abs(depth_a - depth_b) > 1e-3).mean() > 0.05  # the fringe is in the picture
    la, lb = (read_png(d / r["matte"]).astype(float) / 65535 for d, r in ((tmp_path / "a", ra), (tmp_path / "b", rb)))
    assert la[lb == 0].max() < 0.15 and la.sum() < lb.sum()
