import numpy as np

from lashgen.render.curves import bspline_eval, control_points, curve_file_text


def test_bspline_control_points_reproduce_the_polyline():
    rng = np.random.default_rng(0)
    t = np.linspace(0, 1, 16)
    pts = np.stack([np.sin(3 * t), t ** 2, 5 * t], axis=-1)[None] + rng.normal(0, 0.01, (3, 16, 3))
    radii = np.tile(np.linspace(0.035, 0.008, 16), (3, 1))
    ctrl = control_points(pts, radii)
    assert ctrl.shape == (3, 18, 4)
    ev = bspline_eval(ctrl, t)
    assert np.abs(ev[..., :3] - pts).max() < 1e-10 and np.abs(ev[..., 3] - radii).max() < 1e-10


def test_curve_file_layout():
    ctrl = np.zeros((2, 5, 4))
    lines = curve_file_text(ctrl).split("\n")
    assert lines[5] == "" and len([x for x in lines if x]) == 10
