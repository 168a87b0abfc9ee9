"""Does changing the input image help the shipped segmenter? Scores ``segment_image`` on synth
folders after a contrast stretch, a gamma, a grey-world white balance, or an upscaling of the
image (the alpha scaled back), beside the unchanged image, exactly as ``lashgen eval-segmenter`` scores a model:

    python tools/segmenter/input_variants.py DATA [DATA ...] [--variants base,stretch,gamma0.8,greyworld,up1.25,up1.5]

The measurement behind docs/segmenter.md's "held-out lighting" figures.
"""

import argparse

import cv2
import numpy as np

from lashgen.segment.evaluate import evaluate
from lashgen.segment.infer import segment_image


def stretch(img, lo_pct=1.0, hi_pct=99.5):
    """Grey levels between two percentiles stretched to 0-255."""
    f = img.astype(np.float32)
    lo, hi = np.percentile(f, lo_pct), np.percentile(f, hi_pct)
    return np.clip((f - lo) / max(hi - lo, 1.0) * 255, 0, 255).astype(np.uint8)


def gamma(img, g):
    return np.round(255 * (img / 255.0) ** g).astype(np.uint8)


# mean sRGB colour of the studio training folder's images (wide: 0.622, 0.479, 0.385), per unit mean
TRAINING_TINT = np.array([0.622, 0.479, 0.385]) / np.mean([0.622, 0.479, 0.385])


def grey_world(img, tint=TRAINING_TINT):
    """Channel gains that give the image the training data's mean colour at its own brightness
    (the held-out lighting is colder: 6800-9000 K against 3800-6800 K)."""
    f = img.astype(np.float32) / 255.0
    mean = f.reshape(-1, 3).mean(0)
    gains = tint * mean.mean() / np.maximum(mean, 1e-6)
    return (np.clip(f * gains, 0, 1) * 255 + 0.5).astype(np.uint8)


def upscaled(img, scale):
    """Segment the image enlarged ``scale`` times (lashes wider in pixels), alpha scaled back."""
    h, w = img.shape[:2]
    big = cv2.resize(img, (round(w * scale), round(h * scale)), interpolation=cv2.INTER_CUBIC)
    alpha = segment_image(big, max_side=max(big.shape[:2]))
    return cv2.resize(alpha, (w, h), interpolation=cv2.INTER_AREA)


VARIANTS = {
    "base": segment_image,
    "stretch": lambda img: segment_image(stretch(img)),
    "gamma0.8": lambda img: segment_image(gamma(img, 0.8)),
    "greyworld": lambda img: segment_image(grey_world(img)),
    "up1.25": lambda img: upscaled(img, 1.25),
    "up1.5": lambda img: upscaled(img, 1.5),
}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("data", nargs="+", help="synth folders with truth mattes")
    ap.add_argument("--variants", default=",".join(VARIANTS), help="comma-separated: " + ", ".join(VARIANTS))
    args = ap.parse_args()
    for name in args.variants.split(","):
        if name not in VARIANTS:
            ap.error(f"--variants: {name!r} is not one of {', '.join(VARIANTS)}")
        result = evaluate(VARIANTS[name], args.data)
        print(f"{name:10s} " + "  ".join(f"{d}: IoU {r['summary']['iou']:.3f}" for d, r in result.items()), flush=True)


if __name__ == "__main__":
    main()
