import numpy as np

from lashgen.reconstruct.geometry import ViewMaps, pixel_rays, plane_normals, points_at_depth, sample_map
from tests.reconstruct.helpers import rig_cameras


def test_rays_depths_and_projections_agree_with_the_camera():
    cam = rig_cameras(640, 480, names=["cam02"])[0]
    vm = ViewMaps(cam.name, cam, np.zeros((480, 640), np.float32))
    uv = np.array([[10.0, 20.0], [320.0, 240.0], [600.5, 470.25]])
    p = points_at_depth(cam, uv, np.array([150.0, 180.0, 200.0]))
    for proj in (cam.project(p), vm.project(p)):
        assert np.allclose(proj[0], uv, atol=1e-8) and np.allclose(proj[1], [150, 180, 200])
    r = pixel_rays(cam, uv)
    assert np.allclose(np.cross(r, (p - cam.origin) / np.linalg.norm(p - cam.origin, axis=1)[:, None]), 0, atol=1e-9)
    n = plane_normals(cam, uv[:1], np.array([[1.0, 0.0]]))
    q = points_at_depth(cam, uv[:1] + [[7.0, 0.0]], 170.0)
    assert abs(((q - cam.origin) @ n[0])[0]) < 1e-9  # the image line lies in the plane


def test_map_sampling_is_bilinear_at_pixel_centres_and_zero_outside():
    m = np.arange(12, dtype=np.float32).reshape(3, 4)
    assert sample_map(m, np.array([[0.5, 0.5], [1.5, 0.5], [1.0, 0.5], [2.5, 2.5]])).tolist() == [0, 1, 0.5, 10]
    assert sample_map(m, np.array([[-5.0, 1.0], [100.0, 1.0]])).tolist() == [0, 0]
