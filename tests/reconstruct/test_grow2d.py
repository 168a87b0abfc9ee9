import numpy as np

from lashgen.camera import Camera, look_at
from lashgen.reconstruct.grow2d import grow_lashes_2d
from lashgen.reconstruct.settings import ReconstructSettings
from tests.reconstruct.helpers import synthetic_maps


def test_a_straight_line_grows_into_one_2d_lash_on_it():
    cam = Camera(1024, 768, 10.0, look_at([0, 0, 100], [0, 0, 0], [0, 1, 0]), name="c")
    line = np.array([[-3.0, -2.0, 0.0], [3.0, 4.0, 0.0]])
    s = ReconstructSettings(second_pass_seeds=0.0)
    (m,) = synthetic_maps([cam], [line], settings=s)
    lashes, counts = grow_lashes_2d(m, s)
    assert counts["kept"] >= 1
    uv, _ = cam.project(line)
    d = uv[1] - uv[0]
    nrm = np.array([-d[1], d[0]]) / np.linalg.norm(d)
    for pl in lashes.polylines():
        along = (pl - uv[0]) @ d / np.linalg.norm(d)
        inner = (along > 3) & (along < np.linalg.norm(d) - 3)  # the blurred end caps aside
        off = np.abs((pl - uv[0]) @ nrm)[inner]
        assert np.median(off) < 0.2 and off.max() < 0.75
    longest = max(np.linalg.norm(np.diff(pl, axis=0), axis=1).sum() for pl in lashes.polylines())
    assert longest > 0.9 * np.linalg.norm(d)
    # with rejection the first pass grows the line once, not once per seed
    assert counts["first_pass"] <= 3


def test_misaligned_lashes_are_discarded():
    cam = Camera(128, 96, 10.0, look_at([0, 0, 100], [0, 0, 0], [0, 1, 0]), name="c")
    s = ReconstructSettings(max_angle_diff_deg=0.0, second_pass_seeds=0.0)
    (m,) = synthetic_maps([cam], [np.array([[-3.0, -2.0, 0.0], [3.0, 4.0, 0.0]])], settings=s)
    lashes, counts = grow_lashes_2d(m, s)
    assert counts["kept"] == 0 and counts["misaligned"] >= 1
