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


def test_curve_file_holds_one_point_per_line_and_a_blank_line_between_curves():
    ctrl = np.random.default_rng(1).normal(size=(3, 5, 4))
    text = curve_file_text(ctrl)
    blocks = text.strip("\n").split("\n\n")
    assert len(blocks) == 3
    back = np.array([[[float(v) for v in line.split()] for line in b.splitlines()] for b in blocks])
    assert np.allclose(back, ctrl, rtol=1e-5, atol=1e-6)  # x y z radius, 6 significant digits


def test_curve_file_text_matches_a_line_per_point_formatting():
    # the one-operation formatting writes exactly what formatting each line in Python did
    ctrl = np.random.default_rng(2).normal(size=(4, 6, 4)) * [10, 10, 10, 0.05]
    ctrl[0, 0] = [1e-9, 123456789.0, -0.0, 1e-4]
    expected = "".join("".join(f"{x:.7g} {y:.7g} {z:.7g} {r:.6g}\n" for x, y, z, r in c) + "\n" for c in ctrl)
    assert curve_file_text(ctrl) == expected
    assert curve_file_text(ctrl[:0]) == "\n"
