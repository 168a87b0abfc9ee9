import json

import pytest

from lashgen.errors import LashgenError
from lashgen.synth.config import defaults, load_config, validate


def test_defaults_lie_inside_their_bounds_and_the_models_ranges(tmp_path):
    """Every default range is ordered and inside its allowed bounds (checked here, not by
    validate, which starts from the defaults); the eye ranges are ones the morphology
    accepts; a file holding the defaults loads back to them."""
    from lashgen.eye.morphology import Morphology
    from lashgen.render.textures import IRIS_COLOURS
    from lashgen.synth.config import SECTIONS, section_fields

    for sec in SECTIONS:
        for f in section_fields(sec):
            default, bounds = defaults()[sec][f.name], f.metadata["range"]
            if None in bounds or default is None:
                continue
            lo, hi = (default if isinstance(default, list) else [default, default])
            assert bounds[0] <= lo <= hi <= bounds[1], (sec, f.name)
    spec = Morphology.spec()
    for key in ("fissure_width", "canthal_tilt", "pupil_radius", "iris_radius", "upper_lid_cover"):
        lo, hi = defaults()["eye"][key]
        assert spec[key][1] <= lo < hi <= spec[key][2], key
    iris = defaults()["look"]["iris"]
    assert set(iris) <= set(IRIS_COLOURS) and sum(iris.values()) == pytest.approx(1.0)
    p = tmp_path / "c.json"
    p.write_text(json.dumps({"version": 1, **defaults()}))
    assert load_config(p) == defaults() == validate({})


def test_partial_config_overrides_only_its_keys(tmp_path):
    p = tmp_path / "c.json"
    p.write_text(json.dumps({"version": 1, "camera": {"yaw": [-5, 5]}, "look": {"lash_model": "diffuse"}}))
    cfg = load_config(p)
    assert cfg["camera"]["yaw"] == [-5.0, 5.0] and cfg["camera"]["pitch"] == defaults()["camera"]["pitch"]
    assert cfg["look"]["lash_model"] == "diffuse"


@pytest.mark.parametrize("cfg,message", [
    ({"camera": {"yaw": [10, -10]}},
     r"c.json: camera.yaw: low 10 is above high -10; must be a range \[low, high\] in \[-80, 80\] \(deg\)$"),
    ({"camera": {"yaw": [-100, 10]}}, r"camera.yaw: \[-100, 10\] is outside the allowed range \[-80, 80\]"),
    ({"camera": {"zoom": 2}}, r"c.json: camera.zoom: unknown setting \(known: distance"),
    ({"lens": {}}, r"c.json: lens: unknown section"),
    ({"image": {"spp": 0}}, r"image.spp: 0 is outside the allowed range \[1, 65536\]"),
    ({"image": {"width": 64.5}}, r"image.width: 64.5 must be an integer in \[16, 8192\]"),
    ({"image": {"lash_spp": 10}}, r"c.json: image.lash_spp: 10 must be a square number \(0, 1, 4, 9, 16"),
    ({"image": {"lash_spp": -4}}, r"image.lash_spp: -4 is outside the allowed range \[0, 4096\]"),
    ({"image": {"eye_spp": 50}}, r"c.json: image.eye_spp: 50 must be a square number"),
    ({"image": {"lash_threshold": 1.5}}, r"image.lash_threshold: 1.5 is outside the allowed range \[0, 1\]"),
    ({"image": {"exr": 1}}, r"image.exr: 1 must be true or false"),
    ({"image": {"sampler": "sobol"}}, r"c.json: image.sampler: 'sobol' must be one of independent, stratified"),
    ({"look": {"lash_model": "fur"}}, r"look.lash_model: 'fur' must be one of hair, diffuse"),
    ({"image": {"denoise": "yes"}}, r"c.json: image.denoise: 'yes' must be one of off, color, guided"),
    ({"image": {"light_sampling": "mis"}}, r"c.json: image.light_sampling: 'mis' must be one of uniform, power"),
    ({"look": {"iris": {"purple": 1}}}, r"look.iris: must map colours"),
    ({"eye": {"open": 0.9, "half_closed": 0.5}}, r"eye.open \+ eye.half_closed: must not exceed 1"),
    ({"eye": {"open_aperture": [0.5, 1.2]}}, r"eye.open_aperture: \[0.5, 1.2\] is outside the allowed range \[0, 1\]"),
    ({"eye": {"half_closed_aperture_sd": -0.1}}, r"eye.half_closed_aperture_sd: -0.1 is outside the allowed range"),
    ({"version": 3}, r"version: 3 is not supported"),
    ({"lighting": {"kinds": {"candle": 1}}}, r"lighting.kinds: must map kinds \(rig, environment, window, ring\)"),
    ({"lighting": {"kinds": {"ring": 0}}}, r"lighting.kinds: must map kinds"),
    ({"skin": {"translucency": [0.2, 1.5]}}, r"skin.translucency: \[0.2, 1.5\] is outside the allowed range \[0, 1\]"),
    ({"hair": {"brow_density": [-1, 1]}}, r"hair.brow_density: \[-1, 1\] is outside the allowed range"),
    ({"camera": {"fov": [11, 12, 13]}}, r"c.json: camera.fov: \[11, 12, 13\] must be a range \[low, high\] in \[2, 60\]"),
    ({"camera": {"fov": [11, True]}}, r"camera.fov: \[11, True\] must be a range"),
    ({"eye": {"fissure_height": 9}}, r"eye.fissure_height: 9 must be a range \[low, high\] in \[6, 14\] \(mm\), or null"),
    ({"camera": {"version": 1}}, r"c.json: camera.version: unknown setting"),
    ({"camera": [1, 2]}, r"c.json: section camera must be a JSON object$"),
    ({"photo": {"iso": [100, 200]}}, r"c.json: photo.iso: unknown setting"),  # the sensor is the exposure section
    ({"lighting": {"kinds": [1]}}, r"c.json: lighting.kinds: \[1\] must be an object$"),
    ({"person": {"prior": 3}}, r"c.json: person.prior: 3 must be a string, or null$"),
])
def test_bad_configs_name_file_key_and_range(tmp_path, cfg, message):
    p = tmp_path / "c.json"
    p.write_text(json.dumps(cfg))
    with pytest.raises(LashgenError, match=message) as e:
        load_config(p)
    assert "\n" not in str(e.value)


def test_a_config_is_plain_json_types_as_the_file_would_write_them():
    """Ranges come back as lists of floats, integers as ints (64.0 as 64), numbers as floats,
    whatever the file wrote; an optional range is null or a range."""
    cfg = validate({"image": {"width": 64.0, "lash_threshold": 0}, "camera": {"yaw": [-5, 5]},
                    "eye": {"fissure_height": [8, 9.5]}, "photo": {"p_jpeg": 1}})
    assert cfg["image"]["width"] == 64 and type(cfg["image"]["width"]) is int
    assert type(cfg["image"]["lash_threshold"]) is float and type(cfg["photo"]["p_jpeg"]) is float
    assert cfg["camera"]["yaw"] == [-5.0, 5.0] and all(type(x) is float for x in cfg["camera"]["yaw"])
    assert cfg["eye"]["fissure_height"] == [8.0, 9.5] and validate({})["eye"]["fissure_height"] is None
    for sec, keys in validate({}).items():
        for key, value in keys.items():
            assert type(value) in (int, float, bool, str, list, dict, type(None)), (sec, key)
            assert not isinstance(value, list) or all(type(x) is float for x in value), (sec, key)
    assert json.loads(json.dumps(cfg)) == cfg


def test_render_options_match_the_renderer_and_a_denoiser_needs_its_package(monkeypatch):
    import sys

    from lashgen.render.denoise import DENOISE_MODES
    from lashgen.render.scene import LIGHT_SAMPLING
    from lashgen.synth import config

    assert config.DENOISE_MODES == DENOISE_MODES and config.LIGHT_SAMPLING == LIGHT_SAMPLING
    cfg = validate({"image": {"light_sampling": "power", "denoise": "off"}})
    assert cfg["image"]["light_sampling"] == "power"
    monkeypatch.setitem(sys.modules, "pyoidn", None)
    with pytest.raises(LashgenError, match=r"^run.json: image.denoise needs Open Image Denoise: pip install"):
        validate({"image": {"denoise": "guided"}}, source="run.json")


def test_several_config_files_merge_in_order_and_errors_name_their_file(tmp_path):
    a, b, bad = tmp_path / "a.json", tmp_path / "b.json", tmp_path / "bad.json"
    a.write_text(json.dumps({"image": {"spp": 4, "width": 320}, "hair": {"stray": 0.0}}))
    b.write_text(json.dumps({"image": {"spp": 9}, "lashes": {"mascara": 1.0}}))
    cfg = load_config([a, b])
    assert cfg["image"]["spp"] == 9 and cfg["image"]["width"] == 320  # b overrides a key by key
    assert cfg["hair"]["stray"] == 0.0 and cfg["lashes"]["mascara"] == 1.0
    assert cfg["hair"]["brow_density"] == defaults()["hair"]["brow_density"]
    bad.write_text(json.dumps({"photo": {"p_jpeg": 2}}))
    with pytest.raises(LashgenError, match=r"bad.json: photo.p_jpeg: 2 is outside the allowed range \[0, 1\]"):
        load_config([a, bad])
