"""Labels agree with the image: matte vs RGB, instance ids vs projected centre lines,
keypoints on lash pixels, depth vs geometry."""

import numpy as np
import pytest
from scipy.ndimage import binary_dilation

from lashgen.render.labels import label_pass, point_visibility
from lashgen.render.scene import LASH_SAMPLES, Look, build_scene


@pytest.fixture(scope="module")
def sharp_scene(mi, eye, lashes, studio, tmp_path_factory):
    cam = studio.cameras_at(400, 300)[0]
    cam.aperture_radius = 0.0
    scene, info = build_scene(mi, eye, lashes, [cam], studio.lights, Look(), spp=4, target=studio.target,
                              workdir=str(tmp_path_factory.mktemp("sharp")))
    return scene, info, cam


@pytest.fixture(scope="module")
def sharp(mi, sharp_scene, lashes):
    scene, info, cam = sharp_scene
    lab = label_pass(mi, scene, info, cam, subsamples=16)
    pts, _ = lashes.curves(LASH_SAMPLES)
    vis, uv, depth = point_visibility(mi, scene, info, cam, pts)
    return lab, vis, uv, depth


def neighbourhood(img, uv, r=1):
    x, y = np.floor(uv[..., 0]).astype(int), np.floor(uv[..., 1]).astype(int)
    h, w = img.shape
    out = []
    for dy in range(-r, r + 1):
        for dx in range(-r, r + 1):
            out.append(img[np.clip(y + dy, 0, h - 1), np.clip(x + dx, 0, w - 1)])
    return np.stack(out, axis=-1)


def test_matte_agrees_with_the_rgb_render(mi, eye, lashes, studio, tmp_path):
    """White lashes over the same scene without lashes: where the image gets brighter a
    lash must be in the matte, and where the matte is solid the image must change.

    Both images come from one built scene (the lash-free one with every lash radius set to
    ~0), rendered with the same seed, so every sample path that misses the lashes is the
    same in both and their 64-spp noise cancels off the lashes. (This test once built a
    second scene, and failed now and then under load: Mitsuba's parallel vertex-normal sum
    differed in the last bit from build to build, so the second scene rendered partly other
    noise, 0.968 instead of 0.996 near the matte. The builder now computes the normals
    itself in a fixed order: ``test_two_builds_of_one_scene_have_identical_normals``.)"""
    white = lashes.subset(np.ones(len(lashes), bool))
    white.albedo[:] = 0.95
    cam = studio.cameras_at(200, 150)[0]
    scene, info = build_scene(mi, eye, white, [cam], studio.lights, Look(lash_model="diffuse"), spp=64,
                              target=studio.target, workdir=str(tmp_path))
    alpha = label_pass(mi, scene, info, cam, subsamples=64).alpha
    a = np.asarray(mi.render(scene, seed=3)).mean(axis=2)
    params = mi.traverse(scene)
    ctrl = np.asarray(params["lashes.control_points"]).reshape(-1, 4).copy()
    ctrl[:, 3] = 1e-7  # mm: no ray hits the lashes any more
    params["lashes.control_points"] = mi.Float(ctrl.ravel().astype(np.float32))
    params.update()
    b = np.asarray(mi.render(scene, seed=3)).mean(axis=2)
    scale = np.percentile(b, 99)
    brighter = (a - b) / scale > 0.08
    assert brighter.sum() > 200
    # visible lashes are in the matte: a brighter pixel has matte coverage in it or next to it
    # (white lashes also light the skin right beside them)
    near_matte = binary_dilation(alpha > 0)
    assert near_matte[brighter].mean() > 0.98
    assert (alpha[brighter] > 0).mean() > 0.93
    solid = (alpha > 0.5) & (b < 0.5 * scale)  # solid lash over a darker background (not sclera)
    assert solid.sum() > 50
    assert (np.abs(a - b)[solid] / scale > 0.03).mean() > 0.95  # and matte lashes are visible
    # coverage agrees in amount, not just in support
    assert alpha[brighter].mean() > 0.3


def test_matte_is_fractional(small_scene, mi):
    scene, info, cam = small_scene
    alpha = label_pass(mi, scene, info, cam, subsamples=16).alpha
    vals = np.unique(alpha)
    assert alpha.min() == 0 and 0 < alpha.max() <= 1
    assert len(vals) > 8  # not a thresholded mask


def test_instance_ids_follow_the_projected_centre_lines(sharp, lashes):
    lab, vis, uv, _ = sharp
    ids = np.arange(1, len(lashes) + 1)[:, None] * np.ones(LASH_SAMPLES, int)
    sel = vis.copy()
    sel[:, :4] = False  # the dense root region is shared by neighbours
    hood = neighbourhood(lab.instances, uv[sel])
    own = (hood == ids[sel][:, None]).any(axis=1)
    assert sel.sum() > 1000
    assert own.mean() > 0.95
    centre = lab.instances[np.floor(uv[sel][:, 1]).astype(int), np.floor(uv[sel][:, 0]).astype(int)]
    assert (centre == ids[sel]).mean() > 0.6
    # classes follow the lash's eyelid
    cls = lab.classes[lab.instances > 0]
    lid = lashes.eyelid[lab.instances[lab.instances > 0].astype(int) - 1] + 1
    assert np.array_equal(cls, lid)


def test_keypoints_land_on_lash_pixels(sharp, lashes):
    lab, vis, uv, _ = sharp
    for j in (0, LASH_SAMPLES - 1):  # roots and tips
        sel = vis[:, j]
        assert sel.mean() > 0.5
        hood = neighbourhood(lab.alpha, uv[sel, j])
        assert (hood.max(axis=1) > 0).mean() > 0.97


def test_hidden_points_are_not_visible(mi, sharp, sharp_scene, eye):
    """Points behind the eye region are flagged invisible (the eyeball's centre and points
    behind it, seen through the cornea and the lids), points just in front of it visible,
    and no visible centre-line point projects outside the image."""
    lab, vis, uv, depth = sharp
    assert not (vis & ~inside_image(uv)).any()
    assert vis.mean() > 0.8
    scene, info, cam = sharp_scene
    centre = np.asarray(eye.eyeball_center, float)
    towards = (cam.origin - centre) / np.linalg.norm(cam.origin - centre)
    # on the line from the camera through the eyeball's centre: behind the cornea's surface ...
    behind = centre[None] - towards[None] * np.array([[0.0], [3.0], [8.0]])
    # ... and in front of it, between the cornea and the camera
    front = centre[None] + towards[None] * (eye.eyeball_radius + np.array([[3.0], [10.0]]))
    vis_b, uv_b, _ = point_visibility(mi, scene, info, cam, behind)
    vis_f, _, _ = point_visibility(mi, scene, info, cam, front)
    assert inside_image(uv_b).all() and not vis_b.any()
    assert vis_f.all()


def inside_image(uv, w=400, h=300):
    return (uv[..., 0] >= 0) & (uv[..., 0] < w) & (uv[..., 1] >= 0) & (uv[..., 1] < h)


def test_depth_matches_the_geometry(sharp, lashes):
    lab, vis, uv, depth = sharp
    ids = np.arange(1, len(lashes) + 1)[:, None] * np.ones(LASH_SAMPLES, int)
    x, y = np.floor(uv[..., 0]).astype(int), np.floor(uv[..., 1]).astype(int)
    ok = vis & (lab.instances[np.clip(y, 0, 299), np.clip(x, 0, 399)] == ids) & (lab.alpha[np.clip(y, 0, 299),
                                                                                      np.clip(x, 0, 399)] > 0.5)
    assert ok.sum() > 50
    d = lab.depth[y[ok], x[ok]]
    assert np.median(np.abs(d - depth[ok])) < 0.1  # mm


def test_point_visibility_of_any_point_count_reuses_one_kernel(mi, eye, lashes, studio, tmp_path):
    """Keypoint visibility of another number of points (another sample's lash count) runs
    the kernels already compiled: the points reach drjit as aligned per-axis buffers, so
    neither their count nor their memory's alignment is compiled in (render.labels._vector3)."""
    import drjit as dr

    cam = studio.cameras_at(64, 48)[0]
    scene, info = build_scene(mi, eye, lashes, [cam], studio.lights, Look(), spp=1, target=studio.target,
                              workdir=str(tmp_path))
    pts, _ = lashes.curves(LASH_SAMPLES)
    first, _, _ = point_visibility(mi, scene, info, cam, pts)
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    try:
        dr.kernel_history()  # clear it
        again, _, _ = point_visibility(mi, scene, info, cam, pts[: len(pts) // 2 + 3])
        jit = [k for k in dr.kernel_history() if k["type"] == dr.KernelType.JIT]
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, False)
    assert jit and all(k["cache_hit"] for k in jit)
    assert np.array_equal(again, first[: len(pts) // 2 + 3])
