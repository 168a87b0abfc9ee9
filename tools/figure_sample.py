"""Figure for the README: synthetic samples with their alpha matte and instance map.

    python tools/figure_sample.py [--out docs/figures/synth_sample.png] [--indices 2 5] [--spp N]

Renders samples of a synth run (seed 0) at 640x480 and synth's default spp (unless --spp)
and lays out, per row: the image, the alpha matte, the instance ids (random colours) over a
dimmed image.
"""

import argparse
import tempfile

import numpy as np

from lashgen.image import read_png, write_png
from lashgen.synth.config import defaults
from lashgen.synth.sample import draw_spec, render_spec


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="docs/figures/synth_sample.png")
    ap.add_argument("--indices", type=int, nargs="+", default=[2, 5])
    ap.add_argument("--spp", type=int, help="default: synth's")
    args = ap.parse_args()
    cfg = defaults()
    if args.spp:
        cfg["image"]["spp"] = args.spp
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for i in args.indices:
            row = render_spec(draw_spec(cfg, 0, i), cfg, tmp)
            img = read_png(f"{tmp}/{row['image']}")
            alpha = read_png(f"{tmp}/{row['matte']}").astype(np.float32) / 65535.0
            inst = read_png(f"{tmp}/{row['instances']}")
            colours = np.random.default_rng(1).integers(60, 256, (int(inst.max()) + 1, 3)).astype(np.uint8)
            colours[0] = 0
            ids = np.where(inst[..., None] > 0, colours[inst], (img * 0.25).astype(np.uint8))
            matte = np.repeat(np.round(alpha * 255).astype(np.uint8)[..., None], 3, axis=2)
            rows.append(np.concatenate([img, matte, ids], axis=1))
    write_png(args.out, np.concatenate(rows, axis=0))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
