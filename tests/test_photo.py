"""The camera and photo pipeline: each step does what its name says, and degrade is reproducible."""

from dataclasses import fields

import numpy as np
import pytest

from lashgen.errors import LashgenError
from lashgen import photo
from lashgen.photo import PhotoSettings, degrade

STEPS = [f.name for f in fields(PhotoSettings) if f.name.startswith("p_")]  # each step's probability


def scene(h=96, w=128):
    """Skin-coloured ramp with a dark 2-px lash across it."""
    y, x = np.mgrid[0:h, 0:w].astype(np.float32)
    img = np.stack([0.75 + 0.1 * x / w, 0.55 + 0.05 * y / h, 0.45 + 0 * x], -1).astype(np.float32)
    img[:, 60:62] = 0.08
    return img


def test_every_step_keeps_shape_dtype_and_range():
    img, rng = scene(), np.random.default_rng(0)
    outs = [photo.blur(img, photo.disk_kernel(2.0)), photo.blur(img, photo.motion_kernel(5, 30)),
            photo.chromatic_aberration(img, 1.5), photo.vignette(img, 0.4),
            photo.exposure_and_noise(img, rng, ev=0.5, iso=3200), photo.bayer_demosaic(img),
            photo.white_balance(img, [1.2, 1.0, 0.8]), photo.tone_curve(img, 0.7), photo.sharpen(img, 1.0, 1.0),
            photo.resample(img, 0.3, rng), photo.jpeg(img, 60)]
    for out in outs:
        assert out.shape == img.shape and out.dtype == np.float32
        assert 0 <= out.min() and out.max() <= 1


def test_steps_at_zero_strength_leave_the_image():
    img = scene()
    for out in (photo.chromatic_aberration(img, 0.0), photo.vignette(img, 0.0), photo.tone_curve(img, 0.0),
                photo.sharpen(img, 0.0, 1.0), photo.white_balance(img, [1, 1, 1])):
        np.testing.assert_allclose(out, img, atol=2e-6)


def test_what_each_step_does():
    img = scene()
    # vignetting darkens the corners, not the centre
    v = photo.vignette(img, 0.5)
    assert v[0, 0].mean() < img[0, 0].mean() - 0.05 and abs(v[48, 64].mean() - img[48, 64].mean()) < 0.01
    # aberration splits red from blue at the frame's edge, and leaves green
    edge = scene()
    edge[:, 8:10] = 0.08
    ca = photo.chromatic_aberration(edge, 2.0)
    np.testing.assert_array_equal(ca[..., 1], edge[..., 1])
    assert np.abs(ca[:, 5:13, 0] - edge[:, 5:13, 0]).max() > 0.2 and np.abs(ca[:, 5:13, 2] - edge[:, 5:13, 2]).max() > 0.1
    # sharpening overshoots on both sides of the lash: halos brighter than the skin beside it
    sh = photo.sharpen(img, 1.5, 1.0)
    assert sh[:, 58, 0].mean() > img[:, 58, 0].mean() + 0.05 and sh[:, 60:62].mean() < img[:, 60:62].mean()
    # demosaicing a flat colour gives it back; on the lash it leaves colour fringes
    flat = np.full((16, 16, 3), 0.5, np.float32)
    np.testing.assert_allclose(photo.bayer_demosaic(flat), flat, atol=1e-4)
    d = photo.bayer_demosaic(img)
    assert np.abs(d[8:-8, 58:64] - img[8:-8, 58:64]).max() > 0.05
    # noise grows with ISO
    rng = np.random.default_rng(1)
    low = np.std(photo.exposure_and_noise(img, rng, ev=0, iso=100) - img)
    high = np.std(photo.exposure_and_noise(img, rng, ev=0, iso=6400) - img)
    assert high > 4 * low
    # an enlarged small image loses the lash's edge: the lash comes back wider and paler
    r = photo.resample(img, 0.25, np.random.default_rng(2))
    assert r[:, 60:62].mean() > img[:, 60:62].mean() + 0.1


def test_degrade_is_reproducible_and_off_leaves_a_render_alone():
    img = scene()
    a = degrade(img, np.random.default_rng([3, 7]))
    np.testing.assert_array_equal(a, degrade(img, np.random.default_rng([3, 7])))
    assert not np.array_equal(a, degrade(img, np.random.default_rng([3, 8])))
    np.testing.assert_array_equal(degrade(img, np.random.default_rng(0), PhotoSettings.off(), sensor=False), img)
    # every step on: the photo still shows the lash darker than the skin
    every = PhotoSettings.from_dict({k: 1.0 for k in STEPS} | {"p_motion": 0.0})
    out = degrade(img, np.random.default_rng(4), every)
    assert out[:, 60:62].mean() < out[:, 20:40].mean() - 0.1


def test_settings_are_checked_by_name_and_range():
    with pytest.raises(LashgenError, match=r"photo.p_jpeg: 1.5 is outside the allowed range \[0, 1\]"):
        PhotoSettings.from_dict({"p_jpeg": 1.5})
    with pytest.raises(LashgenError, match=r"^photo.jpeg_quality: low 95 is above high 50; must be a range \[low, high\] "
                                           r"in \[10, 100\]$"):
        PhotoSettings.from_dict({"jpeg_quality": [95, 50]})
    with pytest.raises(LashgenError, match=r"^p.json: photo.iso: \[10, 400\] is outside the allowed range \[25, 102400\]$"):
        PhotoSettings.from_dict({"iso": [10, 400]}, source="p.json")
    with pytest.raises(LashgenError, match="photo.blur: unknown setting"):
        PhotoSettings.from_dict({"blur": 1})
    with pytest.raises(LashgenError, match=r"vignette: \[0.1\] must be a range \[low, high\] in \[0, 0.95\]"):
        PhotoSettings(vignette=(0.1,))
    s = PhotoSettings.from_dict({"iso": [200, 400], "p_jpeg": 1})
    assert s.iso == (200.0, 400.0) and all(type(x) is float for x in s.iso) and type(s.p_jpeg) is float
    assert s.defocus_radius == PhotoSettings().defocus_radius  # a partial dict keeps the other defaults
    off = PhotoSettings.off()
    assert all(getattr(off, k) == 0.0 for k in STEPS) and off.iso == PhotoSettings().iso
