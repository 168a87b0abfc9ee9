"""Implantation areas: base frames (orthonormal, ordered as the paper), (u, v) lookups on
the surface, clamping."""

import numpy as np
import pytest

from lashgen.errors import LashgenError
from lashgen.eye import ImplantationArea, default_eye
from lashgen.eye.implantation import closest_points_on_triangles

LIDS = ("upper", "lower")


@pytest.fixture(scope="module")
def eye():
    return default_eye()


def grid_uv(area, n=400, seed=0):
    """Random (u, v) inside the area's domain."""
    rng = np.random.default_rng(seed)
    u = rng.uniform(0.03, 0.97, n)
    _, v_top = area.clamp_uv(u, np.full(n, 1e3))  # the domain's far edge at each u
    return u, rng.uniform(0.0, 0.95, n) * v_top


@pytest.mark.parametrize("lid", LIDS)
def test_frames_orthonormal_and_bz_radial(eye, lid):
    area = eye.implantation_area(lid)
    u, v = grid_uv(area)
    pts, fr = area.lookup(u, v)
    assert np.allclose(np.swapaxes(fr, 1, 2) @ fr, np.eye(3), atol=1e-10)
    radial = pts - eye.eyeball_center
    radial /= np.linalg.norm(radial, axis=1, keepdims=True)
    assert np.allclose(fr[:, :, 2], radial, atol=1e-12)  # b_z: eyeball centre -> surface point


@pytest.mark.parametrize("lid", LIDS)
def test_frame_axes_follow_decreasing_u_and_increasing_v(eye, lid):
    area = eye.implantation_area(lid)
    u = np.linspace(0.1, 0.9, 60)
    v = np.full_like(u, 0.8)
    p, fr = area.lookup(u, v)
    du = area.lookup(u - 1e-3, v)[0] - area.lookup(u + 1e-3, v)[0]  # direction of decreasing u
    dv = area.lookup(u, v + 1e-3)[0] - area.lookup(u, v - 1e-3)[0]
    bx, by, bz = fr[:, :, 0], fr[:, :, 1], fr[:, :, 2]
    # b_x is decreasing-u made orthogonal to b_z
    du_perp = du - np.einsum("ij,ij->i", du, bz)[:, None] * bz
    du_perp /= np.linalg.norm(du_perp, axis=1, keepdims=True)
    assert np.einsum("ij,ij->i", du_perp, bx).min() > 0.995
    # b_y is increasing-v made orthogonal to b_z and b_x
    dv_perp = dv - np.einsum("ij,ij->i", dv, bz)[:, None] * bz
    dv_perp -= np.einsum("ij,ij->i", dv_perp, bx)[:, None] * bx
    dv_perp /= np.linalg.norm(dv_perp, axis=1, keepdims=True)
    assert np.einsum("ij,ij->i", dv_perp, by).min() > 0.99


def test_by_points_away_from_the_eye_opening(eye):
    _, fu = eye.implantation_area("upper").lookup(np.array([0.5]), np.array([1.0]))
    _, fl = eye.implantation_area("lower").lookup(np.array([0.5]), np.array([1.0]))
    assert fu[0, 1, 1] > 0.8 and fl[0, 1, 1] < -0.8  # up on the upper lid, down on the lower


@pytest.mark.parametrize("lid", LIDS)
def test_roots_lie_on_the_surface_and_uv_round_trips(eye, lid):
    area = eye.implantation_area(lid)
    u, v = grid_uv(area, seed=3)
    pts, _, uv = area.lookup(u, v, return_uv=True)
    _, uv_back, dist = area.closest(pts)
    assert dist.max() < 1e-9
    assert np.allclose(uv_back, uv, atol=1e-6)


def test_lookup_at_vertices_returns_the_vertices(eye):
    area = eye.implantation_area("upper")
    pts, _ = area.lookup(area.uv[:, 0], area.uv[:, 1])
    assert np.abs(pts - area.vertices).max() < 1e-9


def test_out_of_domain_queries_clamp_onto_the_boundary(eye):
    area = eye.implantation_area("upper")
    u = np.array([0.5, 0.5, -0.2, 1.3])
    v = np.array([50.0, -3.0, 0.5, 0.5])
    _, _, uv = area.lookup(u, v, return_uv=True)
    # v beyond the margin is clamped at (almost) the same u, onto the area's far edge
    at_u = area.uv[np.abs(area.uv[:, 0] - 0.5) < 0.01, 1].max()
    assert uv[0, 0] == pytest.approx(0.5, abs=1e-3) and uv[0, 1] == pytest.approx(at_u, abs=0.02)
    assert uv[1, 1] == pytest.approx(0.0, abs=1e-9)
    assert uv[2, 0] == pytest.approx(0.0, abs=1e-9) and uv[3, 0] == pytest.approx(1.0, abs=1e-9)


def test_closest_points_on_triangles_matches_brute_force():
    rng = np.random.default_rng(2)
    a, b, c = (rng.normal(size=(200, 3)) for _ in range(3))
    p = rng.normal(size=(200, 3)) * 2
    cp, bary = closest_points_on_triangles(p, a, b, c)
    w = rng.dirichlet([1, 1, 1], size=(200, 4000))
    cand = w[..., :1] * a[:, None] + w[..., 1:2] * b[:, None] + w[..., 2:] * c[:, None]
    brute = np.linalg.norm(cand - p[:, None], axis=2).min(axis=1)
    ours = np.linalg.norm(cp - p, axis=1)
    assert (ours <= brute + 1e-9).all()
    assert np.allclose(bary.sum(axis=1), 1.0) and (bary >= -1e-12).all()


def test_bad_area_input_is_rejected():
    v = np.array([[0, 0, 10.0], [1, 0, 10], [0, 1, 10]])
    with pytest.raises(LashgenError, match="uv must be"):
        ImplantationArea(v, [[0, 1, 2]], [[0, 0], [1, 0]], [0, 0, 0])
    with pytest.raises(LashgenError, match="face indices"):
        ImplantationArea(v, [[0, 1, 5]], [[0, 0], [1, 0], [0, 1]], [0, 0, 0])
    with pytest.raises(LashgenError, match="u must lie in"):
        ImplantationArea(v, [[0, 1, 2]], [[0, 0], [2, 0], [0, 1]], [0, 0, 0])
