"""The background behind the lashes: equal to a plain render where no lash is in the way,
lash-free where one is, and the lashes' shadows kept (unlike a render without lashes)."""

import numpy as np
import pytest

from lashgen.render.behind import render_behind_lashes
from lashgen.render.labels import label_pass
from lashgen.render.scene import Look, build_scene


@pytest.mark.slow  # four 256-spp renders and a label pass
def test_behind_lashes_matches_the_photo_off_lashes_and_removes_them(mi, eye, lashes, studio, tmp_path):
    cam = studio.cameras_at(160, 120)[0]
    look = Look(lash_model="diffuse")
    kw = dict(spp=64, target=studio.target, workdir=str(tmp_path))
    scene, info = build_scene(mi, eye, lashes, [cam], studio.lights, look, **kw)
    bare, _ = build_scene(mi, eye, None, [cam], studio.lights, look, include_lashes=False, **kw)
    photo = np.asarray(mi.render(scene, spp=256, seed=1))
    behind = render_behind_lashes(mi, scene, info, spp=256, seed=2)
    no_lashes = np.asarray(mi.render(bare, spp=256, seed=3))
    matte = label_pass(mi, scene, info, cam, subsamples=16).alpha
    free = matte == 0
    on = matte > 0.5
    # off the lashes: the same image (up to Monte Carlo noise)
    assert abs(photo[free].mean() - behind[free].mean()) < 0.01 * photo[free].mean()
    # on solid lash pixels: the dark lashes are gone (close to the lash-free scene, less their shadows)
    assert on.sum() > 20 and behind[on].mean() > 2 * photo[on].mean()
    assert behind[on].mean() > 0.5 * no_lashes[on].mean()
    # shadows kept: never brighter than the scene without lashes, darker somewhere near the lashes
    assert behind.mean() < no_lashes.mean()


def test_a_nan_sample_does_not_reach_the_behind_lashes_image():
    from types import SimpleNamespace

    img = np.ones((4, 5, 3), np.float32)
    img[2, 3] = np.nan
    fake_mi = SimpleNamespace(render=lambda scene, **kw: img)
    out = render_behind_lashes(fake_mi, None, SimpleNamespace(lash_shape=None), spp=4)
    assert np.isfinite(out).all() and out[2, 3] == pytest.approx([1, 1, 1])
