"""Image handling (lashgen/image.py): the sRGB transfer functions against the IEC 61966-2-1
formula, PNG / EXR round trips, exposure and sensor noise statistics."""

import os

import cv2
import numpy as np
import pytest

from lashgen.image import (add_sensor_noise, auto_exposure, luminance, read_exr, read_png, srgb_decode, srgb_encode,
                           to_png8, write_exr, write_png)


def iec_encode(linear):
    """IEC 61966-2-1 sRGB encoding, written out: 12.92 L up to 0.0031308, then
    1.055 L^(1/2.4) - 0.055."""
    linear = np.asarray(linear, dtype=np.float64)
    return np.where(linear <= 0.0031308, 12.92 * linear, 1.055 * np.power(linear, 1 / 2.4) - 0.055)


@pytest.mark.parametrize("linear,encoded", [
    (0.0, 0.0), (0.0031308, 0.040449936), (0.01, 0.099852823), (0.18, 0.461356129), (0.5, 0.735356983),
    (1.0, 1.0),
])
def test_srgb_encoding_matches_the_iec_formula_at_known_points(linear, encoded):
    assert float(srgb_encode(np.array(linear))) == pytest.approx(encoded, abs=1e-8)
    assert float(srgb_decode(np.array(encoded))) == pytest.approx(linear, abs=1e-8)


def test_srgb_encode_decode_round_trip_and_clipping():
    x = np.linspace(0, 1, 2001)
    assert np.allclose(srgb_encode(x), iec_encode(x), atol=1e-7)
    assert np.allclose(srgb_decode(srgb_encode(x)), x, atol=1e-9)
    assert (np.diff(srgb_encode(x)) > 0).all()  # strictly increasing
    assert np.allclose(srgb_encode(np.array([-0.5, 2.0])), [0.0, 1.0], atol=1e-12)  # clipped to [0, 1]
    assert np.allclose(srgb_decode(np.array([-0.5, 2.0])), [0.0, 1.0], atol=1e-12)


def test_png8_is_the_rounded_encoding():
    x = np.array([[[0.0, 0.0031308, 0.18], [0.5, 1.0, 3.0]]])
    assert np.array_equal(to_png8(x), np.round(iec_encode(np.clip(x, 0, 1)) * 255).astype(np.uint8))
    assert to_png8(x).dtype == np.uint8


def test_png_round_trip_keeps_rgb_order_and_depth(tmp_path):
    rgb = np.zeros((5, 7, 3), np.uint8)
    rgb[..., 0] = 200  # red
    write_png(tmp_path / "a.png", rgb)
    assert np.array_equal(read_png(tmp_path / "a.png"), rgb)
    assert cv2.imread(str(tmp_path / "a.png"))[0, 0].tolist() == [0, 0, 200]  # stored as a red PNG
    ids = np.arange(35, dtype=np.uint16).reshape(5, 7) * 1000
    write_png(tmp_path / "ids.png", ids)
    back = read_png(tmp_path / "ids.png")
    assert back.dtype == np.uint16 and np.array_equal(back, ids)
    assert sorted(os.listdir(tmp_path)) == ["a.png", "ids.png"]  # no temporary files left
    with pytest.raises(OSError, match="cannot read image"):
        read_png(tmp_path / "missing.png")


def test_exr_round_trip_is_exact_float32(tmp_path):
    rng = np.random.default_rng(0)
    rgb = rng.uniform(0, 50, (6, 9, 3)).astype(np.float32)
    z = rng.uniform(100, 200, (6, 9)).astype(np.float32)
    write_exr(tmp_path / "x.exr", {"RGB": rgb, "Z": z})
    back = read_exr(tmp_path / "x.exr")
    assert np.array_equal(back["RGB"], rgb) and np.array_equal(back["Z"], z)
    assert os.listdir(tmp_path) == ["x.exr"]


def test_luminance_weights_are_rec709():
    assert float(luminance(np.ones(3))) == pytest.approx(1.0)
    assert luminance(np.eye(3)).tolist() == pytest.approx([0.2126, 0.7152, 0.0722])


def test_auto_exposure_puts_the_percentile_at_the_target():
    img = np.random.default_rng(1).uniform(0, 4, (50, 60, 3))
    s = auto_exposure(img, percentile=99.0, target=0.85)
    assert np.percentile(luminance(img * s), 99.0) == pytest.approx(0.85, rel=1e-9)
    assert auto_exposure(np.zeros((4, 4, 3))) == pytest.approx(0.85 / 1e-8)  # black image: finite


def test_sensor_noise_is_unbiased_poisson_gaussian():
    rng = np.random.default_rng(2)
    level = np.full((200, 200, 3), 0.3, np.float32)
    noisy = add_sensor_noise(level, rng, full_well=2000.0, read_noise=2.0)
    expected_sd = np.sqrt(0.3 * 2000 + 2.0 ** 2) / 2000  # shot + read noise, in image units
    assert noisy.mean() == pytest.approx(0.3, abs=4 * expected_sd / np.sqrt(noisy.size))
    assert noisy.std() == pytest.approx(expected_sd, rel=0.02)
    dark = add_sensor_noise(np.zeros((100, 100, 3)), rng)
    assert dark.min() >= 0.0  # clipped at black


def test_non_finite_pixels_take_their_finite_neighbours_mean():
    from lashgen.image import fill_nonfinite

    img = np.ones((6, 7, 3), np.float32)
    img[2, 3] = [np.nan, 1.0, 1.0]
    img[0, 0] = np.inf
    img[4:6, 5:7] = 2.0
    img[5, 6] = np.nan
    out, count = fill_nonfinite(img)
    assert count == 3 and np.isfinite(out).all()
    assert np.allclose(out[2, 3], 1.0) and np.allclose(out[0, 0], 1.0)
    assert np.allclose(out[5, 6], (2.0 * 3) / 3)  # its three finite neighbours are all 2
    untouched = np.isfinite(img).all(axis=-1)
    assert np.array_equal(out[untouched], img[untouched])
    same, none = fill_nonfinite(np.zeros((2, 2, 3), np.float32))
    assert none == 0 and np.array_equal(same, np.zeros((2, 2, 3)))
