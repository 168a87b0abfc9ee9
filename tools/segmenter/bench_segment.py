"""Inference time of the segmenter per 2048x1536 view (OpenCV DNN, CPU).

    python tools/segmenter/bench_segment.py [--model FILE] [--repeats 5] [--image PNG]

Prints the median and minimum wall time of ``segment_image`` over the repeats (the first
call, which loads the model, is timed apart), OpenCV's thread count and the machine's load
average before and after, since other jobs on a shared machine slow it down.
"""

import argparse
import os
import time

import cv2
import numpy as np

from lashgen.segment.infer import load_model, segment_image, shipped_model_path


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default=None)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--image", default=None, help="a photo to resize to 2048x1536 (default: noise)")
    ap.add_argument("--flip", action="store_true", help="also the mirrored image, averaged (segment --flip)")
    a = ap.parse_args(argv)
    model = a.model or shipped_model_path()
    if a.image:
        img = cv2.resize(cv2.imread(a.image, cv2.IMREAD_COLOR)[..., ::-1], (2048, 1536))
    else:
        img = (np.random.default_rng(0).random((1536, 2048, 3)) * 255).astype(np.uint8)
    load0 = os.getloadavg()
    t0 = time.perf_counter()
    load_model(model)
    segment_image(img, model_path=model, flip=a.flip)
    first = time.perf_counter() - t0
    times = []
    for _ in range(a.repeats):
        t0 = time.perf_counter()
        segment_image(img, model_path=model, flip=a.flip)
        times.append(time.perf_counter() - t0)
    print(f"model {model}\n2048x1536 view: median {np.median(times):.2f} s, min {min(times):.2f} s over "
          f"{a.repeats} runs (first call incl. loading {first:.2f} s); OpenCV threads {cv2.getNumThreads()}, "
          f"{os.cpu_count()} CPUs, load average {load0[0]:.1f} before, {os.getloadavg()[0]:.1f} after")


if __name__ == "__main__":
    main()
