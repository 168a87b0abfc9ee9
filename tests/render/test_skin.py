"""The skin's material and the hair on it (lashgen/render/skin.py), ring and procedural
environment lights (lashgen/render/lights.py): brow and vellus hairs are seen in the image
but never in the labels; the skin's maps carry the regional tints where the eye's landmarks
put them."""

import numpy as np
import pytest

from lashgen.eye.brow import skin_hairs
from lashgen.eye.skinmap import skin_features
from lashgen.render import lights as L
from lashgen.render.labels import label_pass
from lashgen.render.scene import Look, build_scene
from lashgen.render.skin import SKIN_HAIR_SHAPE_ID, hair_rows, write_hair_curves


@pytest.fixture(scope="module")
def hairs(eye):
    return skin_hairs(eye, np.random.default_rng(1))


@pytest.fixture(scope="module")
def labelled(mi, eye, lashes, hairs, studio, tmp_path_factory):
    cam = studio.cameras_at(160, 120)[0]
    cam.aperture_radius = 0.0
    out = {}
    for name, lash, hair in (("lashes", lashes, None), ("both", lashes, hairs), ("hair", None, hairs),
                             ("bare", None, None)):
        scene, info = build_scene(mi, eye, lash, [cam], studio.lights, Look(), spp=4, target=studio.target,
                                  workdir=str(tmp_path_factory.mktemp(name)), skin_hairs=hair)
        out[name] = (scene, label_pass(mi, scene, info, cam, subsamples=16, seed=5))
    return out


def test_skin_hairs_never_enter_the_matte_or_the_instances(labelled, lashes):
    _, lab = labelled["both"]
    _, ref = labelled["lashes"]
    _, only = labelled["hair"]
    # a scene of hairs without lashes has no lash label anywhere, though the hairs are in view
    assert only.alpha.max() == 0 and only.instances.max() == 0 and only.classes.max() == 0
    scene, _ = labelled["hair"]
    assert any(s.id() == SKIN_HAIR_SHAPE_ID for s in scene.shapes())
    # hairs lie on the skin, in front of it: a pixel's nearest depth changes iff a ray hit one
    hair_px = np.abs(only.depth - labelled["bare"][1].depth) > 1e-4
    assert hair_px.sum() > 20  # the brows are in the frame
    # with lashes: instances stay lash ids; where no ray meets a hair the matte is the
    # hair-free one (up to its 16-ray sampling: the fine pass draws its rays per chunk of
    # pixels, and hidden lashes change which pixels it visits), and the matte never grows
    assert set(np.unique(lab.instances)) <= set(range(len(lashes) + 1))
    diff = np.abs(lab.alpha - ref.alpha)
    assert diff[~hair_px].max() <= 0.5 and diff[~hair_px].mean() < 0.01
    assert lab.alpha.sum() <= ref.alpha.sum() * 1.01
    assert (lab.alpha[hair_px] - ref.alpha[hair_px]).mean() <= 0.0
    assert lab.alpha.sum() > 0.95 * ref.alpha.sum()


def test_hair_rows_follow_the_curve_file(hairs, tmp_path):
    segments = write_hair_curves(hairs, tmp_path / "h.txt", np.zeros((5, 4)) + [0, 0, 0, 1e-4])
    rows = hair_rows(hairs)
    assert segments == len(rows) + 2  # the 5-point sentinel adds 2 segments
    brow = hairs.kinds["brow"]
    assert np.allclose(rows[:4], rows[0]) and rows[0, 2] > rows[0, 0]  # one colour per hair; melanin absorbs blue most
    assert len(rows) == sum(len(k["points"]) * (k["points"].shape[1] - 1) for k in hairs.kinds.values())
    assert len(brow["points"]) > 0


def test_skin_albedo_carries_the_regional_tints(mi, eye):
    from lashgen.render.skin import regional_maps

    f = skin_features(eye)
    factor, height, rough = regional_maps(f, 512, redness=1.0, darkening=1.0, wrinkles=1.0, variant=0)
    span = f.span

    def at(x, y):
        return factor[int((y / span + 0.5) * 512), int((x / span + 0.5) * 512)]

    mid = np.argmin(np.abs(f.upper_margin[:, 0]))
    x0, y_up = f.upper_margin[mid]
    y_lo = np.interp(x0, f.lower_margin[:, 0], f.lower_margin[:, 1])
    margin, cheek, under = at(x0, y_up + 0.2), at(x0 - 30, -25.0), at(x0 - 3, y_lo - 5.0)
    assert np.allclose(cheek, 1.0)  # away from the eye: the bank's own albedo
    assert margin[1] < 0.9 and margin[0] > margin[1]  # the margin is redder
    assert under.mean() < 0.95 and under[2] > under[1]  # darker under the eye, bluish-purple
    # crow's feet: furrows (height < 0) lateral of the outer corner, none medially
    lat = f.lateral_canthus
    r0, c0 = int((lat[1] / span + 0.5) * 512), int(((lat[0] + 9) / span + 0.5) * 512)
    assert height[r0 - 40:r0 + 40, c0 - 40:c0 + 40].min() < -0.02
    r1, c1 = int((0 / span + 0.5) * 512), int(((f.medial_canthus[0] - 9) / span + 0.5) * 512)
    assert height[r1 - 20:r1 + 20, c1 - 20:c1 + 20].min() > -0.005


def test_ring_light_faces_the_eye_and_shows_as_a_ring_in_the_cornea(mi, eye, studio):
    verts, faces = L.ring_mesh([0, 0, 200.0], [0, 0, 10.0], 150.0, 30.0)
    p = verts[faces]
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    assert (n[:, 2] < 0).all()  # every facet emits towards the eye (-z from the camera)
    r = np.linalg.norm(verts[:, :2], axis=1)
    assert r.min() == pytest.approx(135.0) and r.max() == pytest.approx(165.0)
    # rendered: the catchlight in the cornea is a ring, dark in its middle
    cam = studio.cameras_at(240, 180)[0]
    cam.aperture_radius = 0.0
    light = {"name": "ring", "type": "ring", "position": cam.origin.tolist(), "target": [0.0, 0.0, 12.0],
             "radius": 175.0, "width": 35.0, "radiance": 4.0, "colour_temperature": 5600}
    scene, _ = build_scene(mi, eye, None, [cam], [light], Look(), spp=32, target=studio.target)
    img = np.asarray(mi.render(scene, seed=1)).mean(axis=2)
    uv, _ = cam.project(np.array([[0.0, 0.0, eye.morphology.cornea_radius + 5.5]]))
    cx, cy = np.round(uv[0]).astype(int)
    patch = img[cy - 25:cy + 26, cx - 25:cx + 26]
    yy, xx = np.mgrid[-25:26, -25:26]
    rad = np.hypot(xx, yy)
    ring = np.array([patch[(rad >= k) & (rad < k + 1)].max() for k in range(25)])
    peak = int(np.argmax(ring))
    assert 3 < peak < 24 and ring[peak] > 3 * ring[:2].max()  # bright at some radius, not at the centre


def test_procedural_environment_is_deterministic_and_bright_at_its_windows():
    light = {"type": "procedural_environment", "seed": 7, "windows": 2, "lamps": 0}
    a = L.environment_pixels(light)
    L._environment_map.cache_clear()  # drawn anew, not the cached copy
    b = L.environment_pixels(light)
    assert a is not b and np.array_equal(a, b) and a.shape == L.ENV_SIZE + (3,)
    assert L.environment_mean(light) == pytest.approx(float(b.mean()))
    c = L.environment_pixels({**light, "seed": 8})
    assert not np.array_equal(a, c)
    lum = a.mean(axis=2)
    assert lum.max() > 20 * np.median(lum)  # windows far brighter than the walls
    none = L.environment_pixels({**light, "windows": 0})
    assert none.mean(axis=2).max() < 3 * np.median(none.mean(axis=2))
