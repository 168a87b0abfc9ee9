import sys

import numpy as np
import pytest

from lashgen.errors import LashgenError
from lashgen.render.denoise import DENOISE_MODES, guided_integrator, render_rgb, require_oidn, split_guided


def test_a_missing_pyoidn_is_one_clear_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "pyoidn", None)  # import pyoidn now raises ImportError
    with pytest.raises(LashgenError, match=r"image.denoise needs Open Image Denoise: pip install 'lashgen\[denoise\]'"):
        require_oidn()


def test_guided_render_holds_colour_albedo_and_unit_normals(mi, small_scene):
    scene, _, _ = small_scene
    path = {"type": "path", "max_depth": 8, "rr_depth": 5}
    img = np.asarray(mi.render(scene, spp=2, seed=1, integrator=mi.load_dict(guided_integrator(path))))
    colour, albedo, normal = split_guided(img)
    assert img.shape[2] == 9 and colour.shape == albedo.shape == normal.shape == img.shape[:2] + (3,)
    hit = np.abs(normal).sum(axis=2) > 0
    assert hit.mean() > 0.5  # the eye region fills the frame
    # a pixel's normal is the mean of its samples' unit normals: at most 1 long, ~1 on smooth skin
    length = np.linalg.norm(normal[hit], axis=1)
    assert length.max() <= 1.0 + 1e-4 and np.median(length) > 0.95


@pytest.mark.parametrize("mode", [m for m in DENOISE_MODES if m != "off"])
def test_denoising_brings_a_noisy_render_closer_to_a_high_spp_one(mi, small_scene, mode):
    pytest.importorskip("pyoidn")
    scene, _, _ = small_scene
    ref = render_rgb(mi, scene, spp=256, seed=7)
    noisy = render_rgb(mi, scene, spp=4, seed=3)
    clean = render_rgb(mi, scene, spp=4, seed=3, denoise_mode=mode)
    assert clean.shape == noisy.shape and clean.dtype == np.float32 and (clean >= 0).all()
    rmse = [float(np.sqrt(np.mean((x - ref) ** 2))) for x in (noisy, clean)]
    assert rmse[1] < 0.6 * rmse[0], rmse
    assert abs(clean.mean() / ref.mean() - 1.0) < 0.03  # no loss of brightness


def test_an_unknown_mode_is_refused(mi, small_scene):
    with pytest.raises(LashgenError, match="denoise 'fast': not one of off, color, guided"):
        render_rgb(mi, small_scene[0], spp=1, seed=0, denoise_mode="fast")
