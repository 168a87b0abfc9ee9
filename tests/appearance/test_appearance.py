"""``lashgen fit-appearance`` end to end on a tiny synthetic capture, and its errors."""

import json
import shutil

import numpy as np
import pytest

from lashgen.cli import main
from lashgen.errors import LashgenError
from lashgen.model import read_strands


@pytest.fixture(scope="module")
def capture(tmp_path_factory):
    from lashgen.capture.run import run_capture

    d = tmp_path_factory.mktemp("cap")
    run_capture(d, seed=2, resolution=(160, 120), spp=4, lash_model="diffuse", views=["cam05", "cam06"],
                backgrounds=True, repeats=True, quiet=True)
    return d


def test_fit_writes_the_same_lashes_with_radius_and_colour(capture, tmp_path):
    out = tmp_path / "fit.json"
    assert main(["fit-appearance", str(capture), "--out", str(out), "--iterations", "3", "--spp", "4",
                 "--edge-samples", "20", "--pixel-fraction", "1", "--quiet"]) == 0
    geo, fit = read_strands(capture / "strands.json"), read_strands(out)
    assert len(fit) == len(geo)
    for a, b in zip(geo.lashes[:20], fit.lashes[:20]):
        assert a.eyelid == b.eyelid and np.allclose(a.points, b.points, atol=1e-5)
        assert b.radius is not None and len(b.radius) == len(b.points) and (b.radius > 0).all()
        assert b.albedo.shape == (len(b.points), 3)
        assert len(b.params["thickness"]) == 6
    report = json.loads((tmp_path / "fit.report.json").read_text())
    assert report["model"] == "diffuse" and len(report["views"]) == 2
    for v in report["views"]:
        assert {"name", "loss", "noise_floor", "pixels", "blur_px_median", "lash_width_px_median"} <= set(v)
    assert len(report["history"]) == 3  # that it fits: test_the_fit_object_steps_... (same seeds before and after)


def test_second_shots_give_the_photos_noise_floor(capture):
    """With a repeat shot per view the floor is the renderer's and the photos' noise in
    quadrature, and the residual is judged against it."""
    from lashgen.appearance.fit import AppearanceSettings, fit_appearance, residual_floor

    assert residual_floor(3.0, 4.0) == pytest.approx(5.0)
    rep = fit_appearance(capture, settings=AppearanceSettings(iterations=0, spp=2), quiet=True).report
    assert rep["floor_kind"] == "renderer and photo"
    for v in rep["views"]:
        assert v["photo_noise_floor"] > 0  # two shots at 4 spp differ
        assert v["floor"] == pytest.approx(np.hypot(v["noise_floor"], v["photo_noise_floor"]))
    assert rep["loss_over_floor"] == pytest.approx(rep["loss"] / rep["floor"])
    assert rep["loss_over_renderer_floor"] == pytest.approx(rep["loss"] / rep["noise_floor"])


def test_hair_model_and_true_backgrounds(capture, tmp_path):
    from lashgen.appearance.fit import AppearanceSettings, fit_appearance

    s = AppearanceSettings(model="hair", iterations=2, spp=4, edge_samples=10, background="true", views=["cam05"])
    r = fit_appearance(capture, settings=s, quiet=True)
    assert r.melanin.shape == (r.radius.shape[0], 6, 2) and r.albedo is None
    assert r.report["views"][0]["name"] == "cam05"
    # pheomelanin follows eumelanin at the set ratio, which moved
    assert np.allclose(r.melanin[..., 1], 0.1 * r.melanin[..., 0])
    assert np.abs(r.melanin[..., 0] - s.init_melanin[0]).max() > 0.01
    s.pheomelanin_ratio = None
    free = fit_appearance(capture, settings=s, quiet=True).melanin
    assert not np.allclose(free[..., 1], 0.1 * free[..., 0])


def test_the_fit_object_steps_evaluates_and_leaves_no_temporary_folders(capture, tmp_path, monkeypatch):
    """AppearanceFit's named steps: each step is one iteration that moves the state and
    lowers the loss on the photos; evaluate/report score the state; nothing stays on disk."""
    import tempfile

    from lashgen.appearance.fit import AppearanceFit, AppearanceSettings

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    s = AppearanceSettings(iterations=4, spp=4, edge_samples=20, pixel_fraction=1.0, shadow_updates=1)
    with AppearanceFit(capture, None, s) as fit:
        start = fit.state.radius.copy()
        fit.evaluate()
        loss_at_start = fit.report()["loss"]
        rows = [fit.step() for _ in range(s.iterations)]
        assert fit.state.iteration == 4 and [r["iteration"] for r in rows] == [0, 1, 2, 3]
        assert not np.allclose(fit.state.radius, start)  # the radii moved from the paper's 0.02 mm
        assert fit.shadow_updates_done == 2  # before the start's evaluation and at iteration 0
        views = fit.evaluate()  # the same render seeds as at the start: the noise cancels
        rep = fit.report()
        res = fit.result()
    assert rep["loss"] < loss_at_start  # it fits the photos
    assert [v["name"] for v in views] == ["cam05", "cam06"]
    assert rep["history"] == rows and rep["loss"] > 0 and np.isfinite(rep["loss_over_floor"])
    assert res.albedo.shape == (res.radius.shape[0], 6, 3)
    assert (res.radius >= s.radius_bounds[0]).all() and (res.radius <= s.radius_bounds[1]).all()
    assert not [p.name for p in tmp_path.iterdir() if p.name.startswith("lashgen-")]


def test_the_fit_renders_the_captures_recorded_look(capture, tmp_path):
    """The hair BSDF's roughness comes from capture.json's look, not from copied constants;
    a capture written before look was recorded gets Look()'s defaults."""
    from lashgen.appearance.fit import AppearanceFit, AppearanceSettings
    from lashgen.render.scene import Look

    def rough(d, cap):
        cap["look"]["lash_longitudinal_roughness"] = 0.41
    s = AppearanceSettings(model="hair", iterations=0, spp=2, views=["cam05"], shadows=False)
    fit = AppearanceFit(broken(capture, tmp_path / "a", rough), None, s)
    assert fit.scene.look.lash_longitudinal_roughness == 0.41 and fit.scene.look.lash_model == "hair"
    assert float(fit.scene.params["lashes.bsdf.longitudinal_roughness"][0]) == pytest.approx(0.41)  # what Mitsuba renders

    def old(d, cap):
        del cap["look"]
    fit = AppearanceFit(broken(capture, tmp_path / "b", old), None, s)
    assert fit.scene.look == Look(lash_model="hair")

    def unknown(d, cap):
        cap["look"]["lash_sheen"] = 1.0
    with pytest.raises(LashgenError, match=r"capture.json: look: unknown field\(s\) lash_sheen"):
        AppearanceFit(broken(capture, tmp_path / "c", unknown), None, s)


def test_the_command_without_options_runs_with_the_settings_defaults_and_options_replace_them():
    from lashgen.appearance.fit import AppearanceSettings
    from lashgen.cli import build_parser
    from lashgen.settings import from_options

    def settings(*options):
        args = build_parser().parse_args(["fit-appearance", "cap", "--out", "f.json", *options])
        return from_options(AppearanceSettings, args, views=args.views, shadows=not args.no_shadows)

    assert settings() == AppearanceSettings()
    s = settings("--iterations", "4", "--model", "hair", "--pixel-fraction", "1")
    assert (s.iterations, s.model, s.pixel_fraction, s.spp) == (4, "hair", 1.0, AppearanceSettings().spp)
    with pytest.raises(LashgenError, match=r"^--spp: 1 is outside the allowed range \[2, 4096\]$"):
        settings("--spp", "1")


def broken(capture, tmp_path, edit):
    d = tmp_path / "c"
    shutil.copytree(capture, d)
    cap = json.loads((d / "capture.json").read_text())
    edit(d, cap)
    (d / "capture.json").write_text(json.dumps(cap))
    return d


def test_bad_captures_give_clear_errors(capture, tmp_path):
    from lashgen.appearance.fit import AppearanceSettings, fit_appearance

    s = AppearanceSettings(iterations=0, spp=2)

    def drop_camera(d, cap):
        for key in ("to_world", "K", "world_to_camera"):
            del cap["views"][0][key]
    with pytest.raises(LashgenError, match=r"views\[0\]: to_world: missing"):
        fit_appearance(broken(capture, tmp_path / "a", drop_camera), settings=s, quiet=True)

    def wrong_size(d, cap):
        cap["views"][1]["width"] = 200
        cap["views"][1]["K"][0][2] = 100
    with pytest.raises(LashgenError, match=r"cam06.exr: image is 160x120 but the view says 200x120"):
        fit_appearance(broken(capture, tmp_path / "b", wrong_size), settings=s, quiet=True)

    def far_strands(d, cap):
        st = json.loads((d / "strands.json").read_text())
        for lash in st["lashes"]:
            lash["points"] = [[p[0] + 500, p[1], p[2]] for p in lash["points"]]
        (d / "strands.json").write_text(json.dumps(st))
    with pytest.raises(LashgenError, match="no lash is inside any view"):
        fit_appearance(broken(capture, tmp_path / "c", far_strands), settings=s, quiet=True)
    def lost_repeat(d, cap):
        (d / cap["views"][0]["image_repeat"]).unlink()
    with pytest.raises(LashgenError, match=r"views\[0\]: image_repeat: .*cam05.repeat.exr not found"):
        fit_appearance(broken(capture, tmp_path / "d", lost_repeat), settings=s, quiet=True)
    with pytest.raises(LashgenError, match="capture file not found"):
        fit_appearance(tmp_path / "nowhere", settings=s, quiet=True)
    with pytest.raises(LashgenError, match=r"model: 'fur' must be one of"):
        AppearanceSettings(model="fur")
    with pytest.raises(LashgenError, match=r"pheomelanin_ratio: -1.0 is outside the allowed range \[0.0, 10.0\]"):
        AppearanceSettings(model="hair", pheomelanin_ratio=-1.0)


def test_opencv_extrinsics_alone_are_enough(capture, tmp_path):
    """A real capture may give only K and world_to_camera: the camera is rebuilt exactly."""
    from lashgen.capture import Capture

    def opencv_only(d, cap):
        for v in cap["views"]:
            del v["to_world"], v["fov"]
    d = broken(capture, tmp_path, opencv_only)
    a = Capture.read(capture).load_views()
    b = Capture.read(d).load_views()
    pts = np.random.default_rng(0).normal(0, 5, (30, 3)) + [0, 2, 11]
    for va, vb in zip(a, b):
        assert np.allclose(va.camera.project(pts)[0], vb.camera.project(pts)[0], atol=1e-6)


def test_lash_shadows_darken_the_inpainted_hole_only():
    """inpainted * S / inpaint(S): outside the hole untouched; inside, a shadow the rim does
    not have darkens the fill by the shadow ratio."""
    from lashgen.appearance.fit import lash_shadow_background

    h, w = 60, 80
    inpainted = np.full((h, w, 3), 0.6, np.float32)
    hole = np.zeros((h, w), np.uint8)
    hole[20:40, 20:60] = 255
    yy, xx = np.mgrid[0:h:2, 0:w:2]
    pixels = np.stack([xx.ravel(), yy.ravel()], 1)
    in_shadow = (yy.ravel() >= 26) & (yy.ravel() < 34) & (xx.ravel() >= 30) & (xx.ravel() < 50)
    without = np.ones(len(pixels))
    with_lashes = np.where(in_shadow, 0.5, 1.0)
    bg = lash_shadow_background(pixels, inpainted, hole, with_lashes, without, stride=2)
    assert np.array_equal(bg[hole == 0], inpainted[hole == 0])
    assert abs(bg[29:31, 38:42].mean() / 0.6 - 0.5) < 0.08  # the shadow's core
    assert bg[hole > 0].max() <= 0.6 + 1e-6  # shadows never brighten


def test_light_off_the_photos_is_the_hair_models_default():
    from lashgen.appearance.fit import AppearanceSettings

    assert AppearanceSettings(model="hair").photo_indirect is True
    assert AppearanceSettings(model="diffuse").photo_indirect is False
    assert AppearanceSettings(model="diffuse", photo_indirect=True).photo_indirect is True


def test_hair_colours_move_with_little_momentum():
    from lashgen.appearance.fit import AppearanceSettings

    assert AppearanceSettings(model="hair").colour_beta1 == 0.5
    assert AppearanceSettings(model="diffuse").colour_beta1 == 0.9
    with pytest.raises(LashgenError, match="colour_beta1"):
        AppearanceSettings(colour_beta1=1.0)


def _adam_on_a_one_sided_slope(beta1):
    """Adam (the fit's schedule: step 0.3 decaying 10x over 30 steps) on a loss that is 20x
    steeper below its minimum at 0 than above it, as a dark lash's loss in log melanin."""
    from lashgen.appearance.fit import Adam

    x, adam = np.array([-2.0]), Adam([(1,)], beta1=beta1)
    for it in range(30):
        grad = np.where(x < 0, -20.0, 1.0)
        (x,) = adam.step([x], [grad], [0.3 * 0.1 ** (it / 29)])
    return abs(float(x[0]))


def test_little_momentum_does_not_overshoot_into_the_flat_side():
    assert _adam_on_a_one_sided_slope(0.9) > 0.5  # carried far past the minimum
    assert _adam_on_a_one_sided_slope(0.5) < 0.1


def test_melanin_levels_pool_each_lid_and_keep_the_split_unique():
    from lashgen.appearance.fit import MelaninLevels

    lid = np.array([0, 0, 0, 1, 1])
    seen = np.array([True, True, False, True, True])
    rng = np.random.default_rng(0)
    log_c = rng.normal(0.5, 0.2, (5, 6, 2))
    lv = MelaninLevels(lid, seen, log_c)
    np.testing.assert_allclose(lv.level[lid][:, None, :] + lv.deviation, log_c)
    g = rng.normal(size=(5, 6, 2))
    g_level, g_dev = lv.gradients(g)
    np.testing.assert_allclose(g_level, [g[:3].sum((0, 1)), g[3:].sum((0, 1))])
    np.testing.assert_allclose(g_dev, g)
    # a new state: the same log c, with the seen lashes' mean deviation moved into the level
    target = lv.level[lid][:, None, :] + lv.deviation + 0.3
    out = lv.set([lv.level, lv.deviation + 0.3], -10.0, 10.0)
    np.testing.assert_allclose(out, target)
    for k in (0, 1):
        np.testing.assert_allclose(lv.deviation[(lid == k) & seen].mean(axis=(0, 1)), 0.0, atol=1e-12)
    np.testing.assert_allclose(lv.level[lid][:, None, :] + lv.deviation, out)
    assert lv.set([lv.level, lv.deviation], -10.0, 0.6).max() <= 0.6  # clipped
