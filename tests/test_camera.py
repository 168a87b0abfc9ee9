"""The numpy camera model agrees with Mitsuba's sensors."""

import numpy as np
import pytest

from lashgen.camera import Camera, look_at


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
