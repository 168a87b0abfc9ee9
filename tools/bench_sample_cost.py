"""Seconds per synth sample of two lashgen checkouts, paired sample by sample.

Each checkout runs in its own long-lived process (its kernels stay compiled) that renders
the samples it is told to, one at a time; the two processes take turns on the same
(seed, index), so both see the same moments of the machine's load, and the ratio of each
pair is a paired measurement. After one untimed warm-up sample each, every index is
rendered ``--repeats`` times by each side (alternating which side goes first) and the
fastest of a side's repeats is its time for that sample (other jobs only ever add time).
That leaves out kernel compilation (a repeat finds its kernel compiled). With
``--with-compilation`` each side starts with an empty drjit kernel cache and a sample's time is
its first render, compilation included, as a ``lashgen synth`` worker pays it.

    python tools/bench_sample_cost.py --before /path/to/old/checkout --after . \\
        --k 6 --spp 42 [--width 640 --height 480] [--threads 1] [--repeats 2] \\
        [--sampler multijitter] [--after-config JSON] [--with-compilation]

Prints, per sample, both sides' seconds of ``encode_sample`` (everything a worker does:
geometry, scene, path tracing, labels, keypoints, encoding; not the driver's file writes)
and their ratio, then the median and range of the ratios, and the same for the path
tracing stage alone.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile

# the child: reads "index" lines, answers one JSON line of stage seconds per sample
CHILD = r"""
import json, sys, tempfile
from lashgen.synth.config import defaults
from lashgen.synth.sample import draw_spec, encode_sample
cfg = defaults()
cfg["image"].update(json.loads(sys.argv[1]))
for section, values in json.loads(sys.argv[3]).items():  # the side's config overrides
    cfg[section].update(values)
seed = int(sys.argv[2])
scratch = tempfile.mkdtemp(prefix="lashgen-cost-")
for line in sys.stdin:
    t = {}
    encode_sample(draw_spec(cfg, seed, int(line)), cfg, scratch=scratch, timings=t)
    print(json.dumps(t), flush=True)
"""


class Side:
    """One checkout's rendering process."""

    def __init__(self, root, image, seed, threads, overrides=None, empty_kernel_cache=False):
        env = dict(os.environ, PYTHONPATH=os.path.abspath(root), LASHGEN_THREADS=str(threads))
        if empty_kernel_cache:  # drjit keeps compiled kernels in $HOME/.drjit
            env["HOME"] = tempfile.mkdtemp(prefix="lashgen-cost-home-")
        self.proc = subprocess.Popen([sys.executable, "-c", CHILD, json.dumps(image), str(seed),
                                      json.dumps(overrides or {})], env=env,
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                                     cwd=tempfile.gettempdir())

    def render(self, index):
        self.proc.stdin.write(f"{index}\n")
        self.proc.stdin.flush()
        line = self.proc.stdout.readline()
        if not line:
            raise SystemExit(f"the process for index {index} ended without an answer")
        return json.loads(line)

    def close(self):
        self.proc.stdin.close()
        self.proc.wait()


def load():
    return os.getloadavg()[0]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--before", required=True, help="checkout of the code to compare against")
    ap.add_argument("--after", default=".", help="checkout measured (default: this one)")
    ap.add_argument("--k", type=int, default=6, help="samples (indices 0 .. k-1)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=480)
    ap.add_argument("--spp", type=int, default=42)
    ap.add_argument("--sampler", default=None, help="the same RGB sampler for both sides (default: each side's own)")
    ap.add_argument("--threads", type=int, default=1, help="render threads of each side")
    ap.add_argument("--repeats", type=int, default=2, help="renders of each sample by each side")
    ap.add_argument("--after-config", type=json.loads, default=None,
                    help='synth config overrides of the measured side, JSON by section, e.g. '
                         '\'{"lighting": {"kinds": {"rig": 1, "environment": 0, "window": 0, "ring": 0}}}\'')
    ap.add_argument("--with-compilation", action="store_true",
                    help="each side starts with an empty kernel cache; a sample's time is its first render")
    ap.add_argument("--json", default=None, help="also write every timing here")
    a = ap.parse_args(argv)
    if a.with_compilation:
        a.repeats = 1
    image = {"width": a.width, "height": a.height, "spp": a.spp, **({"sampler": a.sampler} if a.sampler else {})}
    sides = {"before": Side(a.before, image, a.seed, a.threads, empty_kernel_cache=a.with_compilation),
             "after": Side(a.after, image, a.seed, a.threads, a.after_config, empty_kernel_cache=a.with_compilation)}
    if a.after_config:
        print(f"measured side's config overrides: {json.dumps(a.after_config)}")
    print(f"load average at start {load():.2f}; {a.width}x{a.height}, {a.spp} spp, {a.threads} thread(s), "
          f"sampler {a.sampler or 'of each side'}, {a.repeats} repeats, samples 0-{a.k - 1} of seed {a.seed}"
          + (", compilation included (first renders, empty kernel caches)" if a.with_compilation else ""), flush=True)
    for s in sides.values():
        s.render(10_000)  # warm-up: kernels compiled, texture banks built
    rows = []
    for index in range(a.k):
        best = {"before": None, "after": None}
        for r in range(a.repeats):
            order = ("before", "after") if (index + r) % 2 == 0 else ("after", "before")
            for name in order:
                t = sides[name].render(index)
                if best[name] is None or t["total"] < best[name]["total"]:
                    best[name] = t
        row = {"index": index, "before": best["before"], "after": best["after"], "load": load()}
        rows.append(row)
        b, f = best["before"], best["after"]
        print(f"sample {index}: before {b['total']:6.2f} s (render {b['render']:6.2f})  after {f['total']:6.2f} s "
              f"(render {f['render']:6.2f})  ratio {f['total'] / b['total']:.3f} (render {f['render'] / b['render']:.3f})"
              f"  load {row['load']:.2f}", flush=True)
    for s in sides.values():
        s.close()
    for key in ("total", "render"):
        ratios = [r["after"][key] / r["before"][key] for r in rows]
        sum_ratio = sum(r["after"][key] for r in rows) / sum(r["before"][key] for r in rows)
        print(f"{key}: median ratio {statistics.median(ratios):.3f} (range {min(ratios):.3f}-{max(ratios):.3f}), "
              f"ratio of sums {sum_ratio:.3f}; before {statistics.median(r['before'][key] for r in rows):.2f} s, "
              f"after {statistics.median(r['after'][key] for r in rows):.2f} s per sample (medians)")
    stages = sorted(set(rows[0]["after"]) - {"total"})
    print("after, median seconds per stage: " + ", ".join(
        f"{k} {statistics.median(r['after'].get(k, 0.0) for r in rows):.2f}" for k in stages))
    print(f"load average at end {load():.2f}")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump({"settings": vars(a), "rows": rows}, fh, indent=1)


if __name__ == "__main__":
    main()
