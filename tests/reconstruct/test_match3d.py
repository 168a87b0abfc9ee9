import numpy as np
import pytest

from lashgen.reconstruct import grow2d, grow3d, match3d
from lashgen.reconstruct.settings import ReconstructSettings
from tests.reconstruct.helpers import rig_cameras, synthetic_maps

LASH = np.array([[1.0, 3.0, 13.0], [2.0, 9.0, 16.0]])


def _distance_to_segment(p, a, b):
    t = np.clip(((p - a) @ (b - a)) / ((b - a) @ (b - a)), 0, 1)
    return np.linalg.norm(p - (a + t[:, None] * (b - a)), axis=1)


def test_a_straight_lash_seen_by_two_cameras_comes_back_within_0_02_mm():
    s = ReconstructSettings(second_pass_seeds=0.0)
    maps = synthetic_maps(rig_cameras(1024, 768, names=["cam01", "cam02"]), [LASH], settings=s)
    clouds = []
    for i, m in enumerate(maps):
        l2, _ = grow2d.grow_lashes_2d(m, s, index=i)
        zr = match3d.depth_range(m.camera, LASH, 5.0)
        clouds.append(match3d.match_view(i, maps, l2, zr, s)[0])
    cloud = match3d.PointCloud.concat(clouds)
    assert len(cloud) > 50
    d = _distance_to_segment(cloud.points, *LASH)
    assert np.median(d) < 0.02
    axis = (LASH[1] - LASH[0]) / np.linalg.norm(LASH[1] - LASH[0])
    assert np.median(np.degrees(np.arccos(np.abs(cloud.directions @ axis)))) < 3.0
    cloud.confidence = match3d.confidence(cloud.points, cloud.directions, k=s.confidence_k)
    assert np.median(cloud.confidence) > 0.5
    lashes, _ = grow3d.grow_lashes_3d(cloud.subset(cloud.confidence >= s.min_confidence), s)
    longest = max(lashes, key=len)
    assert _distance_to_segment(longest, *LASH).max() < 0.02
    length = np.linalg.norm(np.diff(longest, axis=0), axis=1).sum()
    assert length > 0.8 * np.linalg.norm(LASH[1] - LASH[0])


def test_affinity_is_one_for_aligned_points_and_zero_across():
    d = np.array([0.0, 0.0, 1.0])
    assert match3d.affinity(np.zeros(3), d, np.array([0, 0, 1.0]), d) == pytest.approx(1.0)
    assert match3d.affinity(np.zeros(3), d, np.array([1.0, 0, 0]), d) == pytest.approx(0.0)
    assert match3d.affinity(np.zeros(3), d, np.array([0, 0, 1.0]), -d) == pytest.approx(1.0)  # unsigned


def test_confidence_separates_a_line_from_scattered_points():
    rng = np.random.default_rng([0, 1])
    line = np.stack([np.zeros(200), np.zeros(200), np.linspace(0, 5, 200)], 1)
    noise = rng.uniform(-3, 3, (200, 3)) + [10, 0, 0]
    dirs = np.concatenate([np.tile([0, 0, 1.0], (200, 1)), rng.normal(size=(200, 3))])
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    c = match3d.confidence(np.concatenate([line, noise]), dirs, k=50)
    assert c[:200].min() > 0.9 and np.median(c[200:]) < 0.2


def test_cross_view_support_keeps_points_found_from_two_views_and_drops_a_lone_false_match():
    t = np.linspace(0, 2, 21)[:, None]
    lash = np.array([0.0, 0.0, 0.0]) + t * np.array([0.0, 1.0, 0.0])
    along = np.tile([0.0, 1.0, 0.0], (21, 1))
    # view 0 and view 1 each found the lash (view 1's points 0.02 mm off the line, between view 0's);
    # view 0 also holds a false match 0.5 mm away, which no other view found
    points = np.vstack([lash, lash[:-1] + [0.02, 0.05, 0.0], [[0.5, 1.0, 0.0]]])
    dirs = np.vstack([along, along[:-1], [[0.0, 1.0, 0.0]]])
    view = np.array([0] * 21 + [1] * 20 + [0])
    cloud = match3d.PointCloud(points, dirs, np.ones(len(points)), view, np.full(len(points), np.nan))
    support = match3d.cross_view_support(cloud, radius=0.3, offset=0.05)
    assert (support[:41] == 1).all() and support[41] == 0
    # a point of the same lash whose direction is 45 deg off does not count
    turned = match3d.PointCloud(points[[0, 21]], np.array([[0.0, 1.0, 0.0], [0.0, 0.7071, 0.7071]]), np.ones(2),
                        np.array([0, 1]), np.full(2, np.nan))
    assert (match3d.cross_view_support(turned, radius=0.3, offset=0.05) == 0).all()
