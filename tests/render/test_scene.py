"""The Mitsuba scene builder (lashgen/render/scene.py): the lash curve file and its sentinel,
per-segment colours, lights, sensors, and each lash rendered in its own colour."""

import numpy as np
import pytest

from lashgen.camera import Camera, look_at
from lashgen.errors import LashgenError
from lashgen.image import luminance
from lashgen.model.prior import melanin_sigma_a
from lashgen.render.curves import bspline_eval
from lashgen.render.labels import label_pass
from lashgen.render.scene import (CURVE_SEGMENT_BUCKET, LASH_SAMPLES, LashCurves, Look, build_scene, lash_curves,
                                  lash_segment_colours, light_dicts, sensor_dict, sentinel_curve, vertex_normals,
                                  write_lash_curves)


def read_curves(path):
    """The curve file's curves: list of (k, 4) arrays [x, y, z, radius]."""
    blocks = path.read_text().strip().split("\n\n")
    return [np.array([[float(v) for v in line.split()] for line in b.strip().splitlines()]) for b in blocks]


def test_look_rejects_unknown_models_and_iris_colours():
    with pytest.raises(LashgenError, match=r"^lash_model: 'fur' is not one of hair, diffuse$"):
        Look(lash_model="fur")
    with pytest.raises(LashgenError, match=r"^iris_colour: 'violet' is not one of brown, dark-brown"):
        Look(iris_colour="violet")


def test_curve_file_holds_every_lash_and_a_sentinel_out_of_reach(lashes, eye, tmp_path):
    path = tmp_path / "lashes.txt"
    curves = lash_curves(lashes, Look())
    segments = write_lash_curves(curves, path, sentinel=sentinel_curve(eye.eyeball_center, LASH_SAMPLES + 2))
    read = read_curves(path)
    assert segments == len(lashes) * (LASH_SAMPLES - 1)
    assert len(read) == len(lashes) + 1 and all(len(c) == LASH_SAMPLES + 2 for c in read)
    # the uniform cubic B-spline of each curve passes through the lash's centre line and radii
    pts, _ = lashes.curves(LASH_SAMPLES)
    ev = bspline_eval(np.stack(read[:-1]), np.linspace(0, 1, LASH_SAMPLES))
    assert np.abs(ev[..., :3] - pts).max() < 1e-4 and np.abs(ev[..., 3] - lashes.radii(LASH_SAMPLES)).max() < 1e-6
    # the sentinel: a tiny curve at the eyeball centre, inside the opaque eyeball (mitsuba-notes.md)
    sentinel = read[-1]
    assert np.abs(sentinel[:, :3] - eye.eyeball_center).max() < 0.02 and (sentinel[:, 3] <= 1e-4).all()
    assert np.linalg.norm(eye.eyeball_center - pts.reshape(-1, 3), axis=1).min() > eye.eyeball_radius


def test_segment_colours_are_the_mean_of_their_end_points(lashes):
    n, s = len(lashes), LASH_SAMPLES - 1
    diffuse = lash_segment_colours(lashes, Look(lash_model="diffuse")).reshape(n, s, 3)
    alb = lashes.albedos(LASH_SAMPLES)
    assert np.allclose(diffuse, 0.5 * (alb[:, 1:] + alb[:, :-1]))
    hair = lash_segment_colours(lashes, Look(lash_model="hair")).reshape(n, s, 3)
    mel = lashes.melanins(LASH_SAMPLES)
    sigma = melanin_sigma_a(mel[..., 0], mel[..., 1])
    assert np.allclose(hair, 0.5 * (sigma[:, 1:] + sigma[:, :-1]))
    assert (hair[..., 2] > hair[..., 0]).all()  # melanin absorbs blue most


def test_lights_have_unit_luminance_colour_times_radiance(mi, studio):
    lights = light_dicts(mi, studio.lights, studio.target, scale=2.0)
    assert set(lights) == {f"light_{x['name']}" for x in studio.lights if x["type"] == "rectangle"} | \
        {f"env_{x['name']}" for x in studio.lights if x["type"] == "environment"}
    for light in studio.lights:
        if light["type"] == "rectangle":
            rgb = np.array(lights[f"light_{light['name']}"]["emitter"]["radiance"]["value"])
            assert luminance(rgb) == pytest.approx(2.0 * light["radiance"], rel=1e-6)
    warm, white = (light_dicts(mi, [{"type": "rectangle", "position": [0, 0, 100], "size": [10, 10], "radiance": 1.0,
                                     "colour_temperature": t}], [0, 0, 0])["light_light0"]["emitter"]["radiance"]["value"]
                   for t in (2700, 6500))
    assert np.allclose(white, 1.0, atol=0.03)  # 6500 K is (nearly) sRGB's D65 white
    assert warm[0] > 1.2 > 0.8 > warm[2]  # tungsten is orange


def test_sensor_is_a_thin_lens_only_with_an_aperture(mi):
    cam = Camera(64, 48, 12.0, look_at([0, 0, 150], [0, 0, 0], [0, 1, 0]), 1.5, 140.0)
    d = sensor_dict(mi, cam, spp=8, seed=3)
    assert d["type"] == "thinlens" and d["aperture_radius"] == 1.5 and d["focus_distance"] == 140.0
    assert d["film"]["width"] == 64 and d["sampler"]["sample_count"] == 8 and d["fov_axis"] == "x"
    cam.aperture_radius = 0.0
    assert sensor_dict(mi, cam, spp=8)["type"] == "perspective"


def test_built_scene_holds_the_eye_the_lash_curve_and_one_sensor_per_camera(mi, eye, lashes, studio, tmp_path):
    cams = studio.cameras_at(32, 24) * 2
    scene, info = build_scene(mi, eye, lashes, cams, studio.lights, Look(), spp=1, target=studio.target,
                              workdir=str(tmp_path))
    assert len(scene.sensors()) == 2 and info.lash_count == len(lashes)
    meshes = [s for s in scene.shapes() if s.is_mesh()]
    assert len(meshes) >= len(eye.meshes)  # the eye's meshes (and the rectangle lights)
    assert info.lash_shape is not None and info.lash_shape.id() == "lashes"
    ctrl = np.asarray(mi.traverse(scene)["lashes.control_points"])
    # every lash, then the sentinel, which pads the shape to a power of two >= CURVE_SEGMENT_BUCKET segments
    assert len(ctrl) == (len(lashes) * (LASH_SAMPLES + 2) + len(info.sentinel)) * 4
    segments = len(lashes) * (LASH_SAMPLES - 1) + len(info.sentinel) - 3
    assert segments >= CURVE_SEGMENT_BUCKET and segments & (segments - 1) == 0
    assert len(info.sentinel) >= LASH_SAMPLES + 2
    assert len(info.curve_parameter(np.asarray(ctrl).reshape(-1, 4)[:len(lashes) * (LASH_SAMPLES + 2)]
                                    .reshape(len(lashes), LASH_SAMPLES + 2, 4))) == len(ctrl)
    assert np.array_equal(info.eyelid, lashes.eyelid)
    bare, bare_info = build_scene(mi, eye, lashes, cams[:1], studio.lights, Look(), spp=1, target=studio.target,
                                  include_lashes=False, workdir=str(tmp_path / "bare"))
    assert bare_info.lash_shape is None and bare_info.lash_count == 0
    assert all(s.is_mesh() for s in bare.shapes())


def test_each_lash_renders_in_its_own_colour(mi, lashes, tmp_path):
    """Diffuse lashes alone in a uniform white environment reflect albedo x environment
    radiance (less what other lashes hide): on pixels a lash covers fully, the render has
    that lash's colour, which checks the per-segment colour texture's indexing (lash i ->
    its own rows)."""
    rng = np.random.default_rng(0)
    sub = lashes.subset(np.arange(len(lashes)) % 3 == 0)
    sub.thickness = sub.thickness * 4.0  # wide enough to cover whole pixels
    colour = rng.uniform(0.15, 0.85, (len(sub), 3))
    sub.albedo = np.repeat(colour[:, None], sub.albedo.shape[1], axis=1)
    eye_stub = type("Eye", (), {"eyeball_center": np.zeros(3), "meshes": {}})()
    tip = sub.curves(LASH_SAMPLES)[0][:, LASH_SAMPLES // 2].mean(axis=0)
    cam = Camera(160, 120, 8.0, look_at(tip + [0, 0, 160], tip, [0, 1, 0]))  # 0.14 mm per pixel
    env = [{"type": "environment", "top": 1.0, "bottom": 1.0, "colour_temperature": 6500}]
    scene, info = build_scene(mi, eye_stub, sub, [cam], env, Look(lash_model="diffuse"), spp=64, max_depth=2,
                              include_eye=False, workdir=str(tmp_path))
    img = np.asarray(mi.render(scene, seed=1))
    lab = label_pass(mi, scene, info, cam, subsamples=16)
    background = img[lab.alpha == 0].mean(axis=0)
    assert np.allclose(background, 1.0, atol=0.05)
    solid = lab.alpha > 0.99
    ids = lab.instances[solid].astype(int) - 1
    assert solid.sum() > 200 and len(np.unique(ids)) > 10
    expected = colour[ids] * background
    got = img[solid]

    def angle(a, b):  # degrees between RGB directions (chromaticity, not brightness)
        cos = (a * b).sum(axis=1) / np.linalg.norm(a, axis=1) / np.linalg.norm(b, axis=1)
        return np.degrees(np.arccos(np.clip(cos, -1, 1)))

    # the lash's own hue (measured: median 0.02 deg, 90th percentile 5 deg where another
    # lash crosses in front), far from a neighbour's (27 deg on average)
    own = angle(got, expected)
    assert np.median(own) < 1.0 and np.mean(own < 2.0) > 0.7
    assert np.mean(angle(got, colour[(ids + 1) % len(colour)] * background)) > 15.0
    # brightness: albedo x environment, less what neighbouring lashes hide of the sky
    # (measured ratio median 0.89, 95th percentile 1.03)
    ratio = got.sum(axis=1) / expected.sum(axis=1)
    assert 0.8 < np.median(ratio) < 1.0 and np.percentile(ratio, 95) < 1.06


def test_vertex_normals_of_a_sphere_point_outwards_and_repeat_bit_for_bit():
    # a UV sphere of radius 3: every vertex normal is the vertex direction
    th, ph = np.meshgrid(np.linspace(0.2, np.pi - 0.2, 20), np.linspace(0, 2 * np.pi, 40, endpoint=False),
                         indexing="ij")
    verts = 3 * np.stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)], axis=-1).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(19), np.arange(40), indexing="ij")
    a, b = i * 40 + j, i * 40 + (j + 1) % 40
    c, d = a + 40, b + 40
    faces = np.concatenate([np.stack([a, c, b], -1).reshape(-1, 3), np.stack([b, c, d], -1).reshape(-1, 3)])
    n = vertex_normals(verts, faces)
    inner = (i.ravel() > 0) & (i.ravel() < 19)  # rows with faces on both sides
    expected = verts / 3
    cos = np.einsum("ij,ij->i", n[:19 * 40][inner[:19 * 40]], expected[:19 * 40][inner[:19 * 40]])
    assert cos.min() > 0.9995
    assert np.allclose(np.linalg.norm(n, axis=1), 1, atol=1e-6)
    assert vertex_normals(verts, faces).tobytes() == n.tobytes()


def test_two_builds_of_one_scene_have_identical_normals(mi, eye, studio):
    cam = studio.cameras_at(40, 30)[0]
    built = [build_scene(mi, eye, None, [cam], studio.lights, Look(), spp=1, target=studio.target)[0]
             for _ in range(2)]
    normals = [{k: np.asarray(v).tobytes() for k, v in mi.traverse(s).items() if k.endswith("vertex_normals")}
               for s in built]
    assert normals[0] and normals[0] == normals[1]


def test_power_light_sampling_picks_lights_by_their_share_and_keeps_the_image(mi, eye, lashes, studio, small_scene):
    from lashgen.render.scene import light_power

    uniform = light_dicts(mi, studio.lights, studio.target)
    power = light_dicts(mi, studio.lights, studio.target, sampling="power")
    assert all("sampling_weight" not in d.get("emitter", d) for d in uniform.values())
    shares = np.array([light_power(x, studio.target) for x in studio.lights])
    weights = np.array([d.get("emitter", d)["sampling_weight"] for d in power.values()])
    assert np.allclose(weights / weights.sum(), shares / shares.sum())
    assert shares[0] == max(shares)  # the key light
    with pytest.raises(LashgenError, match="light sampling 'best': not one of uniform, power"):
        light_dicts(mi, studio.lights, studio.target, sampling="best")
    # the same expected image: only the noise changes
    cam = small_scene[2]
    means = []
    for sampling in ("uniform", "power"):
        scene, _ = build_scene(mi, eye, lashes, [cam], studio.lights, Look(), spp=8, target=studio.target,
                               light_sampling=sampling)
        means.append(np.asarray(mi.render(scene, spp=16, seed=2)).mean(axis=(0, 1)))
    assert np.allclose(means[0], means[1], rtol=0.02), means


def test_blended_materials_are_split_off_the_faces_that_need_them_and_keep_the_image(mi, eye, lashes, studio,
                                                                                      small_scene, monkeypatch):
    import lashgen.render.scene as scene_module
    from lashgen.render.scene import load_eye_shapes, mesh_shape

    skin = eye.meshes["skin"]
    margin = np.asarray(skin.attributes["margin"])
    shapes = load_eye_shapes(mi, eye, Look())
    plain, blended = shapes["eye_skin"], shapes["eye_skin_margin"]
    touched = (margin[skin.faces] > 0).any(axis=1)
    assert plain.face_count() + blended.face_count() == len(skin.faces)
    assert blended.face_count() == touched.sum() < 0.5 * len(skin.faces)
    assert plain.bsdf().class_name() != "BlendBSDF" and blended.bsdf().class_name() == "BlendBSDF"
    # the pieces carry the whole mesh's normals: no shading seam where they meet
    normals = vertex_normals(skin.vertices, skin.faces)
    p = mi.traverse(plain)
    used = np.unique(skin.faces[~touched])  # the piece's vertices, in the order it keeps them
    assert np.allclose(np.asarray(p["vertex_positions"]).reshape(-1, 3), skin.vertices[used], atol=1e-4)
    assert np.allclose(np.asarray(p["vertex_normals"]).reshape(-1, 3), normals[used], atol=1e-6)
    # the same expected image as the whole skin under the blend (weight 0 gives the skin BSDF)
    cam = small_scene[2]

    def whole(mi_, eye_, look):
        mats = scene_module.material_dicts(mi_, look, eye=eye_)
        return {f"eye_{n}": mesh_shape(mi_, m, scene_module.lid_margin_blend(mats["skin"], look)
                                       if m.material == "skin" else mats[m.material])
                for n, m in eye_.meshes.items()}

    means = []
    for loader in (load_eye_shapes, whole):
        monkeypatch.setattr(scene_module, "load_eye_shapes", loader)
        scene, _ = build_scene(mi, eye, lashes, [cam], studio.lights, Look(), spp=8, target=studio.target)
        means.append(np.asarray(mi.render(scene, spp=16, seed=2)).mean(axis=(0, 1)))
    assert np.allclose(means[0], means[1], rtol=0.02), means


def ring_lit(cam, target):
    """Synth's ring lighting kind: a ring light around the lens and a dim room."""
    return [{"name": "ring", "type": "ring", "position": cam.origin.tolist(), "target": list(target),
             "radius": 40.0, "width": 10.0, "radiance": 4.0, "colour_temperature": 5600},
            {"name": "room", "type": "environment", "top": 0.05, "bottom": 0.02, "colour_temperature": 5000}]


def test_scenes_of_one_structure_share_a_compiled_kernel(mi, eye, studio, tmp_path):
    """Two scenes that differ in their lashes (other count, other colours), the camera's pose,
    the lens and the lighting kind (the studio rig's three rectangles and gradient room
    against a ring light and a room), but not in which eye shapes and BSDFs they hold,
    compile one path-tracing kernel: the curve shape is padded to a fixed segment count, the
    drawn scalars are read from memory, not compiled in (render.scene.make_parameters_opaque),
    and dark lights pad each scene to one emitter layout (render.scene.dark_lights)."""
    import drjit as dr

    from lashgen.model import default_params, sample_lashes

    def largest_kernel(seed, keep, shift, aperture, ring):
        cam = studio.cameras_at(24, 18)[0]
        to_world = np.array(cam.to_world, dtype=float)
        to_world[0, 3] += shift  # the camera moved sideways
        cam = Camera(cam.width, cam.height, cam.fov, to_world, aperture, cam.focus_distance)
        full = lash_curves(sample_lashes(default_params(), eye, seed), Look())
        seg = full.control_points.shape[1] - 3
        lashes = LashCurves(full.control_points[:keep], full.rows[:keep * seg], full.eyelid[:keep])
        lights = ring_lit(cam, studio.target) if ring else studio.lights
        scene, _ = build_scene(mi, eye, lashes, [cam], lights, Look(), spp=1, target=studio.target,
                               workdir=str(tmp_path / str(seed)))
        dr.kernel_history()  # clear it
        dr.eval(mi.render(scene, spp=1, seed=seed))
        jit = [k for k in dr.kernel_history() if k["type"] == dr.KernelType.JIT]
        return len(lashes), max(jit, key=lambda k: k["operation_count"])

    dr.set_flag(dr.JitFlag.KernelHistory, True)
    try:
        n1, k1 = largest_kernel(1, 200, 0.0, 0.5, False)
        n2, k2 = largest_kernel(2, 150, 0.7, 0.8, True)
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, False)
    assert n1 != n2 and k1["hash"] == k2["hash"] and k2["cache_hit"]


def test_dark_lights_pad_the_scene_and_leave_the_image_unchanged(mi, eye, studio, monkeypatch):
    """A ring-lit scene gets the dark rectangles that bring it to the studio rig's emitter
    count; they are never sampled and never seen, so the image's mean is that of the scene
    without them, and no pixel turns non-finite."""
    from lashgen.render import scene as scene_module
    from lashgen.render.scene import EMITTER_LAYOUT, dark_lights

    cam = studio.cameras_at(48, 36)[0]
    lights = ring_lit(cam, studio.target)
    dark = dark_lights(lights, eye.eyeball_center)
    assert [x["type"] for x in dark] == ["rectangle"] * EMITTER_LAYOUT["rectangle"]
    for mode in ("uniform", "power"):  # never sampled, whichever way the lights are picked
        entries = light_dicts(mi, dark, studio.target, sampling=mode).values()
        assert all(entry["emitter"]["sampling_weight"] == 0.0 for entry in entries)
    assert dark_lights(studio.lights, eye.eyeball_center) == [
        {"name": "dark_ring0", "type": "ring", "dark": True, "radiance": 0.0, "position": eye.eyeball_center.tolist(),
         "target": (eye.eyeball_center + [0, 0, 1]).tolist(), "radius": scene_module.DARK_EMITTER_MM,
         "width": scene_module.DARK_EMITTER_MM / 2}]
    means = []
    for layout in (EMITTER_LAYOUT, {}):
        monkeypatch.setattr(scene_module, "EMITTER_LAYOUT", layout)
        scene, _ = build_scene(mi, eye, None, [cam], lights, Look(), spp=8, target=studio.target)
        assert len(scene.emitters()) == (5 if layout else 2)
        img = np.asarray(mi.render(scene, spp=256, seed=3))
        assert np.isfinite(img).all()
        means.append(img.mean(axis=(0, 1)))
    assert np.allclose(means[0], means[1], rtol=0.02), means
