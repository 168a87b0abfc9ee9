"""Skin hairs a synth sample keeps once they are culled to its camera, and the geometry work
that saves (no renders).

    PYTHONPATH=$PWD python tools/bench_hair_culling.py [--seed 0] [--n 20]

For samples 0 .. n-1 of a run with the default config, builds the brow and vellus hairs
with and without culling (eye.brow.skin_hairs ``cameras``), checks that every kept hair is
one of the uncut ones bit for bit, and prints per sample the hair counts, how many have a
point in the frame, the points looked up on the skin (eye.brow.SkinSurface.z, the costly
part) and the thread CPU-seconds of each build (noisy on a shared machine; the lookups
are exact).
"""

import argparse
import time

import numpy as np


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--n", type=int, default=20)
    args = ap.parse_args()

    import lashgen.eye.brow as brow
    from lashgen.camera import Camera, in_frustum
    from lashgen.eye import Morphology, build_eye_region
    from lashgen.model import sample_lashes
    from lashgen.model.params import LashSetParams
    from lashgen.synth.config import defaults
    from lashgen.synth.sample import _skin_hairs, draw_spec

    looked_up = [0]
    z = brow.SkinSurface.z

    def counting_z(self, x, y):
        looked_up[0] += np.size(x)
        return z(self, x, y)

    brow.SkinSurface.z = counting_z
    cfg = defaults()

    def build(spec, eye, lashes, cull):
        looked_up[0] = 0
        t = time.thread_time()
        hairs = _skin_hairs(spec, eye, lashes, cull=cull)
        return hairs, time.thread_time() - t, looked_up[0]

    rows = []
    print("index  brow: all kept in-frame  vellus: all kept in-frame  lookups: all kept  CPU-s: all kept")
    for i in range(-1, args.n):  # -1: a warm-up (imports, first calls), not counted
        spec = draw_spec(cfg, args.seed, max(i, 0))
        eye = build_eye_region(Morphology.from_dict(spec.morphology))
        lashes = sample_lashes(LashSetParams.from_dict(spec.params), eye, spec.lash_seed)
        full, t_full, n_full = build(spec, eye, lashes, False)
        cut, t_cut, n_cut = build(spec, eye, lashes, True)
        if i < 0:
            continue
        cam = Camera.from_dict(spec.camera)
        row = []
        for kind in ("brow", "vellus"):
            a, b = full.kinds[kind], cut.kinds[kind]
            index = {a["points"][j].tobytes(): j for j in range(len(a["points"]))}
            js = [index[p.tobytes()] for p in b["points"]]
            assert all(np.array_equal(a[f][js], b[f]) for f in ("points", "radii", "melanin")), (i, kind)
            seen = int(in_frustum(a["points"], **cam.view()).any(axis=1).sum())
            row += [len(a["points"]), len(b["points"]), seen]
        rows.append(row + [n_full, n_cut, t_full, t_cut])
        print(f"{i:5d}  {row[0]:10d} {row[1]:4d} {row[2]:8d}  {row[3]:12d} {row[4]:4d} {row[5]:8d}  "
              f"{n_full:12d} {n_cut:5d}  {t_full:9.3f} {t_cut:5.3f}", flush=True)
    r = np.array(rows, dtype=float)
    m = r.mean(axis=0)
    print(f"mean per sample: brow {m[0]:.0f} -> {m[1]:.0f} kept ({m[2]:.0f} with a point in the frame), "
          f"vellus {m[3]:.0f} -> {m[4]:.0f} ({m[5]:.0f}); brows kept whole {int((r[:, 0] == r[:, 1]).sum())}/{len(r)}")
    print(f"skin lookups {m[6]:.0f} -> {m[7]:.0f} points ({m[7] / m[6]:.2f}x); thread CPU-s median "
          f"{np.median(r[:, 8]):.3f} -> {np.median(r[:, 9]):.3f}")


if __name__ == "__main__":
    main()
