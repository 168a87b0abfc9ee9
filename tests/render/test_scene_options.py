"""build_scene's options for the appearance fit: lashes given as curves, a grey stand-in
eye read from an OBJ, the sentinel curve placed where asked, the lash shape found by id."""

import numpy as np
import pytest

from lashgen.errors import LashgenError
from lashgen.render.scene import (CURVE_SEGMENT_BUCKET, LASH_SHAPE_ID, LashCurves, Look, SceneInfo, build_scene,
                                  sentinel_curve)


def test_sentinel_rows_and_control_points_follow_the_lashes():
    s = sentinel_curve([1.0, 2.0, 3.0], 18)
    assert s.shape == (18, 4) and np.allclose(s[:, :2], [1.0, 2.0]) and np.allclose(np.diff(s[:, 2]), 1e-3)
    info = SceneInfo(sentinel=s)
    ctrl = np.random.default_rng(0).normal(size=(5, 18, 4))
    flat = info.curve_parameter(ctrl)
    assert flat.dtype == np.float32 and flat.size == 6 * 18 * 4
    np.testing.assert_allclose(flat.reshape(6, 18, 4)[:5], ctrl, rtol=1e-6)
    rows = np.arange(5 * 15 * 3, dtype=float).reshape(-1, 3)
    full = info.texture_rows(rows)
    assert len(full) == 6 * 15 and (full[75:] == rows[-1]).all()  # the sentinel's 15 segments


def _quad_obj(path):
    path.write_text("v -30 -30 30\nv 30 -30 30\nv 30 30 30\nv -30 30 30\nf 1 3 2\nf 1 4 3\n")  # faces -z
    return path


def test_curves_over_a_stand_in_eye(mi, tmp_path, monkeypatch):
    import tempfile

    from lashgen.camera import Camera, look_at

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    cam = Camera(64, 48, 30.0, look_at([0, 0, 0], [0, 0, 1], [0, 1, 0]), focus_distance=20.0)
    pts = np.stack([np.linspace(-2, 2, 18), np.zeros(18), np.full(18, 20.0)], 1)
    ctrl = np.concatenate([pts, np.full((18, 1), 0.2)], 1)[None]
    curves = LashCurves(ctrl, np.full((15, 3), 0.1))
    look = Look(lash_model="diffuse")
    env = [{"name": "env", "type": "environment", "top": 1.0, "bottom": 1.0}]
    obj = _quad_obj(tmp_path / "eye.obj")
    scene, info = build_scene(mi, None, curves, [cam], env, look, spp=4, include_eye=False, stand_in_eye=obj,
                              sentinel_at=[0, 0, -1e4])
    assert info.lash_shape.id() == LASH_SHAPE_ID and info.lash_count == 1 and info.segments_per_lash == 15
    params = mi.traverse(scene)
    assert info.lash_curve_key in params and info.lash_texture_key == "lashes.bsdf.reflectance.data"
    # the lash and the sentinel, which pads the shape to CURVE_SEGMENT_BUCKET segments
    assert len(params[info.lash_curve_key]) == (18 + len(info.sentinel)) * 4
    assert 15 + len(info.sentinel) - 3 == CURVE_SEGMENT_BUCKET
    assert params[info.lash_texture_key].shape[0] == CURVE_SEGMENT_BUCKET  # one row per segment
    img = np.asarray(mi.render(scene, spp=4))
    from lashgen.render.scene import STAND_IN_EYE_ALBEDO

    # the quad has the stand-in's colour, the lash in front of it its own grey albedo 0.1
    # under a uniform white sky (radiance ~ albedo: 0.11 measured, 0.25/0.21/0.18 the quad)
    quad, lash = img[2, 2], img[24, 32]
    np.testing.assert_allclose(quad / quad[0], np.divide(STAND_IN_EYE_ALBEDO, STAND_IN_EYE_ALBEDO[0]), rtol=0.05)
    np.testing.assert_allclose(lash, lash.mean(), rtol=0.03)
    assert lash.mean() < 0.6 * quad.mean()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith("lashgen-")]  # curve folder removed
    with pytest.raises(LashgenError, match="need sentinel_at"):
        build_scene(mi, None, curves, [cam], env, look, include_eye=False, stand_in_eye=obj)


@pytest.mark.parametrize("kind", ["ring", "procedural_environment"])
def test_power_light_sampling_weighs_every_light_kind_synth_draws(mi, kind):
    """synth's ring and procedural-interior lights get a sampling weight from their power
    (a ring: radiance x annulus area / distance^2; the interior: its mean radiance x pi)."""
    from lashgen.render.scene import light_dicts, light_power

    ring = {"name": "ring", "type": "ring", "position": [0, 0, 200], "target": [0, 0, 0], "radius": 150,
            "width": 20, "radiance": 4.0, "colour_temperature": 5600}
    env = {"name": "interior", "type": "procedural_environment", "seed": 3, "strength": 2.0,
           "colour_temperature": 6500}
    room = {"name": "room", "type": "environment", "top": 0.05, "bottom": 0.02, "colour_temperature": 6500}
    lights = [ring, room] if kind == "ring" else [env]
    assert light_power(ring, [0, 0, 0]) == pytest.approx(4.0 * 2 * np.pi * 150 * 20 / 200 ** 2)
    assert light_power(env, [0, 0, 0]) > 0
    scene = mi.load_dict({"type": "scene", **light_dicts(mi, lights, [0, 0, 0], sampling="power")})
    assert len(scene.emitters()) == len(lights)
