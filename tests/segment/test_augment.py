import numpy as np

from lashgen.segment.augment import (augment, behind_lashes, lash_fade, lash_glint, shading, smooth_field,
                                     veil_toward_flat)


def _lash_on_skin():
    """A dark vertical lash (alpha 1 in its core, 0.5 at its edges) on a smooth skin gradient."""
    h, w = 40, 40
    skin = np.dstack([np.linspace(0.6, 0.8, w)[None].repeat(h, 0)] * 3).astype(np.float32)
    alpha = np.zeros((h, w), np.float32)
    alpha[:, 19:21], alpha[:, 18], alpha[:, 21] = 1.0, 0.5, 0.5
    image = skin * (1 - alpha[..., None]) + 0.1 * alpha[..., None]
    return image, alpha, skin


class _Always:
    """An rng stand-in whose every draw is the top of its range (the strongest augmentation);
    arrays of draws (noise fields) come from a seeded generator."""

    def __init__(self):
        self._noise = np.random.default_rng(0)

    def random(self, size=None):
        return 0.0 if size is None else self._noise.random(size)

    def uniform(self, lo, hi, size=None):
        return hi if size is None else np.full(size, hi)


def test_behind_lashes_recovers_the_skin_under_a_lash():
    image, alpha, skin = _lash_on_skin()
    est = behind_lashes(image, alpha)
    assert np.abs(est - skin)[alpha > 0].max() < 0.02


def test_a_lash_fade_lowers_the_lash_contrast_and_keeps_the_rest():
    image, alpha, skin = _lash_on_skin()
    faded = lash_fade(image, alpha, _Always(), most=0.5)
    core = alpha == 1
    before, after = np.abs(image - skin)[core].mean(), np.abs(faded - skin)[core].mean()
    assert 0.45 * before < after < 0.55 * before       # half the contrast at the top of the range
    assert np.array_equal(faded[alpha == 0], image[alpha == 0])


def test_a_veil_lowers_every_contrast_toward_a_flat_colour():
    image, _, _ = _lash_on_skin()
    veiled = veil_toward_flat(image, _Always(), most=0.4)
    assert veiled.std() < 0.7 * image.std()
    assert 0 <= veiled.min() and veiled.max() <= 1


def test_a_smooth_field_spans_zero_to_one_and_is_smooth():
    f = smooth_field((64, 64), np.random.default_rng(2), sigma=4)
    assert f.min() == 0 and f.max() == 1
    assert np.abs(np.diff(f, axis=1)).max() < 0.25       # no pixel-scale noise left


def test_a_glint_lifts_stretches_of_a_lash_above_the_skin_and_keeps_the_rest():
    image, alpha, skin = _lash_on_skin()
    glinted = lash_glint(image, alpha, _Always(), most=1.0)
    core = alpha == 1
    lifted = (glinted - skin).mean(2)[core]
    assert lifted.max() > 0.02                            # somewhere the lash is now lighter than the skin
    assert (glinted <= image + 1e-6)[core].mean() < 0.9   # and it is not a uniform change
    assert np.array_equal(glinted[alpha == 0], image[alpha == 0])


def test_shading_brightens_one_part_of_the_crop_and_shades_another():
    image, _, _ = _lash_on_skin()
    shaded = shading(image, _Always(), most=0.5)
    ratio = (shaded / image).mean(2)
    assert ratio.max() > 1.1 and ratio.min() < 0.9
    assert np.abs(np.diff(ratio, axis=1)).max() < 0.1     # a smooth field, not noise
    assert 0 <= shaded.min() and shaded.max() <= 1


def test_the_optional_steps_draw_nothing_when_off():
    image, alpha, _ = _lash_on_skin()
    rng = np.random.default_rng(1)
    state = rng.bit_generator.state
    assert lash_fade(image, alpha, rng, most=0.0) is image
    assert veil_toward_flat(image, rng, most=0.0) is image
    assert lash_glint(image, alpha, rng, most=0.0) is image
    assert shading(image, rng, most=0.0) is image
    assert rng.bit_generator.state == state     # so the default augmentations are as before


def test_augmentation_with_the_lighting_steps_keeps_shapes_ranges_and_the_matte():
    image, alpha, _ = _lash_on_skin()
    sample = {"image": image, "alpha": alpha}
    for k in range(6):
        plain = augment(sample, np.random.default_rng([4, k]), size=32)
        a = augment(sample, np.random.default_rng([4, k]), size=32, veil=0.3, fade=0.5, glint=0.7, shade=0.5)
        assert a["image"].shape == (32, 32, 3) and a["image"].dtype == np.float32
        assert 0 <= a["image"].min() and a["image"].max() <= 1
        assert np.array_equal(a["alpha"], plain["alpha"])  # the geometry is drawn first, the matte is kept
