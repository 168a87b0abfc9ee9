"""The numpy camera model agrees with Mitsuba's sensors."""

import numpy as np
import pytest

from lashgen.camera import Camera, frustum_distances, in_frustum, look_at


def test_intrinsics_and_extrinsics_reproduce_project():
    cam = Camera(640, 480, 14.0, look_at([10, 5, 170], [0, 1.5, 11], [0, 1, 0]), 1.0, 160.0)
    rng = np.random.default_rng(0)
    pts = rng.normal(0, 8, (50, 3)) + [0, 0, 10]
    uv, z = cam.project(pts)
    rt = cam.world_to_camera()
    c = pts @ rt[:, :3].T + rt[:, 3]
    h = c @ cam.intrinsics().T
    assert np.allclose(h[:, :2] / h[:, 2:], uv) and np.allclose(c[:, 2], z)
    assert np.allclose(rt[:, :3] @ rt[:, :3].T, np.eye(3))
    # the target projects to the image centre, in front of the camera
    uv0, z0 = cam.project(np.array([0, 1.5, 11.0]))
    assert np.allclose(uv0, [320, 240]) and z0 > 0


def test_projection_matches_mitsuba_renders(mi):
    """A small bright sphere appears where Camera.project puts its centre."""
    cam = Camera(160, 120, 20.0, look_at([8, -4, 100], [0, 0, 0], [0, 1, 0]))
    for centre in ([5.0, 3.0, 0.0], [-6.0, -2.0, 4.0]):
        scene = mi.load_dict({
            "type": "scene", "integrator": {"type": "path", "max_depth": 2},
            "sensor": {"type": "perspective", "fov": cam.fov, "to_world": mi.ScalarTransform4f(cam.to_world.tolist()),
                       "film": {"type": "hdrfilm", "width": 160, "height": 120, "rfilter": {"type": "box"}},
                       "sampler": {"type": "independent", "sample_count": 16}},
            "ball": {"type": "sphere", "center": centre, "radius": 0.6,
                     "emitter": {"type": "area", "radiance": {"type": "rgb", "value": [1, 1, 1]}}}})
        img = np.asarray(mi.render(scene))[..., 0]
        ys, xs = np.nonzero(img > 0.05)
        w = img[ys, xs]
        centroid = np.array([(xs + 0.5) @ w / w.sum(), (ys + 0.5) @ w / w.sum()])
        uv, _ = cam.project(np.array(centre))
        assert np.allclose(centroid, uv, atol=0.3)


def test_blur_radius_grows_away_from_focus():
    cam = Camera(640, 480, 14.0, look_at([0, 0, 170], [0, 0, 0], [0, 1, 0]), 1.5, 170.0)
    r = cam.blur_radius_px(np.array([170.0, 165.0, 160.0, 180.0]))
    assert r[0] == pytest.approx(0.0) and r[2] > r[1] > 0 and r[3] > 0


def test_frustum_agrees_with_projection_and_grows_by_the_margin():
    cam = Camera(320, 240, 14.0, look_at([10, 5, 180], [0, 2, 0], [0.1, 1, 0]))
    rng = np.random.default_rng(0)
    pts = rng.uniform([-40, -40, -50], [40, 40, 250], (20000, 3))
    uv, z = cam.project(pts)
    inside = (z > 0) & (uv >= 0).all(axis=1) & (uv[:, 0] <= 320) & (uv[:, 1] <= 240)
    assert 500 < inside.sum() < len(pts) - 500
    assert np.array_equal(in_frustum(pts, **cam.view()), inside)
    # a ball reaches into the view iff its centre lies within its radius of the frustum, whose
    # surface is the rays through the image's edges (sampled densely below)
    d = frustum_distances(pts, **cam.view())
    assert (d[inside] <= 0).all() and (d[~inside].max(axis=1) > 0).all()
    margin = 3.0
    grown = in_frustum(pts, margin, **cam.view())
    assert (grown >= inside).all()
    t = np.linspace(0, 1, 200)
    edge_px = np.concatenate([np.stack([t * 320, 0 * t], 1), np.stack([t * 320, 0 * t + 240], 1),
                              np.stack([0 * t, t * 240], 1), np.stack([0 * t + 320, t * 240], 1)])
    f = cam.focal_px
    rays = np.stack([-(edge_px[:, 0] - 160) / f, -(edge_px[:, 1] - 120) / f, np.ones(len(edge_px))], 1)
    rays = rays @ cam.to_world[:3, :3].T
    rays /= np.linalg.norm(rays, axis=1, keepdims=True)
    # kept balls that miss the view lie near its edges (outside two side planes): the
    # side planes meet at about 90 deg, so such a centre is at most sqrt(2) margins off
    near = ~inside & grown & (z > 0)
    v = pts[near] - cam.origin
    along = np.clip(v @ rays.T, 0, None)
    gap = np.linalg.norm(v[:, None] - along[..., None] * rays[None], axis=-1).min(axis=1)
    assert near.sum() > 100 and gap.max() <= np.sqrt(2) * margin and np.mean(gap <= margin) > 0.95
    far = np.flatnonzero(~grown & (pts[:, 2] < 150))[:1000]  # in front of the camera, beyond the margin
    v = pts[far] - cam.origin
    along = np.clip(v @ rays.T, 0, None)
    assert (np.linalg.norm(v[:, None] - along[..., None] * rays[None], axis=-1).min(axis=1) > margin - 1e-6).all()


def test_frustum_rejects_bad_cameras():
    view = dict(origin=[0, 0, 100], target=[0, 0, 0], up=[0, 1, 0], fov=14.0, aspect=4 / 3)
    with pytest.raises(ValueError, match="fov"):
        in_frustum(np.zeros((1, 3)), **{**view, "fov": 190.0})
    with pytest.raises(ValueError, match="aspect"):
        in_frustum(np.zeros((1, 3)), **{**view, "aspect": 0.0})
    with pytest.raises(ValueError, match="shape"):
        in_frustum(np.zeros((4, 2)), **view)
    assert in_frustum(np.zeros((1, 3)), **view).all() and not in_frustum(np.array([[0, 0, 120.0]]), **view).any()
