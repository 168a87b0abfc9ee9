"""CPU-seconds of synth's render with its extra passes, per sample, for several sample
allocations: the cost side of the equal-quality tables (docs/performance.md, "Samples moved
from the skin to the eye's refraction and the lashes").

    taskset -c 0 python tools/bench_render_cost.py --samples 0,2,4 --variants 25:16:0,16:25:25

Each variant is SPP:LASH_SPP:EYE_SPP. One render thread, as in a synth worker; the scene and
label pass of each sample (seed 0, synth's defaults otherwise) are built once, every variant
renders it 3 times in turn and the fastest of the last 2 counts (the first compiles). The
time includes finding the pixels seen through the eye's refraction where EYE_SPP > 0. Prints
one JSON line per sample and the sums; run two copies pinned to one core each to halve the
wall time.
"""

import argparse
import json
from pathlib import Path
import sys
import time

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", default="0,1,2", help="sample indices of seed 0, comma-separated")
    ap.add_argument("--variants", default="25:16:0,16:25:25", help="SPP:LASH_SPP:EYE_SPP, comma-separated")
    args = ap.parse_args()
    variants = [tuple(int(x) for x in v.split(":")) for v in args.variants.split(",")]

    from lashgen.render.backend import mitsuba

    mi = mitsuba()
    import drjit as dr

    dr.set_thread_count(1)
    from lashgen.camera import Camera
    from lashgen.eye import Morphology, build_eye_region
    from lashgen.model import sample_lashes
    from lashgen.model.params import LashSetParams
    from lashgen.render.denoise import render_rgb
    from lashgen.render.extra_samples import REFRACTIVE_SHAPES, extra_sample_counts, lash_pixels, pixels_through
    from lashgen.render.labels import label_pass
    from lashgen.render.scene import Look, build_scene
    from lashgen.synth.config import defaults
    from lashgen.synth.sample import _skin_hairs, draw_spec

    cfg = defaults()
    img = cfg["image"]
    totals = dict.fromkeys(variants, 0.0)
    for i in (int(x) for x in args.samples.split(",")):
        s = draw_spec(cfg, 0, i)
        cam = Camera.from_dict(s.camera)
        eye = build_eye_region(Morphology.from_dict(s.morphology))
        lashes = sample_lashes(LashSetParams.from_dict(s.params), eye, s.lash_seed)
        scene, info = build_scene(mi, eye, lashes, [cam], s.lights, Look(**s.look), spp=img["spp"],
                                  max_depth=img["max_depth"], rr_depth=img["rr_depth"], sampler=img["sampler"],
                                  light_scale=s.light_scale, target=s.light_target,
                                  light_sampling=img["light_sampling"], skin_hairs=_skin_hairs(s, eye, lashes))
        labels = label_pass(mi, scene, info, cam, subsamples=img["label_samples"], seed=s.render_seed)
        best = {}
        for rep in range(3):
            for v in variants:
                spp, lash_spp, eye_spp = v
                c = time.process_time()
                eye_px = pixels_through(mi, scene, REFRACTIVE_SHAPES, s.render_seed) if eye_spp else []
                extra = extra_sample_counts(labels.alpha.size, [
                    (lash_pixels(labels.alpha, img["lash_threshold"]), lash_spp), (eye_px, eye_spp)])
                render_rgb(mi, scene, spp=spp, seed=s.render_seed, denoise_mode="off", max_depth=img["max_depth"],
                           rr_depth=img["rr_depth"], extra=extra)
                if rep:
                    best[v] = min(best.get(v, float("inf")), time.process_time() - c)
        for v in variants:
            totals[v] += best[v]
        print(json.dumps({"sample": i, "cpu_s": {":".join(map(str, v)): round(t, 3) for v, t in best.items()}}),
              flush=True)
    first = totals[variants[0]]
    for v, t in totals.items():
        print(f"{':'.join(map(str, v)):>12s}  {t:7.1f} CPU-s  {first / t:.3f}x the first variant's speed")


if __name__ == "__main__":
    main()
