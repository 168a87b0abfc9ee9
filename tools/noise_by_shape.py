"""Where a synth render's noise is: its squared error against a 1024-spp reference, split by
what each pixel shows (the shape a ray through the pixel's centre hits first; lash pixels,
matte > 0.05, apart).

    python tools/noise_by_shape.py --refs REFS [--k 8] [--spp 25]

REFS holds the references that ``tools/bench_synth.py quality --ref-cache REFS --width 640
--height 480 --ref-spp 1024`` saved (ref_640x480_1024_0_{i}_hair.npy; samples of seed 0).
The render is synth's RGB pass without extra samples (multijitter, power light sampling,
depth 6, no roulette) at ``--spp``; the error is in 8-bit sRGB units after the reference's
exposure, as the quality benchmark scores it.
"""

import argparse
from pathlib import Path
import sys

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--refs", required=True, help="folder of the cached 640x480 1024-spp references")
    ap.add_argument("--k", type=int, default=8, help="samples 0..k-1 of seed 0")
    ap.add_argument("--spp", type=int, default=25, help="samples per pixel of the scored render")
    args = ap.parse_args()

    from lashgen.render.backend import mitsuba

    mi = mitsuba()
    import drjit as dr

    from lashgen.camera import Camera
    from lashgen.eye import Morphology, build_eye_region
    from lashgen.image import auto_exposure, fill_nonfinite, srgb_encode
    from lashgen.model import sample_lashes
    from lashgen.model.params import LashSetParams
    from lashgen.render.labels import label_pass, shape_id
    from lashgen.render.scene import Look, build_scene
    from lashgen.synth.config import defaults
    from lashgen.synth.sample import _skin_hairs, draw_spec

    cfg = defaults()
    w, h = cfg["image"]["width"], cfg["image"]["height"]
    to8 = lambda img, scale: srgb_encode(np.clip(img * scale, 0, 1)) * 255.0  # noqa: E731
    total = {}
    for i in range(args.k):
        s = draw_spec(cfg, 0, i)
        cam = Camera.from_dict(s.camera)
        eye = build_eye_region(Morphology.from_dict(s.morphology))
        lashes = sample_lashes(LashSetParams.from_dict(s.params), eye, s.lash_seed)
        scene, info = build_scene(mi, eye, lashes, [cam], s.lights, Look(**s.look), spp=args.spp, max_depth=6,
                                  rr_depth=6, sampler="multijitter", light_scale=s.light_scale,
                                  target=s.light_target, light_sampling="power",
                                  skin_hairs=_skin_hairs(s, eye, lashes))
        ref = fill_nonfinite(np.load(f"{args.refs}/ref_{w}x{h}_1024_0_{i}_hair.npy"))[0]
        scale = auto_exposure(ref)
        img = fill_nonfinite(np.asarray(mi.render(scene, spp=args.spp, seed=s.render_seed), np.float32))[0]
        err = ((to8(img, scale) - to8(ref, scale)) ** 2).sum(axis=2).ravel()
        # the first hit of a ray through each pixel's centre and the lens centre
        idx = dr.arange(mi.UInt32, w * h)
        pos = mi.Point2f((mi.Float(idx % w) + 0.5) / w, (mi.Float(idx // w) + 0.5) / h)
        ray, _ = scene.sensors()[0].sample_ray(0.0, 0.5, pos, mi.Point2f(0.5, 0.5))
        pi = scene.ray_intersect_preliminary(ray)
        hit = np.asarray(dr.select(dr.isfinite(pi.t), dr.reinterpret_array(mi.UInt32, pi.shape), 0))
        names = {shape_id(mi, sh): sh.id() for sh in scene.shapes()}
        ids, which = np.unique(hit, return_inverse=True)  # name each distinct shape id once
        what = np.array([names.get(int(v), "nothing") for v in ids], dtype=object)[which.ravel()]
        alpha = label_pass(mi, scene, info, cam, subsamples=16, seed=s.render_seed).alpha.ravel()
        what[alpha > 0.05] = "lash pixels (matte > 0.05)"
        for name in set(what):
            t = total.setdefault(name, [0, 0.0])
            t[0] += int((what == name).sum())
            t[1] += float(err[what == name].sum())
        print(f"sample {i}: squared error {err.sum():.3g}", flush=True)
    px, sse = sum(t[0] for t in total.values()), sum(t[1] for t in total.values())
    print(f"{args.k} samples at {args.spp} spp, {w}x{h}: share of the pixels and of the squared error")
    print("| first hit | pixels | squared error | error per pixel / mean |\n|---|---:|---:|---:|")
    for name, (n, e) in sorted(total.items(), key=lambda x: -x[1][1]):
        if n:
            print(f"| {name} | {100 * n / px:.1f} % | {100 * e / sse:.1f} % | {(e / n) / (sse / px):.1f} |")


if __name__ == "__main__":
    main()
