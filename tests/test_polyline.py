import numpy as np
import pytest

from lashgen.polyline import arc_length, densify, resample


def test_arc_length_of_a_right_angle():
    assert np.allclose(arc_length([[0, 0, 0], [3, 0, 0], [3, 4, 0]]), [0, 3, 7])


def test_resample_spaces_points_evenly_along_a_bent_line():
    pts = np.array([[0, 0, 0], [1, 0, 0], [1, 3, 0.0]])  # unequal segments: 1 and 3
    out, t = resample(pts, 9)
    steps = np.linalg.norm(np.diff(out, axis=0), axis=1)
    assert np.allclose(steps, 0.5)  # total 4 over 8 steps
    assert np.allclose(out[[0, -1]], pts[[0, -1]])
    assert np.allclose(out[2], [1, 0, 0]) and t[2] == pytest.approx(0.5)  # the corner is vertex 1 of 0..2


def test_resample_keeps_points_on_a_circle():
    a = np.linspace(0, np.pi / 2, 400)
    arc = np.stack([np.cos(a), np.sin(a)], axis=1)
    out, _ = resample(arc, 7)
    assert np.allclose(np.linalg.norm(out, axis=1), 1.0, atol=1e-5)
    assert np.allclose(np.diff(np.arctan2(out[:, 1], out[:, 0])), np.pi / 12, atol=1e-4)


def test_resample_of_coincident_points_and_bad_counts():
    out, t = resample(np.ones((3, 3)), 4)
    assert np.allclose(out, 1) and np.allclose(t, 0)
    with pytest.raises(ValueError, match="count"):
        resample(np.zeros((2, 3)), 0)
    with pytest.raises(ValueError, match="shape"):
        resample(np.zeros(3), 2)


def test_densify_spacing_and_ends():
    line = np.array([[0, 0, 0], [1.0, 0, 0]])
    d = densify(line, 0.3)  # ceil(1 / 0.3) + 1 = 5 points, 0.25 apart
    assert len(d) == 5 and np.allclose(np.diff(d[:, 0]), 0.25)
    assert len(densify(line, 5.0)) == 2
    assert np.allclose(densify(np.zeros((3, 3)), 0.1), 0) and len(densify(np.zeros((3, 3)), 0.1)) == 1
