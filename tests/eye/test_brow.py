"""Hair on the skin (lashgen/eye/brow.py) and the skin's landmarks (lashgen/eye/skinmap.py):
hairs root on the skin and stay above it, brows grow in the brow band, vellus hair keeps off
the fissure, a right eye mirrors a left one, the draw depends only on the rng, and culling to
the cameras drops only hairs no camera sees while the kept ones stay what they were."""

import numpy as np
import pytest

from lashgen.eye import Morphology, build_eye_region
from lashgen.camera import Camera, in_frustum, look_at
from lashgen.eye.brow import (HAIR_RANGES, HAIR_REACH, MARGIN_CLEARANCE, VELLUS_MIN_PIXELS, BrowSettings,
                              SkinSurface, _barycentric_transforms, draw_hair, resolved_hairs, skin_hairs,
                              visible_hairs)
from lashgen.eye.skinmap import skin_features, to_uv


@pytest.fixture(scope="module")
def left():
    return build_eye_region(Morphology())


@pytest.fixture(scope="module")
def hairs(left):
    return skin_hairs(left, np.random.default_rng(3))


@pytest.fixture(scope="module")
def right():
    eye = build_eye_region(Morphology(side="right"))
    return eye, skin_hairs(eye, np.random.default_rng(3))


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


def test_skin_surface_interpolates_as_scipy_does_with_its_own_transforms(left):
    from scipy.interpolate import LinearNDInterpolator
    from scipy.spatial import Delaunay

    surface = SkinSurface(left)
    assert surface._tri._transform is not None  # handed over, not left for scipy to build
    own = Delaunay(surface._tri.points)  # scipy builds this one's transforms itself
    mine = _barycentric_transforms(own)
    assert np.array_equal(np.isnan(mine), np.isnan(own.transform))
    ok = np.isfinite(mine)
    np.testing.assert_allclose(mine[ok], own.transform[ok], rtol=1e-9, atol=1e-9)
    q = np.random.default_rng(0).uniform(own.min_bound - 2, own.max_bound + 2, (4000, 2))
    expect = LinearNDInterpolator(own, surface._height)(q)
    z = surface.z(q[:, 0], q[:, 1])
    assert np.isnan(expect).any() and np.isfinite(expect).any()  # both inside and outside tried
    assert np.array_equal(np.isnan(z), np.isnan(expect))
    np.testing.assert_allclose(z, expect, atol=1e-9)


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


def test_right_eye_hairs_mirror_the_left_ones(left, hairs, right):
    for kind in ("brow", "vellus"):
        a, b = hairs.kinds[kind]["points"], right[1].kinds[kind]["points"]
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


def _camera(origin, target, fov, name="cam"):
    return Camera(320, 240, fov, look_at(origin, target, [0, 1, 0]), name=name)


def test_visible_hairs_keep_what_a_camera_may_see():
    cam = _camera([0, 0, 180], [0, 0, 0], 12.0)
    half = 180 * np.tan(np.radians(6.0))  # the frame's half-width at the target's depth, mm
    roots = np.array([[0, 0, 0],  # at the target
                      [0, 0, 200],  # behind the camera
                      [half + 30, 0, 0],  # far past the right edge
                      [half + 8, 0, 0],  # past the edge by less than its reach and length
                      [0, 200, 0]])  # far above the frame
    length = np.full(5, 6.0)
    assert visible_hairs(roots, length, [cam]).tolist() == [True, False, False, True, False]
    # the margin is the hair's reach and length: 8 mm out is kept at 6 mm, dropped at 3 mm
    assert not visible_hairs(roots[3:4], [3.0], [cam]).any()
    # the union over views: a second camera over the far-right root keeps it too
    other = _camera([half + 30, 0, 180], [half + 30, 0, 0], 12.0)
    assert visible_hairs(roots, length, [cam, other]).tolist() == [True, False, True, True, False]
    # a thin lens sees around its pinhole frustum by up to its radius
    lens = Camera(320, 240, 12.0, look_at([0, 0, 180], [0, 0, 0], [0, 1, 0]), aperture_radius=4.0)
    assert visible_hairs(roots[3:4], [3.0], [lens]).all()


def _rows(hairs, kind):
    k = hairs.kinds[kind]
    return {k["points"][i].tobytes(): (k["radii"][i], k["melanin"][i]) for i in range(len(k["points"]))}


@pytest.mark.parametrize("side", ["left", "right"])
def test_culling_drops_only_hairs_out_of_view_and_keeps_the_rest_unchanged(side, left, hairs, right):
    eye, full = (left, hairs) if side == "left" else right
    f = skin_features(eye)
    sign = 1.0 if side == "left" else -1.0
    # a narrow view of the brow's tail and the skin below it (lateral: +x on a left eye, -x on a right one)
    aim = np.array([sign * (f.lateral_canthus[0] + 4.0), f.brow_low + 2.0, 10.0])
    cam = _camera(aim + [0, 0, 150], aim, 3.0)
    cut = skin_hairs(eye, np.random.default_rng(3), cameras=[cam], vellus_min_pixels=0)
    for kind in ("brow", "vellus"):
        a, b = _rows(full, kind), _rows(cut, kind)
        assert set(b) <= set(a)  # every kept hair is an uncut one, bit for bit
        for key, (radii, mel) in b.items():
            assert np.array_equal(radii, a[key][0]) and np.array_equal(mel, a[key][1])
        pts = full.kinds[kind]["points"]
        seen = in_frustum(pts, **cam.view()).any(axis=1)  # hairs with a point in the frame
        kept = np.array([p.tobytes() in b for p in pts])
        assert (kept >= seen).all()
        # and none whose root lies farther from the view than its reach and length
        length = np.linalg.norm(np.diff(pts, axis=1), axis=-1).sum(axis=1)  # <= the drawn length
        far = ~in_frustum(pts[:, 0], (HAIR_REACH + 1) * 8.0, **cam.view())  # 8 mm: the longest hair
        assert not (kept & far).any() and far.sum() > 0.2 * len(pts) and length.max() <= 8.0
        assert seen.sum() > 5
    assert len(cut.kinds["brow"]["points"]) < 0.8 * len(full.kinds["brow"]["points"])
    assert len(cut.kinds["vellus"]["points"]) < 0.1 * len(full.kinds["vellus"]["points"])
    # a view of the whole region keeps every hair: the same hairs as without cameras
    wide = skin_hairs(eye, np.random.default_rng(3), cameras=[_camera([0, 5, 200], [0, 5, 0], 40.0)],
                      vellus_min_pixels=0)
    for kind in ("brow", "vellus"):
        for key in ("points", "radii", "melanin"):
            assert np.array_equal(wide.kinds[kind][key], full.kinds[kind][key])
    # a camera looking away keeps none
    away = skin_hairs(eye, np.random.default_rng(3), cameras=[_camera([0, 0, -150], [0, 0, -300], 10.0)],
                      vellus_min_pixels=0)
    assert len(away) == 0 and away.kinds["brow"]["points"].shape == (0, 5, 3)


def test_resolved_hairs_compare_a_hair_with_the_pixel_at_its_depth():
    cam = _camera([0, 0, 200], [0, 0, 0], 2 * np.degrees(np.arctan(16.0 / 200)))  # 32 mm over 320 px
    roots = np.array([[0, 0, 0], [0, 0, 100], [0, 0, 300]])  # 0.1 mm pixels at the target, 0.05 nearer
    radius = np.full(3, 0.025)  # 50 um thick: half a 0.1 mm pixel
    assert resolved_hairs(roots, radius, [cam], 0.5).tolist() == [True, True, False]  # the last is behind it
    assert resolved_hairs(roots, radius, [cam], 0.6).tolist() == [False, True, False]
    sharp = Camera(1280, 960, cam.fov, cam.to_world)  # 4x the pixels: 25 um ones
    assert resolved_hairs(roots[:1], radius[:1] / 3, [cam, sharp], 0.5).all()


def test_vellus_hair_is_built_where_a_camera_resolves_it(left):
    """The same view at synth's 640x480, at twice that and at a capture's pixel size: vellus
    hairs (12-25 um) under half a pixel are dropped, none at 62 um pixels, some at 31 um, none
    at 20 um; every brow hair is kept; the kept ones are uncut ones."""
    f = skin_features(left)
    aim = np.array([0.5 * (f.medial_canthus[0] + f.lateral_canthus[0]), 5.0, 10.0])
    fov = 2 * np.degrees(np.arctan(20.0 / 180))  # 40 mm wide at 180 mm
    coarse = Camera(640, 480, fov, look_at(aim + [0, 0, 180], aim, [0, 1, 0]))
    middle, fine = Camera(1280, 960, fov, coarse.to_world), Camera(2048, 1536, fov, coarse.to_world)
    every = skin_hairs(left, np.random.default_rng(3), cameras=[coarse], vellus_min_pixels=0)
    drawn = {c.width: skin_hairs(left, np.random.default_rng(3), cameras=[c]) for c in (coarse, middle, fine)}
    n = {w: len(h.kinds["vellus"]["points"]) for w, h in drawn.items()}
    total = len(every.kinds["vellus"]["points"])
    assert total > 100 and n[640] == 0 and 0.3 * total < n[1280] < total and n[2048] == total
    assert set(_rows(drawn[1280], "vellus")) <= set(_rows(every, "vellus"))
    # at 1280 px a pixel is ~30 um at the skin: the kept hairs are >= ~15 um thick
    assert (2 * drawn[1280].kinds["vellus"]["radii"][:, 0] >= VELLUS_MIN_PIXELS * 0.029).all()
    for h in drawn.values():
        for key in ("points", "radii", "melanin"):
            assert np.array_equal(h.kinds["brow"][key], every.kinds["brow"][key])


def test_hair_draw_follows_its_ranges():
    rng = np.random.default_rng(0)
    for _ in range(20):
        d = draw_hair(rng)
        for key in ("brow_density", "brow_thickness", "brow_arch", "vellus_density"):
            assert HAIR_RANGES[key][0] <= d[key] <= HAIR_RANGES[key][1]
        assert HAIR_RANGES["brow_melanin"][0] <= d["brow_melanin_scale"] <= HAIR_RANGES["brow_melanin"][1]
        assert d["brow_length"] == list(HAIR_RANGES["brow_length"])
    # a single-valued range takes no draw: the later fields take the draws they would have
    u = np.random.default_rng(1).random(4)
    fixed = draw_hair(np.random.default_rng(1), {**HAIR_RANGES, "brow_arch": (2.0, 2.0)})
    lo, hi = HAIR_RANGES["vellus_density"]
    assert fixed["brow_arch"] == 2.0 and fixed["vellus_density"] == lo + (hi - lo) * u[2]


def test_stray_scalp_hair_crosses_the_eye_in_front_of_skin_and_cornea():
    from lashgen.eye import default_eye
    from lashgen.eye.brow import STRAY_POINTS, SkinSurface, stray_hairs

    eye = default_eye()
    drawn = {"locks": 2, "hairs": 6, "length": 60.0, "eumelanin": 3.0, "pheomelanin": 0.4}
    h = stray_hairs(eye, np.random.default_rng(0), drawn)
    assert h["points"].shape == (12, STRAY_POINTS, 3) and h["radii"].shape == (12, STRAY_POINTS)
    assert h["melanin"].shape == (12, 2) and np.allclose(h["melanin"].mean(0), [3.0, 0.4], rtol=0.15)
    # each strand is about its lock's length, and passes near the eye
    seg = np.linalg.norm(np.diff(h["points"], axis=1), axis=2).sum(1)
    assert (seg > 0.8 * 48).all() and (seg < 1.2 * 72 * 1.1).all()
    assert np.hypot(h["points"][..., 0], h["points"][..., 1]).min() < 25
    # in front of everything beneath it: the cornea's apex and the skin
    cornea_front = np.asarray(eye.meshes["cornea"].vertices)[:, 2].max()
    assert h["points"][..., 2].min() > cornea_front
    skin = SkinSurface(eye).z(h["points"][..., 0], h["points"][..., 1])
    ok = np.isfinite(skin)
    assert (h["points"][..., 2][ok] > skin[ok] + 0.5).all()
    # the same draw gives the same hair
    again = stray_hairs(eye, np.random.default_rng(0), drawn)
    np.testing.assert_array_equal(again["points"], h["points"])


def test_a_fringe_falls_to_its_hem_on_the_skin_and_in_front_of_the_eye():
    from lashgen.eye import default_eye
    from lashgen.eye.brow import FRINGE_POINTS, SkinSurface, fringe_hairs
    from lashgen.eye.skinmap import skin_features

    eye = default_eye()
    f = skin_features(eye)
    centre_y = 0.5 * (f.medial_canthus[1] + f.lateral_canthus[1])
    drawn = {"hairs": 300, "hem": 6.0, "slant": 15.0, "eumelanin": 5.0, "pheomelanin": 0.5}
    h = fringe_hairs(eye, np.random.default_rng(0), drawn)
    assert h["points"].shape == (300, FRINGE_POINTS, 3) and h["radii"].shape == (300, FRINGE_POINTS)
    tips, tops = h["points"][:, 0], h["points"][:, -1]
    # the tips make a ragged hem about 6 mm above the canthi; the hairs rise from above the frame
    assert abs(np.median(tips[:, 1]) - centre_y - 6.0) < 1.0 and np.std(tips[:, 1]) < 2.0
    assert (tops[:, 1] > centre_y + 30.0).all()
    # combed 15 deg: the tops lie to one side of the tips
    assert np.median(np.arctan2(tops[:, 0] - tips[:, 0], tops[:, 1] - tips[:, 1])) == pytest.approx(
        np.radians(15.0), abs=np.radians(3.0))
    # on the skin, a little in front of it; in front of the cornea where it hangs over the eye
    skin = SkinSurface(eye).z(h["points"][..., 0], h["points"][..., 1])
    ok = np.isfinite(skin)
    lift = h["points"][..., 2][ok] - skin[ok]
    assert (lift > 0.25).all() and np.median(lift) < 3.0
    low = dict(drawn, hem=-2.0)  # hanging over the lashes
    over = fringe_hairs(eye, np.random.default_rng(0), low)["points"]
    cornea_front = np.asarray(eye.meshes["cornea"].vertices)[:, 2].max()
    in_fissure = ~np.isfinite(SkinSurface(eye).z(over[..., 0], over[..., 1]))
    assert in_fissure.any() and (over[..., 2][in_fissure] > cornea_front).all()


def test_a_glasses_frame_rings_the_eye_in_front_of_the_cornea():
    from lashgen.eye import default_eye
    from lashgen.eye.brow import GLASSES_POINTS, glasses_frame

    eye = default_eye()
    drawn = {"width": 50.0, "height": 34.0, "radius": 1.5, "distance": 10.0, "eumelanin": 8.0}
    g = glasses_frame(eye, np.random.default_rng(1), drawn)
    rim = g["points"][0]
    assert g["points"].shape == (2, GLASSES_POINTS, 3) and (g["radii"] == 1.5).all()
    cornea_front = np.asarray(eye.meshes["cornea"].vertices)[:, 2].max()
    assert rim[:, 2].min() >= cornea_front + 10.0
    span = rim[:, :2].max(0) - rim[:, :2].min(0)
    np.testing.assert_allclose(span, [50.0, 34.0], rtol=0.02)
    # the eye (its pupil on the optical axis at x = y = 0) lies inside the rim
    from matplotlib.path import Path as Outline

    assert Outline(rim[:, :2]).contains_point((0.0, 0.0))
    np.testing.assert_allclose(rim[0], rim[-1], atol=1e-9)  # a closed loop
