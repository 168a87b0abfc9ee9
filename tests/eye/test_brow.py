"""Hair on the skin (lashgen/eye/brow.py) and the skin's landmarks (lashgen/eye/skinmap.py):
hairs root on the skin and stay above it, brows grow in the brow band, vellus hair keeps off
the fissure, a right eye mirrors a left one, and the draw depends only on the rng."""

import numpy as np
import pytest

from lashgen.eye import Morphology, build_eye_region
from lashgen.eye.brow import MARGIN_CLEARANCE, BrowSettings, SkinSurface, skin_hairs
from lashgen.eye.skinmap import skin_features, to_uv


@pytest.fixture(scope="module")
def left():
    return build_eye_region(Morphology())


@pytest.fixture(scope="module")
def hairs(left):
    return skin_hairs(left, np.random.default_rng(3))


def test_skin_surface_matches_the_mesh_vertices(left):
    surface = SkinSurface(left)
    v = left.meshes["skin"].vertices
    far = np.ones(len(v), bool)
    for ids in left.implantation_vertices.values():
        far[ids] = False
    sample = v[far][::37]
    z = surface.z(sample[:, 0], sample[:, 1])
    ok = np.isfinite(z)
    assert ok.mean() > 0.95 and np.abs(z[ok] - sample[ok, 2]).max() < 1e-6  # exact at its own vertices


def test_hairs_root_on_the_skin_and_stay_above_it(left, hairs):
    surface = SkinSurface(left)
    for kind in ("brow", "vellus"):
        pts, radii = hairs.kinds[kind]["points"], hairs.kinds[kind]["radii"]
        assert len(pts) > 50 and np.isfinite(pts).all()
        root_z = surface.z(pts[:, 0, 0], pts[:, 0, 1])
        n_z = surface.normal(pts[:, 0, 0], pts[:, 0, 1])[:, 2]
        # rooted: lifted 10 um along the normal, so 0-20 um above the skin along z where the
        # skin curves (the inner corner's fold put one vellus root 6 um off the planar figure)
        lift = (pts[:, 0, 2] - root_z) * n_z
        assert lift.min() > 0 and lift.max() < 0.02
        assert np.median(np.abs(lift - 0.01)) < 5e-4
        skin = surface.z(pts[:, 1:, 0], pts[:, 1:, 1])
        ok = np.isfinite(skin)
        assert ok.mean() > 0.99 and (pts[:, 1:, 2][ok] >= skin[ok] + radii[:, 1:][ok] - 1e-9).all()
        assert (radii[:, -1] < radii[:, 0]).all()  # tapering


def test_brows_grow_in_the_brow_band_and_vellus_keeps_off_the_fissure(left, hairs):
    f = skin_features(left)
    brow = hairs.kinds["brow"]["points"][:, 0]
    assert (brow[:, 1] > f.brow_low - 0.5).all() and (brow[:, 1] < f.brow_high + 4.0).all()
    # the brow's head lies over the inner corner, its tail past the outer one (left eye: +x lateral)
    assert brow[:, 0].min() < f.medial_canthus[0] + 2 and brow[:, 0].max() > f.lateral_canthus[0] + 3
    vel = hairs.kinds["vellus"]["points"][:, 0]
    up = np.interp(vel[:, 0], f.upper_margin[:, 0], f.upper_margin[:, 1])
    lo = np.interp(vel[:, 0], f.lower_margin[:, 0], f.lower_margin[:, 1])
    within = (vel[:, 0] > f.medial_canthus[0]) & (vel[:, 0] < f.lateral_canthus[0])
    assert not ((vel[:, 1] < up + MARGIN_CLEARANCE - 1e-6) & (vel[:, 1] > lo - MARGIN_CLEARANCE + 1e-6) & within).any()
    # vellus hair is light and thin, brow hair dark and thick
    assert hairs.kinds["vellus"]["melanin"][:, 0].max() <= 0.4 < hairs.kinds["brow"]["melanin"][:, 0].min()
    assert hairs.kinds["vellus"]["radii"].max() < hairs.kinds["brow"]["radii"][:, 0].min()


def test_right_eye_hairs_mirror_the_left_ones(left, hairs):
    right = skin_hairs(build_eye_region(Morphology(side="right")), np.random.default_rng(3))
    for kind in ("brow", "vellus"):
        a, b = hairs.kinds[kind]["points"], right.kinds[kind]["points"]
        assert a.shape == b.shape
        assert np.allclose(a * np.array([-1.0, 1.0, 1.0]), b, atol=1e-6)


def test_draw_depends_only_on_the_rng_and_settings(left, hairs):
    again = skin_hairs(left, np.random.default_rng(3))
    other = skin_hairs(left, np.random.default_rng(4))
    assert np.array_equal(again.kinds["brow"]["points"], hairs.kinds["brow"]["points"])
    assert not np.array_equal(other.kinds["brow"]["points"][:10], hairs.kinds["brow"]["points"][:10])
    dense = skin_hairs(left, np.random.default_rng(3), BrowSettings(brow_density=3.6))
    assert len(dense.kinds["brow"]["points"]) == pytest.approx(2 * len(hairs.kinds["brow"]["points"]), rel=0.15)


def test_registered_meshes_get_no_hair(left):
    import copy

    reg = copy.copy(left)
    reg.source, reg.morphology = "registered", None
    assert len(skin_hairs(reg, np.random.default_rng(0))) == 0 and skin_features(reg) is None


def test_features_map_into_the_skin_uv(left):
    f = skin_features(left)
    skin = left.meshes["skin"]
    # the mesh's uv is the planar map of the left eye's (x, y): the margins' uv lie on it
    assert np.allclose(to_uv(skin.vertices[:, :2]), skin.uv)
    assert (to_uv(f.upper_margin) > 0).all() and (to_uv(f.upper_margin) < 1).all()
    assert (f.crease[:, 1] >= f.upper_margin[:, 1] - 1e-9).all()
