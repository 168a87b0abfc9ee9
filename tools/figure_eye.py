"""Before/after figures of the eye region: the same synth samples and capture view.

    python tools/figure_eye.py render --dir /tmp/after [--indices 2 5 11] [--spp 32]
    python tools/figure_eye.py combine --before /tmp/before --after /tmp/after \
        --names 'synth_*.png' --width 800 --out docs/figures/eye_before_after_synth.png

``render`` writes, for each synth sample of run seed 0 (480x360, ``--spp``), its image, and
the capture view ``cam05`` of seed 2718 (1024x768, 16 spp, the eye's middle cropped to
640x400) as PNGs in ``--dir``; run it once with the old code and once with the new.
``combine`` lays the two folders out, before on the left, after on the right, one row per
picture, as a single PNG (downscaled to keep it small).
"""

import argparse
from pathlib import Path
import tempfile

import cv2
import numpy as np

from lashgen.image import read_png, write_png

CAPTURE_SEED, CAPTURE_VIEW = 2718, "cam05"


def render(out, indices, spp):
    from lashgen.capture.run import run_capture
    from lashgen.synth.config import defaults
    from lashgen.synth.sample import draw_spec, render_spec

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    cfg = defaults()
    cfg["image"].update(width=480, height=360, spp=spp)
    with tempfile.TemporaryDirectory() as tmp:
        for i in indices:
            row = render_spec(draw_spec(cfg, 0, i), cfg, tmp)
            write_png(out / f"synth_{i:03d}.png", read_png(f"{tmp}/{row['image']}"))
        run_capture(f"{tmp}/cap", seed=CAPTURE_SEED, resolution=(1024, 768), spp=16, views=[CAPTURE_VIEW],
                    quiet=True)
        img = read_png(f"{tmp}/cap/views/{CAPTURE_VIEW}.png")
        write_png(out / f"capture_{CAPTURE_SEED}_{CAPTURE_VIEW}.png", img[184:584, 192:832])


def combine(before, after, out, *, width=960, names="*.png"):
    """One PNG of before | after pairs, one row each, ``width`` px wide, quantised to a
    256-colour palette (the renders' noise makes full-colour PNGs of them ~10x larger)."""
    from PIL import Image

    rows = []
    for p in sorted(Path(after).glob(names)):
        a, b = read_png(Path(before) / p.name), read_png(p)
        pair = np.concatenate([a, np.full((a.shape[0], 8, 3), 255, np.uint8), b], axis=1)
        scale = width / pair.shape[1]
        rows.append(cv2.resize(pair, (width, int(round(pair.shape[0] * scale))), interpolation=cv2.INTER_AREA))
        rows.append(np.full((8, width, 3), 255, np.uint8))
    img = Image.fromarray(np.concatenate(rows[:-1], axis=0)).quantize(256, method=Image.Quantize.MEDIANCUT)
    img.save(out, optimize=True)
    print(f"wrote {out}")


def main():
    ap = argparse.ArgumentParser()
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("render")
    r.add_argument("--dir", required=True)
    r.add_argument("--indices", type=int, nargs="+", default=[2, 5, 11])
    r.add_argument("--spp", type=int, default=32)
    c = sub.add_parser("combine")
    c.add_argument("--before", required=True)
    c.add_argument("--after", required=True)
    c.add_argument("--out", required=True)
    c.add_argument("--width", type=int, default=960)
    c.add_argument("--names", default="*.png", help="which pictures (a glob), e.g. 'synth_*.png'")
    args = ap.parse_args()
    if args.cmd == "render":
        render(args.dir, args.indices, args.spp)
    else:
        combine(args.before, args.after, args.out, width=args.width, names=args.names)


if __name__ == "__main__":
    main()
