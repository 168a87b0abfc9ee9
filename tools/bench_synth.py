"""Benchmarks of ``lashgen synth`` (run on an otherwise idle machine).

1. overhead: wall time per sample of a synth run vs the bare ``mi.render`` time of the
   same scenes at the same resolution and spp (target <= 1.15x);
2. throughput: images per minute at 640x480, 64 spp, for 1 and 2 workers;
3. memory: peak resident memory of the coordinator and of each worker for n = 50 vs
   n = 500 (at a small resolution, so that 500 samples take minutes, not hours).

    python tools/bench_synth.py overhead [--k 6] [--width 640 --height 480 --spp 64]
    python tools/bench_synth.py throughput [--k 6]
    python tools/bench_synth.py memory [--sizes 50 500]
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path


def synth_cmd(out, n, args, workers=1):
    return [sys.executable, "-m", "lashgen.cli", "synth", "--n", str(n), "--out", str(out), "--quiet",
            "--width", str(args.width), "--height", str(args.height), "--spp", str(args.spp), "--workers", str(workers)]


def timed_run(cmd):
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def bare_render_times(args, indices):
    """mi.render wall time of each sample's scene (after one warm-up render)."""
    code = f"""
import json, time, numpy as np
from lashgen.render.backend import mitsuba
mi = mitsuba()
from lashgen.synth.config import defaults
from lashgen.synth.sample import draw_spec
from lashgen.render.scene import build_scene, Look
from lashgen.camera import Camera
from lashgen.eye import build_eye_region, Morphology
from lashgen.model import sample_lashes
from lashgen.model.params import LashSetParams
cfg = defaults(); cfg['image'].update(width={args.width}, height={args.height}, spp={args.spp})
out = []
for n, i in enumerate([0] + {list(indices)}):
    s = draw_spec(cfg, 0, i)
    eye = build_eye_region(Morphology.from_dict(s.morphology))
    lashes = sample_lashes(LashSetParams.from_dict(s.params), eye, s.lash_seed)
    scene, _ = build_scene(mi, eye, lashes, [Camera.from_dict(s.camera)], s.lights, Look(**s.look), spp={args.spp},
                           light_scale=s.light_scale, target=s.light_target)
    t = time.perf_counter(); np.asarray(mi.render(scene, spp={args.spp}, seed=s.render_seed)); dt = time.perf_counter() - t
    if n: out.append(dt)
print(json.dumps(out))
"""
    r = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True)
    return json.loads(r.stdout.strip().splitlines()[-1])


def overhead(args):
    with tempfile.TemporaryDirectory() as tmp:
        # a run of 1 sample pays process start and kernel compilation once; a run of 1 + k
        # samples pays them once too: the difference is the steady per-sample cost
        t1 = timed_run(synth_cmd(Path(tmp) / "a", 1, args))
        tk = timed_run(synth_cmd(Path(tmp) / "b", 1 + args.k, args))
    per_sample = (tk - t1) / args.k
    bare = bare_render_times(args, range(1, 1 + args.k))
    mean_bare = sum(bare) / len(bare)
    print(f"{args.width}x{args.height}, {args.spp} spp, 1 worker: synth {per_sample:.2f} s per sample, bare mi.render "
          f"{mean_bare:.2f} s (same scenes) -> ratio {per_sample / mean_bare:.3f} (target <= 1.15)")
    return per_sample, mean_bare


def throughput(args):
    for workers in (1, 2):
        with tempfile.TemporaryDirectory() as tmp:
            t1 = timed_run(synth_cmd(Path(tmp) / "a", workers, args, workers))
            tk = timed_run(synth_cmd(Path(tmp) / "b", workers + args.k, args, workers))
        per = (tk - t1) / args.k
        print(f"{args.width}x{args.height}, {args.spp} spp, {workers} worker(s): {60.0 / per:.1f} images/min "
              f"({per:.2f} s per image)")


def _rss_kb(pid):
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    except OSError:
        return 0
    return 0


def _children(pid):
    out = []
    for p in Path("/proc").iterdir():
        if p.name.isdigit():
            try:
                if int((p / "stat").read_text().split(")")[1].split()[1]) == pid:
                    out.append(int(p.name))
            except (OSError, IndexError, ValueError):
                pass
    return out


def memory(args):
    for n in args.sizes:
        with tempfile.TemporaryDirectory() as tmp:
            p = subprocess.Popen(synth_cmd(Path(tmp) / "d", n, args), stdout=subprocess.DEVNULL)
            peak = {"coordinator": 0, "worker": 0}
            samples = []
            stop = threading.Event()

            def poll():
                while not stop.is_set():
                    peak["coordinator"] = max(peak["coordinator"], _rss_kb(p.pid))
                    kids = _children(p.pid)
                    w = max((_rss_kb(c) for c in kids), default=0)
                    peak["worker"] = max(peak["worker"], w)
                    samples.append(w)
                    time.sleep(0.5)

            th = threading.Thread(target=poll, daemon=True)
            th.start()
            t0 = time.time()
            p.wait()
            stop.set()
            th.join()
            third = max(len(samples) // 3, 1)
            early = max(samples[:third], default=0)
            late = max(samples[-third:], default=0)
        print(f"n={n} at {args.width}x{args.height}, {args.spp} spp ({time.time() - t0:.0f} s): peak RSS coordinator "
              f"{peak['coordinator'] / 1024:.0f} MiB, worker {peak['worker'] / 1024:.0f} MiB "
              f"(worker peak in the first third {early / 1024:.0f} MiB, last third {late / 1024:.0f} MiB)")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("what", choices=["overhead", "throughput", "memory"])
    ap.add_argument("--k", type=int, default=6)
    ap.add_argument("--width", type=int)
    ap.add_argument("--height", type=int)
    ap.add_argument("--spp", type=int)
    ap.add_argument("--sizes", type=int, nargs="+", default=[50, 500])
    args = ap.parse_args()
    small = args.what == "memory"
    args.width = args.width or (160 if small else 640)
    args.height = args.height or (120 if small else 480)
    args.spp = args.spp or (4 if small else 64)
    {"overhead": overhead, "throughput": throughput, "memory": memory}[args.what](args)


if __name__ == "__main__":
    os.environ.setdefault("PYTHONUNBUFFERED", "1")
    main()
