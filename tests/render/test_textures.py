"""Procedural textures (lashgen/render/textures.py): noise statistics, determinism from the
rng, skin tones, and the colour each texture is meant to have."""

import numpy as np
import pytest

from lashgen.image import luminance
from lashgen.render import textures as T


def test_textures_depend_only_on_the_rng():
    for make in (lambda r: T.iris_texture(r, "green", size=(32, 128)), lambda r: T.sclera_texture(r, size=(32, 128)),
                 lambda r: T.skin_textures(r, np.array([0.4, 0.3, 0.2], np.float32), size=64)[0],
                 lambda r: T.conjunctiva_texture(r, size=(16, 64))):
        a, b, c = make(np.random.default_rng(4)), make(np.random.default_rng(4)), make(np.random.default_rng(5))
        assert np.array_equal(a, b) and not np.array_equal(a, c)
        assert a.dtype == np.float32 and a.min() >= 0 and a.max() <= 1


def test_fbm_has_zero_mean_and_unit_sd_and_is_smooth():
    x = np.stack([T.fbm(np.random.default_rng([1, i]), (128, 128), 4) for i in range(16)])
    means = x.mean(axis=(1, 2))  # one field's mean varies (a few large cells): test the ensemble
    assert abs(means.mean()) < 4 * means.std() / np.sqrt(len(means))
    assert x.std() == pytest.approx(1.0, rel=0.1)  # "about unit standard deviation"
    # smooth: neighbouring pixels differ far less than the field's spread
    assert np.abs(np.diff(x, axis=2)).mean() < 0.15 * x.std()
    v = T.value_noise(np.random.default_rng(2), (64, 96), (4, 6))
    assert v.shape == (64, 96) and np.abs(v).max() < 1.5  # bicubic overshoot of a [-1, 1] grid


def noise_seam(x):
    """Mean |step| across the u = 0 / u = 1 seam over the mean |step| between columns."""
    return np.abs(x[:, 0] - x[:, -1]).mean() / np.abs(np.diff(x, axis=1)).mean()


def local_seam(x, k=8):
    """|step| across the u = 0 / u = 1 seam over the mean |step| between the k columns on
    either side of it (veins crowd the sclera's corners at u ~ 0: a global mean would call
    their texture a seam)."""
    y = np.concatenate([x[:, -k:], x[:, :k]], axis=1)
    d = np.abs(np.diff(y, axis=1)).reshape(y.shape[0], 2 * k - 1, -1).mean(axis=(0, 2))
    return d[k - 1] / np.delete(d, k - 1).mean()


def test_periodic_noise_has_no_seam_at_u_0():
    # the bicubic taps wrap around (cv2.remap with BORDER_WRAP); before, the resize replicated
    # the grid's left border: the seam step was 1.4x a typical step in the noise, and across
    # seeds 3-9 2.7x the neighbouring steps in the sclera, 1.9x in the iris
    assert np.mean([noise_seam(T.value_noise(np.random.default_rng(s), (64, 128), (4, 8), periodic_x=True))
                    for s in range(3, 10)]) < 1.1
    v = T.value_noise(np.random.default_rng(3), (64, 128), (4, 8), periodic_x=True, periodic_y=True)
    assert noise_seam(v) < 1.2 and noise_seam(v.T) < 1.2
    assert np.mean([local_seam(T.iris_texture(np.random.default_rng(s), "blue")) for s in range(3, 10)]) < 1.3
    assert np.mean([local_seam(T.sclera_texture(np.random.default_rng(s))) for s in range(3, 10)]) < 1.3


def test_open_noise_is_not_periodic():
    v = T.value_noise(np.random.default_rng(3), (64, 128), (4, 8))
    assert noise_seam(v) > 3.0  # the two edges are four cells apart, unrelated


def test_skin_tones_run_from_light_to_dark_through_the_table():
    assert np.allclose(T.skin_tone(0.0), T.SKIN_TONES[0]) and np.allclose(T.skin_tone(1.0), T.SKIN_TONES[-1])
    assert np.allclose(T.skin_tone(0.1), 0.5 * (T.SKIN_TONES[0] + T.SKIN_TONES[1]))  # linear between entries
    tones = np.array([T.skin_tone(t) for t in np.linspace(0, 1, 21)])
    assert (np.diff(luminance(tones)) < 0).all()  # darker and darker
    assert (tones[:, 0] > tones[:, 1]).all() and (tones[:, 1] > tones[:, 2]).all()  # red dominates
    assert np.allclose(T.skin_tone(-1), T.SKIN_TONES[0]) and np.allclose(T.skin_tone(3), T.SKIN_TONES[-1])


def test_skin_maps_keep_the_tone_and_the_documented_ranges():
    tone = np.array([0.45, 0.28, 0.20], np.float32)
    albedo, rough, height = T.skin_textures(np.random.default_rng(6), tone, size=256)
    assert albedo.shape == (256, 256, 3) and rough.shape == height.shape == (256, 256)
    # the modulations are a few per cent around the tone (pores, freckles, wrinkles darken it)
    assert np.allclose(albedo.reshape(-1, 3).mean(axis=0), tone, rtol=0.05)
    assert np.allclose(np.median(albedo.reshape(-1, 3), axis=0), tone, rtol=0.05)
    assert rough.min() >= 0.28 and rough.max() <= 0.65 and 0.4 < rough.mean() < 0.5
    margin = np.zeros((256, 256), np.float32)
    margin[:, :128] = 1.0  # thin, redder skin at the lid margin
    red, _, _ = T.skin_textures(np.random.default_rng(6), tone, size=256, margin_mask=margin)
    ratio = red[:, :128].reshape(-1, 3).mean(axis=0) / albedo[:, :128].reshape(-1, 3).mean(axis=0)
    assert np.allclose(ratio, [1.05, 0.80, 0.80], rtol=0.01)
    assert np.array_equal(red[:, 128:], albedo[:, 128:])


@pytest.mark.parametrize("colour", sorted(T.IRIS_COLOURS))
def test_iris_has_its_colour_a_dark_pupil_ring_and_a_limbal_ring(colour):
    iris = T.iris_texture(np.random.default_rng(7), colour, size=(128, 256))
    base, hi = (np.array(c) for c in T.IRIS_COLOURS[colour])
    mean = iris[20:100].reshape(-1, 3).mean(axis=0)
    # between the stroma base and its fibre highlights, channel by channel (hue kept)
    assert (mean > 0.8 * base).all() and (mean < 1.5 * hi).all()
    assert np.argmax(mean) == np.argmax(hi)
    lum = luminance(iris).mean(axis=1)  # by radius, pupil (v = 0) to limbus (v = 1)
    assert lum[0] < 0.3 * lum[40:80].mean() and lum[-1] < 0.5 * lum[40:80].mean()


def test_sclera_is_bright_near_the_limbus_and_yellows_towards_the_back():
    s = T.sclera_texture(np.random.default_rng(8), size=(128, 256), vein_density=0.0)
    front, back = s[8:16].reshape(-1, 3).mean(axis=0), s[-10:].reshape(-1, 3).mean(axis=0)
    assert luminance(front) > 0.5 and (front > 0.48).all()
    assert luminance(s[0].mean(axis=0)) < 0.95 * luminance(front)  # the greyer limbal zone
    assert back[2] / back[0] < front[2] / front[0]  # less blue at the back: yellowing
    # veins (drawn after the base from the same rng) darken green and blue far more than red
    veined = T.sclera_texture(np.random.default_rng(8), size=(128, 256), vein_density=2.0)
    vessel = (s[..., 1] - veined[..., 1]) > 0.1
    assert vessel.mean() > 0.002 and np.allclose(veined[~vessel & (np.abs(veined - s).max(-1) == 0)],
                                                  s[~vessel & (np.abs(veined - s).max(-1) == 0)])
    drop = (s - veined)[vessel].mean(axis=0)
    assert drop[1] > 3 * drop[0] and drop[2] > 3 * drop[0]


def test_conjunctiva_is_a_mottled_pink():
    c = T.conjunctiva_texture(np.random.default_rng(9))
    mean = c.reshape(-1, 3).mean(axis=0)
    assert mean[0] / mean[1] > 2.0  # pink: red well above green
    assert 0.02 < luminance(c).std() / luminance(c).mean() < 0.3  # mottled, not flat


def test_sclera_is_redder_and_more_veined_at_the_corners():
    s = T.sclera_texture(np.random.default_rng(3), size=(128, 512))
    band = s[30:50]  # v ~ 0.25-0.4: the white seen between the limbus and the canthi
    u = np.linspace(0, 1, 512)
    corner = np.minimum(np.abs(u - T.SCLERA_CORNERS_U[0]), np.abs(u - T.SCLERA_CORNERS_U[1])) < 0.05
    above = np.abs(u) < 0.05  # straight up (under the upper lid)
    red = lambda x: (x[..., 0] / x[..., 1]).mean()
    assert red(band[:, corner]) > 1.08 * red(band[:, above])


def test_makeup_tints_where_make_up_goes():
    from lashgen.eye import Morphology, build_eye_region
    from lashgen.eye.skinmap import skin_features
    from lashgen.render.textures import skin_regions

    f = skin_features(build_eye_region(Morphology()))
    size, span = 1024, f.span
    bare = skin_regions(f, size=size, rng=np.random.default_rng(0))[0]
    same = skin_regions(f, size=size, rng=np.random.default_rng(0), makeup={})[0]
    np.testing.assert_array_equal(bare, same)  # no make-up: the skin as it was, bit for bit

    def at(factor, x, y):  # texel of a left-eye-frame point (mm), row 0 at y = -span / 2
        c, r = int((x + span / 2) / span * size), int((y + span / 2) / span * size)
        return factor[r, c]

    def ratio(makeup, x, y):
        tinted = skin_regions(f, size=size, rng=np.random.default_rng(0), makeup=makeup)[0]
        return at(tinted, x, y) / at(bare, x, y)

    mid = len(f.upper_margin) // 2
    x, y = f.upper_margin[mid]
    liner = {"eyeliner": 1.0, "eyeliner_width": 1.5, "eyeliner_colour": "black"}
    assert (ratio(liner, x, y + 1.2) < 0.2).all()      # black just above the upper lash line
    assert (ratio(liner, x, y + 6.0) > 0.99).all()     # not up on the lid
    xl, yl = f.lateral_canthus
    assert (ratio(liner, xl + 6.0, yl) > 0.99).all()   # nor past the outer corner ...
    wing = dict(liner, eyeliner_wing=8.0)
    up = np.radians(25.0)
    assert (ratio(wing, xl + 3.0 * np.cos(up), yl + 3.0 * np.sin(up) + 0.3) < 0.3).all()  # ... unless winged
    shadow = {"eyeshadow": 0.8, "eyeshadow_colour": "blue"}
    cx, cy = f.crease[len(f.crease) // 2]
    r = ratio(shadow, cx, 0.5 * (cy + y))
    assert r[2] > r[0] and r[0] < 0.8                   # blue on the lid below the crease
    assert (ratio(shadow, x, f.lower_margin[mid][1] - 6.0) > 0.99).all()  # none under the eye
    spots = skin_regions(f, size=size, rng=np.random.default_rng(0), makeup={"freckles": 20.0, "freckle_seed": 3})[0]
    darker = (spots / bare).min(axis=2) < 0.9
    assert 0.002 < darker.mean() < 0.1                   # small spots, not a tint
