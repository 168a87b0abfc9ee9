"""Before / after figure: the same synth samples (same seed and indices) of two runs side by
side, one row per sample, each image scaled to ``--width``.

    python tools/figure_before_after.py BEFORE_DIR AFTER_DIR --out docs/figures/skin_before_after.png
        [--indices 0 1 2 3] [--width 320]

BEFORE_DIR and AFTER_DIR are ``lashgen synth`` outputs made with the same --seed and sizes
by two versions of lashgen.
"""

import argparse
from pathlib import Path

import cv2
import numpy as np

from lashgen.image import read_png, write_png


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("before")
    ap.add_argument("after")
    ap.add_argument("--out", required=True)
    ap.add_argument("--indices", type=int, nargs="+", default=[0, 1, 2, 3])
    ap.add_argument("--width", type=int, default=320)
    args = ap.parse_args()
    rows = []
    for i in args.indices:
        pair = []
        for d in (args.before, args.after):
            img = read_png(Path(d) / "images" / f"{i:06d}.png")
            h = int(round(img.shape[0] * args.width / img.shape[1]))
            pair.append(cv2.resize(img, (args.width, h), interpolation=cv2.INTER_AREA))
        gap = np.full((pair[0].shape[0], 4, 3), 255, np.uint8)
        rows.append(np.concatenate([pair[0], gap, pair[1]], axis=1))
    sep = np.full((4, rows[0].shape[1], 3), 255, np.uint8)
    out = rows[0]
    for r in rows[1:]:
        out = np.concatenate([out, sep, r], axis=0)
    write_png(args.out, out)


if __name__ == "__main__":
    main()
