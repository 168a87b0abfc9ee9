"""Figure: one synth sample under each lighting kind that `lashgen synth` draws.

    python tools/figure_lighting.py [--index 1] [--seed 0] [--spp 32] --out docs/figures/lighting_kinds.png

Renders sample ``--index`` of run seed ``--seed`` at 320x240 four times, with
``lighting.kinds`` set to one kind each (rig, environment; window, ring), and tiles the
images 2 x 2 (the same person, eye, camera and skin: only the light differs).
"""

import argparse
import copy
from pathlib import Path
import tempfile

import numpy as np

from lashgen.image import read_png, write_png

KINDS = ("rig", "environment", "window", "ring")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--index", type=int, default=1)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--spp", type=int, default=32)
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    from lashgen.synth.config import defaults, validate
    from lashgen.synth.sample import draw_spec, render_spec

    tiles = []
    for kind in KINDS:
        cfg = copy.deepcopy(defaults())
        cfg["image"].update(width=320, height=240, spp=args.spp)
        cfg["lighting"]["kinds"] = {kind: 1.0}
        cfg = validate(cfg)
        with tempfile.TemporaryDirectory() as d:
            rows = render_spec(draw_spec(cfg, args.seed, args.index), cfg, Path(d))
            tiles.append(read_png(Path(d) / rows["image"]))
    grid = np.concatenate([np.concatenate(tiles[:2], axis=1), np.concatenate(tiles[2:], axis=1)], axis=0)
    write_png(args.out, grid)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
