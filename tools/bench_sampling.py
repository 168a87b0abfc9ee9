"""Benchmark: sampling plus geometry of both lids (issue: at most 2 ms on one core).

Measures sample_lashes (count, u by inverse CDF, every parameter, roots and frames on the
default eye) followed by the lash centre lines (16 points), tangents and radii, for the
default person (~215 lashes). Prints the median and 90th percentile over many repeats.

    python tools/bench_sampling.py [--repeats 2000]
"""

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")  # one core, as the target says

import numpy as np  # noqa: E402

from lashgen.eye import default_eye  # noqa: E402
from lashgen.model import default_params, sample_lashes  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=2000)
    args = ap.parse_args()
    params, eye = default_params(), default_eye()
    for s in range(20):  # warm up caches (von Mises tables, eye region)
        sample_lashes(params, eye, s).curves(16)
    times = []
    for s in range(args.repeats):
        t0 = time.perf_counter()
        lashes = sample_lashes(params, eye, s)
        lashes.curves(16)
        lashes.radii(16)
        times.append(time.perf_counter() - t0)
    t = np.array(times) * 1e3
    print(f"lashes per set: {len(lashes)} ({int(lashes.lid_mask('upper').sum())} upper)")
    print(f"sampling + geometry, both lids: median {np.median(t):.2f} ms, "
          f"p90 {np.percentile(t, 90):.2f} ms, min {t.min():.2f} ms over {args.repeats} sets (target <= 2 ms)")


if __name__ == "__main__":
    main()
