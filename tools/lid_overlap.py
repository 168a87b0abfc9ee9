"""The lid-cornea overlap of synth samples, measured in their labels, against the published
ranges.

    python tools/lid_overlap.py [--n 100] [--seed 0] [--config CONFIG]

For each sample of a run (draw_spec: the same people, eyes and cameras ``lashgen synth``
renders) the eye region is built and its keypoints projected with the sample's camera, as
the meta's ``eye`` labels hold them (no image is rendered: the labels come from the
geometry); the overlap of each lid with the visible cornea is then read in the image
(``lid_covers``: from the projected pupil centre towards the limbus's top / bottom point)
and printed with the ranges anthropometry gives (upper lid over the top 1-2 mm of the
cornea, lower lid 0-1 mm above its bottom).
"""

import argparse

import numpy as np

from lashgen.eye import Morphology, build_eye_region
from lashgen.eye.morphology import LOWER_LID_COVER_RANGE, UPPER_LID_COVER_RANGE
from lashgen.camera import Camera
from lashgen.synth.config import defaults, load_config
from lashgen.synth.sample import draw_spec, eye_keypoints, lid_covers


def measure(cfg, seed, n):
    """(n, 2) covers measured in the image, (n, 2) drawn (geometry), (n,) apertures."""
    image, drawn, aperture = [], [], []
    for i in range(n):
        spec = draw_spec(cfg, seed, i)
        m = Morphology.from_dict(spec.morphology)
        region = build_eye_region(m, detail=1)
        image.append(lid_covers(eye_keypoints(region, Camera.from_dict(spec.camera)), m.cornea_half_height))
        drawn.append((m.upper_cover, m.lower_lid_cover))
        aperture.append(m.aperture)
    return np.array(image), np.array(drawn), np.array(aperture)


def summary(name, x, rng):
    x = x[np.isfinite(x)]
    inside = np.mean((x >= rng[0] - 0.05) & (x <= rng[1] + 0.05))
    return (f"{name:<26} n {len(x):3d}  mean {x.mean():5.2f}  sd {x.std():4.2f}  "
            f"5-95 % {np.percentile(x, 5):5.2f} .. {np.percentile(x, 95):5.2f}  "
            f"published {rng[0]:g}-{rng[1]:g} mm, inside (+-0.05) {100 * inside:3.0f} %")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=100)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--config", default=None)
    args = ap.parse_args()
    cfg = load_config(args.config) if args.config else defaults()
    image, drawn, aperture = measure(cfg, args.seed, args.n)
    opened = aperture == 1.0
    print(f"{args.n} samples of run seed {args.seed}: {opened.sum()} open (aperture 1), "
          f"{(~opened).sum()} half-closed or closed")
    for k, (lid, rng) in enumerate((("upper", UPPER_LID_COVER_RANGE), ("lower", LOWER_LID_COVER_RANGE))):
        print(summary(f"{lid} lid, image, open", image[opened, k], rng))
        print(summary(f"{lid} lid, geometry, open", drawn[opened, k], rng))
        err = image[opened, k] - drawn[opened, k]
        print(f"{'':26} image - geometry: mean {np.nanmean(err):+.3f}, max |.| {np.nanmax(np.abs(err)):.3f} mm")


if __name__ == "__main__":
    main()
