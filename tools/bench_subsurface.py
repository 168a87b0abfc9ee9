"""Subsurface look of the skin: cost and picture of three approximations on one synth
sample (Mitsuba 3 has no BSSRDF plugin).

(c) none: the principled skin BSDF (Look.skin_translucency = 0);
(b) principledthin with ``flatness`` (its Hanrahan-Krueger subsurface-like diffuse lobe,
    a softer terminator at no extra path length) at the same albedo maps (what lashgen
    renders with: Look.skin_translucency = flatness);
(a) a homogeneous scattering medium in a 0.8 mm slab under a rough dielectric skin surface
    (volpath integrator, path length 64): light enters, scatters and leaves elsewhere.

    PYTHONPATH=$PWD python tools/bench_subsurface.py --out /tmp/sss [--index 1]

Writes a.png, b.png, c.png and prints CPU seconds of each render (after a warm-up render,
so kernel compilation is not counted).
"""

import argparse
import os
import time

import numpy as np


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", required=True)
    ap.add_argument("--index", type=int, default=1)
    ap.add_argument("--width", type=int, default=320)
    ap.add_argument("--height", type=int, default=240)
    ap.add_argument("--spp", type=int, default=16)
    ap.add_argument("--flatness", type=float, default=0.6)
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    from lashgen.camera import Camera
    from lashgen.eye import Morphology, build_eye_region
    from lashgen.eye.region import Mesh
    from lashgen.image import auto_exposure, to_png8, encode_png
    from lashgen.model import sample_lashes
    from lashgen.model.params import LashSetParams
    from lashgen.render.backend import mitsuba
    import lashgen.render.scene as S
    from lashgen.synth.config import validate
    from lashgen.synth.sample import _skin_hairs, draw_spec

    mi = mitsuba()
    cfg = validate({"image": {"width": args.width, "height": args.height, "spp": args.spp}})
    spec = draw_spec(cfg, 0, args.index)
    eye = build_eye_region(Morphology.from_dict(spec.morphology))
    lashes = sample_lashes(LashSetParams.from_dict(spec.params), eye, spec.lash_seed)
    cam = Camera.from_dict(spec.camera)
    look = S.Look(**spec.look)
    hairs = _skin_hairs(spec, eye, lashes)
    results = {}
    for name in ("c", "b", "a"):
        look = S.Look(**{**spec.look, "skin_translucency": args.flatness if name == "b" else 0.0})
        scene_kw = dict(spp=args.spp, light_scale=spec.light_scale, target=spec.light_target, skin_hairs=hairs)
        if name != "a":
            scene, _ = S.build_scene(mi, eye, lashes, [cam], spec.lights, look, **scene_kw)
        else:
            scene = _volumetric(mi, S, eye, lashes, cam, spec, look, hairs, Mesh, args.spp)
        mi.render(scene, spp=4, seed=0)
        t = time.process_time()
        img = np.asarray(mi.render(scene, spp=args.spp, seed=1), dtype=np.float32)
        results[name] = time.process_time() - t
        with open(os.path.join(args.out, f"{name}.png"), "wb") as f:
            f.write(encode_png(to_png8(img * auto_exposure(img))))
    for k, v in results.items():
        print(f"{k}: {v:.2f} CPU s ({v / results['c']:.2f}x none)")


def _volumetric(mi, S, eye, lashes, cam, spec, look, hairs, Mesh, spp):
    """The sample's scene with the skin as a 0.8 mm scattering slab (volpath)."""
    import tempfile

    from lashgen.render.skin import hair_shape

    work = tempfile.mkdtemp()
    d = {"type": "scene", "integrator": {"type": "volpath", "max_depth": 64, "rr_depth": 16},
         "sensor": S.sensor_dict(mi, cam, spp=spp)}
    d.update(S.light_dicts(mi, spec.lights, np.asarray(spec.light_target), scale=spec.light_scale))
    curves = S.lash_curves(lashes, look)
    path = os.path.join(work, "lashes.txt")
    sentinel = S.sentinel_curve(eye.eyeball_center, curves.control_points.shape[1])
    S.write_lash_curves(curves, path, sentinel=sentinel)
    rows = np.concatenate([curves.rows, np.repeat(curves.rows[-1:], len(sentinel) - 3, axis=0)])
    d["lashes"] = {"type": "bsplinecurve", "filename": path, "bsdf": S.lash_bsdf(mi, look, rows)}
    d["skin_hair"] = hair_shape(mi, hairs, os.path.join(work, "hair.txt"),
                                S.sentinel_curve(eye.eyeball_center + 0.01, 5), scale_tilt=2.0)
    tone = np.asarray(look.skin_tone, float)
    # single-scattering albedo giving about the skin tone's diffuse albedo (van de Hulst's
    # similarity relation, isotropic: A ~ 1 - 2.5 sqrt(1 - a), inverted), mean free path 0.3 mm
    alb = np.clip(1 - ((1 - tone) / 2.5) ** 2, 0, 0.999)
    med = mi.load_dict({"type": "homogeneous", "albedo": {"type": "rgb", "value": alb.tolist()}, "sigma_t": 3.3})
    mats = S.material_dicts(mi, look, eye=eye)
    surface = {"type": "roughdielectric", "alpha": 0.3, "int_ior": 1.4, "ext_ior": 1.0}
    for name, mesh in eye.meshes.items():
        if mesh.material != "skin":
            d[f"eye_{name}"] = S.mesh_shape(mi, mesh, mats[mesh.material])
            continue
        top = S.mesh_shape(mi, mesh, surface)
        normals = np.asarray(mi.traverse(top)["vertex_normals"]).reshape(-1, 3)
        back = Mesh("skin_back", mesh.vertices - 0.8 * normals, mesh.faces[:, ::-1].copy(), None, "skin")
        for key, m in (("skin_top", mesh), ("skin_back", back)):
            p = mi.Properties()
            p["bsdf"] = mi.load_dict(surface if key == "skin_top" else {"type": "null"})
            p["interior"] = med
            shape = mi.Mesh(key, len(m.vertices), len(m.faces), props=p, has_vertex_normals=True)
            params = mi.traverse(shape)
            params["vertex_positions"] = np.ravel(m.vertices.astype(np.float32))
            params["faces"] = np.ravel(m.faces.astype(np.uint32))
            params.update()
            shape.recompute_vertex_normals()
            d[key] = shape
    return mi.load_dict(d)


if __name__ == "__main__":
    main()
