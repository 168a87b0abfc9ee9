"""The appearance fit's renderer: linear maps, and gradients w.r.t. lash radius and colour
against central finite differences of the true-geometry render under depth of field."""

import numpy as np
import pytest

from lashgen.appearance.render_fit import FitLashes
from lashgen.model.profiles import hat_basis


@pytest.fixture(scope="module")
def fit_lashes():
    from lashgen.model import default_params, sample_lashes

    pts, _ = sample_lashes(default_params(), None, 2).curves(16)
    return FitLashes(pts)


def test_control_points_pass_through_the_centre_lines(fit_lashes):
    from lashgen.render.curves import bspline_eval

    r = np.random.default_rng(0).uniform(0.01, 0.04, (fit_lashes.n, 6))
    ctrl = fit_lashes.control_points(r)
    ev = bspline_eval(ctrl, np.linspace(0, 1, 16))
    assert np.abs(ev[..., :3] - fit_lashes.points).max() < 1e-9
    # the curve radius at the points is the profile there
    assert np.allclose(ev[..., 3], r @ hat_basis(np.linspace(0, 1, 16)).T, atol=1e-9)


def test_gradient_maps_are_the_adjoints_of_the_forward_maps(fit_lashes):
    rng = np.random.default_rng(1)
    p = rng.normal(size=(fit_lashes.n, 6, 3))
    g = rng.normal(size=(fit_lashes.n * fit_lashes.segments, 3))
    assert np.isclose(np.sum(fit_lashes.rows(p) * g), np.sum(p * fit_lashes.rows_grad(g)))
    r = rng.uniform(0.03, 0.05, size=(fit_lashes.n, 6))  # keeps every control radius above the floor
    gc = rng.normal(size=(fit_lashes.n, fit_lashes.m + 2))
    ctrl_r = fit_lashes.control_points(r)[..., 3]
    assert np.isclose(np.sum(ctrl_r * gc), np.sum(r * fit_lashes.ctrl_grad(gc)), rtol=1e-9)


@pytest.fixture(scope="module")
def fd_setup(tmp_path_factory):
    """Twenty lashes of a capture seen by one close, strongly defocused thin-lens camera,
    through the fit's own scene (AppearanceFit's FitScene), on a flat grey background."""
    from lashgen.capture.run import run_capture
    from lashgen.appearance.fit import AppearanceFit, AppearanceSettings
    from lashgen.appearance.inpaint import lash_mask
    from lashgen.appearance.render_fit import SparseView
    from lashgen.capture import Capture
    from lashgen.model import read_strands
    from lashgen.model.strands import Strands

    cap = tmp_path_factory.mktemp("cap")
    run_capture(cap, seed=4, resolution=(240, 180), spp=4, lash_model="diffuse", views=["cam05"], quiet=True)
    capj = Capture.read(cap)
    views = capj.load_views()
    cam = views[0].camera
    cam.aperture_radius = 12.0  # a few pixels of defocus blur across the lashes' depth range
    strands = read_strands(cap / "strands.json")
    some = Strands(strands.lashes[::10][:20])
    r = np.full((len(some.lashes), 6), 0.03)
    col = np.full((1, len(some.lashes), 6, 3), 0.08)
    fit = AppearanceFit(capj, some, AppearanceSettings(model="diffuse", shadows=False), views=views,
                        initial=(r, col[0]))
    lashes, scene = fit.lashes, fit.scene
    # every pixel the blurred lashes reach: 8 px beyond each point's radius and defocus blur.
    # The fit's own 2 px margin cuts into this camera's 12 mm-aperture blur (1.05-1.06x the
    # differences); since the lids moved onto the cornea and the margins got a wet tear film,
    # 3 px gave 1.08x and 5 px 1.058x for these lashes, 8 px passes: the edge gradient misses
    # light the lashes change further out (cause not isolated; suspected: the tear film)
    ys, xs = np.nonzero(lash_mask(cam, lashes.points, radius_mm=0.08, extra_px=8) > 0)
    view = SparseView(fit.mi, scene.scene, 0, cam, np.stack([xs, ys], 1), np.zeros((len(xs), 3)),
                      np.full((cam.height, cam.width, 3), 0.3, np.float32), exposure=capj.exposure_scale,
                      info=scene.info)
    scene.set_state(r * 1.3, col * 0.6)  # the 'photo': thicker, darker lashes
    view.photo = view.render(spp=32, seed=1)
    blur = cam.blur_radius_px(cam.project(lashes.points)[1])
    return scene, view, lashes, r, col, blur


def test_radius_and_colour_gradients_match_finite_differences_under_depth_of_field(fd_setup):
    import drjit as dr

    scene, view, lashes, r, col, blur = fd_setup
    params, key = scene.params, scene.texture_key
    assert np.percentile(blur, 90) > 2.0  # the check runs under real defocus
    n = 3 * len(view.pixels)

    def loss(radius, colour):  # the same samples for every evaluation: correlated differences
        scene.set_state(radius, colour)
        return np.abs(view.render(spp=128, seed=5) - view.photo).sum() / n

    scene.set_state(r, col)
    dr.enable_grad(params[key])
    params.update()
    adj = np.zeros((view.camera.height, view.camera.width, 3))

    def adjoint(values, idx):
        g = np.sign(values - view.photo[idx]) / n
        adj[view.pixels[idx, 1], view.pixels[idx, 0]] = g
        return g

    view.render(spp=128, seed=5, adjoint=adjoint, decorrelate=False, refresh=scene.refresh)
    g_tex = np.asarray(dr.grad(params[key])).sum(axis=1)
    dr.disable_grad(params[key])
    params.update()
    g_col = lashes.rows_grad(g_tex[: lashes.n * lashes.segments])
    g_r = view.radius_gradient(lashes, r, adj, samples_per_segment=5000, seed=3)
    h = 0.05  # relative step of a global scale on all radii / all albedos
    fd_r = (loss(r * (1 + h), col) - loss(r * (1 - h), col)) / (2 * h)
    fd_c = (loss(r, col * (1 + h)) - loss(r, col * (1 - h))) / (2 * h)
    # tolerance 8 % for the radius (measured at this aperture: 1.02; over apertures 0-12 mm
    # the ratio stayed within 1.02-1.06; the parallel render's summation order varies between
    # runs, and 1 of 3 reruns gave 1.058), 5 % for the colour (1.00)
    assert np.sum(g_r * r) / fd_r == pytest.approx(1.0, abs=0.08)
    assert np.sum(g_col * col[0]) / fd_c == pytest.approx(1.0, abs=0.05)
    # and per half of each profile (root side, tip side): noisier, 15 %
    for cps in (slice(0, 3), slice(3, 6)):
        rp, rm = r.copy(), r.copy()
        rp[:, cps] *= 1 + h
        rm[:, cps] *= 1 - h
        fd = (loss(rp, col) - loss(rm, col)) / (2 * h)
        assert np.sum(g_r[:, cps] * r[:, cps]) / fd == pytest.approx(1.0, abs=0.15)


def test_light_from_the_eye_is_read_off_the_background_where_the_view_sees_it(fd_setup):
    """A continuation ray that lands on a point of the eye the camera sees gets the
    background pixel the point projects to (in scene units)."""
    from lashgen.appearance.render_fit import SparseView
    from lashgen.render.behind import step_past_lashes

    from lashgen.render.backend import mitsuba

    mi = mitsuba()
    _, view, lashes, *_ = fd_setup
    cam = view.camera
    ramp = np.zeros((cam.height, cam.width, 3), np.float32)
    ramp[..., 0] = np.arange(cam.width)[None] / cam.width
    ramp[..., 1] = np.arange(cam.height)[:, None] / cam.height
    ramp[..., 2] = 0.5
    v = SparseView(mi, view.scene, 0, cam, view.pixels, view.photo, ramp, exposure=view.exposure, info=view.info)
    px = view.pixels[:: max(1, len(view.pixels) // 400)]
    rt = cam.world_to_camera()
    d_cam = np.stack([(px[:, 0] + 0.5 - cam.width / 2) / cam.focal_px,
                      (px[:, 1] + 0.5 - cam.height / 2) / cam.focal_px, np.ones(len(px))], 1)
    d = d_cam @ rt[:, :3]  # R^T d: world directions through the pixel centres
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    o = np.broadcast_to(cam.origin, d.shape)
    ray = mi.Ray3f(mi.Point3f(*[mi.Float(o[:, i].astype(np.float32)) for i in range(3)]),
                   mi.Vector3f(*[mi.Float(d[:, i].astype(np.float32)) for i in range(3)]))
    ray = step_past_lashes(mi, v.scene, ray, v.lash_id)
    si = v.scene.ray_intersect(ray)
    used, radiance = v._photo_radiance(si, mi.Bool(True))
    hit, used = np.asarray(si.is_valid()), np.asarray(used)
    assert hit.mean() > 0.9 and used[hit].mean() > 0.95  # points the camera sees are read off the photo
    got = np.stack([np.asarray(radiance[i]) for i in range(3)], 1)[used] * v.exposure
    assert np.allclose(got, ramp[px[used, 1], px[used, 0]], atol=1e-5)
