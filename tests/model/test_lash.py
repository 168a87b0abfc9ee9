"""Single-lash arc geometry: arc length, curvature sign and plane, angle conventions."""

import numpy as np
import pytest

from lashgen.model.lash import along_lash, arc_local, arc_yz, lash_curves, root_rotation


def polyline_length(points):
    return np.linalg.norm(np.diff(points, axis=-2), axis=-1).sum(axis=-1)


def identity_frames(n):
    return np.repeat(np.eye(3)[None], n, axis=0)


def test_arc_length_equals_length():
    length = np.array([3.0, 7.5, 10.0, 5.0])
    curvature = np.array([0.0, 6.0, 20.0, -15.0])  # deg/mm
    pts, _ = arc_local(length, curvature, 2001)
    # a fine polyline underestimates an arc by O(h^2): 2000 segments -> < 1e-6 relative
    assert np.allclose(polyline_length(pts), length, rtol=1e-6)


def test_arc_total_turning_and_unit_tangents():
    length, curvature = np.array([8.0]), np.array([10.0])
    pts, tan = arc_local(length, curvature, 50)
    assert np.allclose(np.linalg.norm(tan, axis=-1), 1.0)
    turn = np.degrees(np.arccos(np.clip(tan[0, 0] @ tan[0, -1], -1, 1)))
    assert turn == pytest.approx(80.0, abs=1e-9)  # 10 deg/mm x 8 mm
    # tangents are the derivative of the points
    d = np.diff(pts[0], axis=0)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    mid = (tan[0, 1:] + tan[0, :-1]) / 2
    mid /= np.linalg.norm(mid, axis=1, keepdims=True)
    assert np.allclose(d, mid, atol=1e-6)


def test_zero_curvature_is_straight_along_bz():
    pts, tan = arc_local(np.array([5.0]), np.array([0.0]), 11)
    assert np.allclose(pts[0], np.column_stack([np.zeros(11), np.zeros(11), np.linspace(0, 5, 11)]))
    assert np.allclose(tan[0], [0, 0, 1])


def test_curvature_sign_and_plane():
    pts, _ = arc_local(np.array([6.0, 6.0]), np.array([8.0, -8.0]), 30)
    assert (pts[0, 1:, 1] > 0).all()  # positive curvature curls towards +b_y
    assert (pts[1, 1:, 1] < 0).all()
    assert np.allclose(pts[..., 0], 0.0)  # the arc lies in the b_y-b_z plane
    # constant curvature: every point is at radius 1/kappa from the centre (0, 1/k, 0)
    k = np.radians(8.0)
    r = np.linalg.norm(pts[0] - np.array([0, 1 / k, 0]), axis=1)
    assert np.allclose(r, 1 / k)


def test_arc_matches_the_closed_form_to_double_precision_down_to_zero_curvature():
    # reference: the closed form y = (1 - cos ks) / k, z = sin(ks) / k in 50-digit
    # arithmetic (mpmath), over curvatures from 160 deg over the 7 mm down to 1e-12 rad/mm,
    # across the series / closed-form switch at |ks| = 1e-4, for both curl directions.
    # Bound: 2e-15 relative (~10 ulp, what rounding ks alone gives near half a turn); a
    # series cut off at |ks| = 1e-3 misses by (ks)^4 / 120 = 8e-15 there, and 1 - cos in
    # double precision loses all digits of y long before k = 1e-12.
    mpmath = pytest.importorskip("mpmath")
    mpmath.mp.dps = 50
    k = np.concatenate([np.geomspace(1e-12, 0.4, 60), [1e-4 / 7.0 * (1 - 1e-9), 1e-4 / 7.0 * (1 + 1e-9),
                                                       1e-3 / 7.0 * (1 - 1e-9)]])
    k = np.concatenate([k, -k])
    s = np.full_like(k, 7.0)
    y, z = arc_yz(s, k)
    for ki, si, yi, zi in zip(k, s, y, z):
        kk, ss = mpmath.mpf(float(ki)), mpmath.mpf(float(si))
        y_ref, z_ref = float((1 - mpmath.cos(kk * ss)) / kk), float(mpmath.sin(kk * ss) / kk)
        assert abs(yi - y_ref) <= 2e-15 * abs(y_ref), (ki, yi, y_ref)
        assert abs(zi - z_ref) <= 2e-15 * abs(z_ref), (ki, zi, z_ref)
    # zero curvature: the straight lash exactly, no division by zero
    y0, z0 = arc_yz(np.array([0.0, 2.5]), np.zeros(2))
    assert y0.tolist() == [0.0, 0.0] and z0.tolist() == [0.0, 2.5]


def test_arc_local_points_are_arc_yz():
    length, curvature = np.array([4.0, 7.0, 9.0]), np.array([0.0, 1e-6, -12.0])  # deg/mm
    pts, _ = arc_local(length, curvature, 9)
    y, z = arc_yz(length[:, None] * np.linspace(0, 1, 9), np.radians(curvature)[:, None])
    assert np.array_equal(pts[..., 1], y) and np.array_equal(pts[..., 2], z)


def test_root_rotation_is_a_rotation():
    rng = np.random.default_rng(0)
    a = rng.uniform(-90, 90, (3, 100))
    r = root_rotation(*a)
    assert np.allclose(r @ np.swapaxes(r, 1, 2), np.eye(3), atol=1e-12)
    assert np.allclose(np.linalg.det(r), 1.0)


@pytest.mark.parametrize("yaw,pitch,expected", [(0, 30, [0, 0.5, np.sqrt(3) / 2]),
                                                 (30, 0, [-0.5, 0, np.sqrt(3) / 2])])
def test_pitch_lifts_towards_by_and_yaw_turns_towards_minus_bx(yaw, pitch, expected):
    _, tan = lash_curves(np.zeros((1, 3)), identity_frames(1), np.array([5.0]), np.array([0.0]),
                         np.array([yaw]), np.array([pitch]), np.array([0.0]), samples=3)
    assert np.allclose(tan[0, 0], expected)


def test_roll_turns_the_curl_plane_about_the_initial_direction():
    args = (np.zeros((2, 3)), identity_frames(2), np.array([6.0, 6.0]), np.array([10.0, 10.0]),
            np.zeros(2), np.zeros(2))
    pts, tan = lash_curves(*args, np.array([0.0, 90.0]), samples=20)
    assert np.allclose(tan[:, 0], [0, 0, 1])  # initial direction unchanged by roll
    assert (pts[1, 1:, 0] < 0).all() and np.allclose(pts[1, :, 1], 0.0)  # curl now towards -b_x
    assert np.allclose(pts[1, :, 2], pts[0, :, 2])


def test_frames_place_and_mirror_lashes():
    roots = np.array([[1.0, 2.0, 3.0], [1.0, 2.0, 3.0]])
    frames = identity_frames(2)
    frames[1, :, 0] *= -1  # a mirrored (left-handed) frame
    pts, _ = lash_curves(roots, frames, np.array([5.0, 5.0]), np.array([8.0, 8.0]), np.array([20.0, 20.0]),
                         np.array([10.0, 10.0]), np.array([5.0, 5.0]), samples=8)
    assert np.allclose(pts[:, 0], roots)
    assert np.allclose(pts[1, :, 0] - 1.0, -(pts[0, :, 0] - 1.0))  # mirror image in x
    assert np.allclose(pts[1, :, 1:], pts[0, :, 1:])


def test_along_lash_interpolates_control_points():
    control = np.array([[6.0, 5.0, 4.0, 3.0, 2.0, 1.0]])
    assert np.allclose(along_lash(control, 6), control)
    assert np.allclose(along_lash(control, 11)[0, 1], 5.5)
    col = np.stack([control, 2 * control, 3 * control], axis=-1)
    assert along_lash(col, 4).shape == (1, 4, 3)
