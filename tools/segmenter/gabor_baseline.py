"""The orientation-filter baseline for the segmenter: a Gabor-bank hair map.

Lashes are thin dark curves, so the map is the strongest response of an even (cosine)
Gabor bank, 12 orientations x 2 wavelengths, to the inverted grey image, each kernel made
zero-mean, scaled by one gain and clipped to [0, 1]. It runs at the segmenter's processing
scale (longer side <= 1024 px). The gain is the one (of a grid) with the best pooled IoU at
0.5 on calibration folders (training data), then the map is scored on the held-out folders
exactly as ``lashgen eval-segmenter`` scores a model:

    python tools/segmenter/gabor_baseline.py --calibrate DIR [DIR ...] --data DIR [DIR ...] \
        [--calibrate-limit 20] [--json out.json]
"""

import argparse
import json
import sys

import cv2
import numpy as np

from lashgen.segment.evaluate import evaluate, format_table
from lashgen.segment.infer import MAX_SIDE

GAINS = (2.0, 3.0, 4.0, 6.0, 8.0, 12.0, 16.0, 24.0)


def gabor_bank(*, wavelengths=(3.0, 6.0), orientations=12):
    ks = []
    for lam in wavelengths:
        sigma = 0.45 * lam
        size = int(2 * np.ceil(2.5 * sigma) + 1)
        for t in range(orientations):
            k = cv2.getGaborKernel((size, size), sigma, np.pi * t / orientations, lam, 0.5, 0.0, ktype=cv2.CV_32F)
            k -= k.mean()
            ks.append(k / np.abs(k).sum())
    return ks


def gabor_response(rgb_uint8, *, max_side=MAX_SIDE, bank=None):
    """(h, w) float32: the strongest bank response (>= 0) at the processing scale, resized back."""
    h, w = rgb_uint8.shape[:2]
    g = 1.0 - cv2.cvtColor(rgb_uint8, cv2.COLOR_RGB2GRAY).astype(np.float32) / 255.0
    scale = min(1.0, max_side / max(h, w))
    if scale < 1:
        g = cv2.resize(g, (round(w * scale), round(h * scale)), interpolation=cv2.INTER_AREA)
    r = np.zeros_like(g)
    for k in bank or gabor_bank():
        np.maximum(r, cv2.filter2D(g, -1, k, borderType=cv2.BORDER_REFLECT), out=r)
    if scale < 1:
        r = cv2.resize(r, (w, h), interpolation=cv2.INTER_LINEAR)
    return r


def gabor_hair_map(rgb_uint8, *, gain, max_side=MAX_SIDE):
    return np.clip(gabor_response(rgb_uint8, max_side=max_side) * gain, 0, 1).astype(np.float32)


def calibrate(dirs, *, limit):
    best = None
    for gain in GAINS:
        s = evaluate(lambda im: gabor_hair_map(im, gain=gain), dirs, limit=limit)
        iou = s["all"]["summary"]["iou"] if "all" in s else next(iter(s.values()))["summary"]["iou"]
        print(f"gain {gain:5.1f}: pooled IoU {iou:.3f} on the calibration data", file=sys.stderr)
        if best is None or iou > best[1]:
            best = (gain, iou)
    return best


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calibrate", nargs="+", required=True)
    ap.add_argument("--calibrate-limit", type=int, default=20)
    ap.add_argument("--data", nargs="+", required=True)
    ap.add_argument("--limit", type=int, default=0)
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    gain, iou = calibrate(a.calibrate, limit=a.calibrate_limit)
    print(f"chosen gain {gain} (calibration IoU {iou:.3f})", file=sys.stderr)
    res = evaluate(lambda im: gabor_hair_map(im, gain=gain), a.data, limit=a.limit)
    print(format_table(res))
    if a.json:
        for r in res.values():
            r.pop("images", None)
        with open(a.json, "w") as f:
            json.dump({"gain": gain, "calibration_iou": iou, "results": res}, f, indent=1)


if __name__ == "__main__":
    main()
