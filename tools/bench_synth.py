"""Benchmarks of ``lashgen synth``. The machine's load is printed with every result: on a
shared machine, prefer the load-independent figures (RMSE at a given spp, CPU-seconds).

1. overhead: wall time per sample of a synth run vs the bare ``mi.render`` time of the
   same scenes at the same resolution and spp (target <= 1.15x);
2. throughput: what a user waits for, ``lashgen synth --n N --out DIR`` end to end in a
   fresh process (start-up and kernel compilation included), beside the steady state
   (the time of N samples minus that of 1, per sample), for 1 and 2 workers;
3. memory: peak resident memory of the coordinator and of each worker for n = 50 vs
   n = 500 (at a small resolution, so that 500 samples take minutes, not hours);
4. profile: seconds (wall and CPU) of each stage of one sample (geometry, scene building,
   path tracing, label pass, keypoints, noise, PNG/EXR/meta encoding, writing), first
   sample (kernel compilation) and the median of the next ones, and the bytes of each file;
5. quality: RMSE (8-bit sRGB units, before sensor noise) against a ``--ref-spp`` render of
   the same sample, over the image and over the lash pixels (matte > 0.1), of render
   variants (sampler, spp, max_depth, rr_depth), with CPU-seconds per render;
6. scaling: steady-state images/min of the local backend and of Ray (one 2-CPU node with
   1 or 2 workers, two 1-CPU nodes via ray.cluster_utils.Cluster).
7. sizes: each file of a dataset re-encoded at other PNG levels, EXR compressions, half
   floats, gzip (the measurements behind the output encodings);
8. settings: images/min of ``lashgen synth --n K`` end to end (start-up included) with the
   render settings and worker layout of before this work (independent sampler, 64 spp,
   uniform light sampling, one worker with every core's thread) against today's defaults,
   the two taking turns on the same samples, ``--repeats`` rounds.

    python tools/bench_synth.py overhead [--k 6] [--width 640 --height 480 --spp 42]
    python tools/bench_synth.py throughput [--k 20] [--workers 1 2]
    python tools/bench_synth.py memory [--sizes 50 500]
    python tools/bench_synth.py profile [--k 4]
    python tools/bench_synth.py quality [--k 8] [--width 320 --height 240] [--ref-spp 1024]
    python tools/bench_synth.py scaling [--k 12] [--width 320 --height 240 --spp 16]
    python tools/bench_synth.py sizes DIR
    python tools/bench_synth.py settings [--k 8] [--repeats 2] [--config JSON]
"""

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np


def synth_cmd(out, n, args, workers=1):
    return [sys.executable, "-m", "lashgen.cli", "synth", "--n", str(n), "--out", str(out), "--quiet",
            "--width", str(args.width), "--height", str(args.height), "--spp", str(args.spp), "--workers", str(workers)]


def timed_run(cmd, *, cpu=False, env=None, cwd=None):
    """Wall seconds of a command (and, with cpu, the CPU-seconds of it and its waited-for
    descendants: the local backend's workers, not Ray's actors)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, env=env, cwd=cwd)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    used = after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime
    return (wall, used) if cpu else wall


def load():
    return "load average %.1f %.1f %.1f on %d cores" % (*os.getloadavg(), os.cpu_count())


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
                           light_scale=s.light_scale, target=s.light_target, sampler=cfg['image']['sampler'],
                           light_sampling=cfg['image']['light_sampling'])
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
    """The README's command end to end beside the steady state (runs of 1 and of k samples)."""
    for workers in args.workers:
        with tempfile.TemporaryDirectory() as tmp:
            l0 = load()
            t1, c1 = timed_run(synth_cmd(Path(tmp) / "a", workers, args, workers), cpu=True)
            tk, ck = timed_run(synth_cmd(Path(tmp) / "b", args.k, args, workers), cpu=True)
        per = (tk - t1) / max(args.k - workers, 1)
        print(f"{args.width}x{args.height}, {args.spp} spp, {workers} worker(s), n={args.k}: end to end {tk:.0f} s "
              f"= {60.0 * args.k / tk:.2f} images/min ({ck / args.k:.1f} CPU-s per image); steady state "
              f"{60.0 / per:.2f} images/min ({(ck - c1) / max(args.k - workers, 1):.1f} CPU-s per image); "
              f"a run of {workers} took {t1:.0f} s [{l0} -> {load()}]", flush=True)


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


PROFILE_CODE = r'''
import json, sys, tempfile, time
from pathlib import Path
from lashgen.synth.config import defaults
from lashgen.synth.sample import draw_spec, encode_sample, write_sample
a = json.loads(sys.argv[1])
cfg = defaults(); cfg["image"].update(width=a["width"], height=a["height"], spp=a["spp"])
t0 = time.perf_counter()
from lashgen.render.backend import mitsuba
mitsuba()
print(json.dumps({"startup": time.perf_counter() - t0}), flush=True)
out = Path(tempfile.mkdtemp())
for i in range(a["k"]):
    t, c0 = {}, time.process_time()
    s = draw_spec(cfg, 0, i)
    e = encode_sample(s, cfg, scratch=out / ".work", timings=t)
    w = time.perf_counter(); write_sample(out, e); t["write"] = time.perf_counter() - w
    t["total"] += t["write"]
    print(json.dumps({"sample": i, "wall": t, "cpu": time.process_time() - c0,
                      "bytes": {k: len(b) for k, (_, b) in e.files.items()}}), flush=True)
'''


def profile(args):
    l0 = load()
    r = subprocess.run([sys.executable, "-c", PROFILE_CODE, json.dumps(vars(args))], check=True,
                       capture_output=True, text=True)
    rows = [json.loads(x) for x in r.stdout.splitlines() if x.startswith("{")]
    start, samples = rows[0]["startup"], rows[1:]
    stages = list(samples[0]["wall"])
    print(f"{args.width}x{args.height}, {args.spp} spp, 1 process [{l0} -> {load()}]; start-up (imports, "
          f"variant) {start:.1f} s")
    print("stage        first sample (s)   median of the next %d (s)   share of the median" % (len(samples) - 1))
    med = {k: statistics.median(x["wall"][k] for x in samples[1:]) for k in stages} if len(samples) > 1 else {}
    for k in stages:
        m = med.get(k, float("nan"))
        print(f"{k:12s} {samples[0]['wall'][k]:10.2f} {m:22.2f} {100 * m / med.get('total', 1):18.0f} %")
    cpu = statistics.median(x["cpu"] for x in samples[1:]) if len(samples) > 1 else samples[0]["cpu"]
    print(f"CPU-seconds per sample (median after the first): {cpu:.1f}")
    sizes = {k: statistics.mean(x["bytes"][k] for x in samples) for k in samples[0]["bytes"]}
    print("mean bytes: " + ", ".join(f"{k} {v / 1e6:.3f} MB" for k, v in sizes.items())
          + f"; total {sum(sizes.values()) / 1e6:.3f} MB per sample")


QUALITY_CODE = r"""
import json, sys, time
import numpy as np
from lashgen.render.backend import mitsuba
from lashgen.synth.config import defaults
from lashgen.synth.sample import draw_spec, _skin_hairs
from lashgen.render.scene import build_scene, sensor_dict, Look
from lashgen.render.labels import label_pass
from lashgen.render.denoise import denoise, guided_integrator, split_guided
from lashgen.render.extra_samples import REFRACTIVE_SHAPES, add_samples, extra_sample_counts, lash_pixels, pixels_through
from lashgen.image import auto_exposure, fill_nonfinite, srgb_encode
EXTRA_PIXELS = None  # per sample: (lash pixels, pixels seen through the eye's refraction, pixel count)
from lashgen.camera import Camera
from lashgen.eye import build_eye_region, Morphology
from lashgen.model import sample_lashes
from lashgen.model.params import LashSetParams
a = json.loads(sys.argv[1])
mi = mitsuba()
cfg = defaults(); cfg["image"].update(width=a["width"], height=a["height"])

def scene_of(s, lights):
    eye = build_eye_region(Morphology.from_dict(s.morphology))
    lashes = sample_lashes(LashSetParams.from_dict(s.params), eye, s.lash_seed)
    # the brows and vellus hair synth draws (without: the scenes of the tables before they counted)
    hairs = _skin_hairs(s, eye, lashes) if a["skin_hair"] else None
    return build_scene(mi, eye, lashes, [Camera.from_dict(s.camera)], s.lights, Look(**s.look), spp=4,
                       light_scale=s.light_scale, target=s.light_target, light_sampling=lights, skin_hairs=hairs)

def render(scenes, cam, v, seed):  # CPU-seconds of the whole process: the render and the denoiser
    sensor = mi.load_dict(sensor_dict(mi, cam, spp=v["spp"], sampler=v["sampler"], seed=seed))
    path = {"type": "path", "max_depth": v["max_depth"], "rr_depth": v["rr_depth"]}
    dn = v.get("denoise", "off")
    integ = mi.load_dict(guided_integrator(path) if dn == "guided" else path)
    c, t = time.process_time(), time.perf_counter()
    # a rare NaN sample takes its neighbours' mean, as in synth (lashgen.render.denoise.render_rgb)
    scene = scenes[v.get("lights", "uniform")]
    img = fill_nonfinite(np.asarray(mi.render(scene, sensor=sensor, integrator=integ, seed=seed), dtype=np.float32))[0]
    if v.get("lash_spp") or v.get("eye_spp"):  # more samples in the lash pixels (matte > 0.05 of the 16-ray
        # label pass) and those seen through the eye's refraction, as synth; traced through the
        # scene's own sensor: the same camera, lens and film as this one
        path_integ = integ if dn != "guided" else mi.load_dict(path)
        lash_px, eye_px, n_px = EXTRA_PIXELS
        groups = extra_sample_counts(n_px, [(lash_px, v["lash_spp"]), (eye_px, v["eye_spp"])])
        img[..., :3] = add_samples(mi, scene, img[..., :3], v["spp"], groups, seed, integrator=path_integ)
    if dn == "guided":
        img = denoise(*split_guided(img))
    elif dn == "color":
        img = denoise(img)
    return img, time.process_time() - c, time.perf_counter() - t, sensor.sampler().sample_count()

def to8(img, scale):
    return srgb_encode(np.clip(img * scale, 0, 1)) * 255.0

def highpass(x):  # detail finer than ~2 px: the image minus its Gaussian blur (sigma 1 px)
    import cv2
    return x - cv2.GaussianBlur(x.astype(np.float32), (0, 0), 1.0)

def detail(hv, hr, m):  # the share of the reference's fine detail a variant keeps: its noise (independent of
    # the reference's) averages out, a blur (a denoiser's smear) lowers it; ~1 x the baseline = nothing lost
    return float((hv[m] * hr[m]).sum() / (hr[m] * hr[m]).sum())

ref_v = {"sampler": "independent", "spp": a["ref_spp"], "max_depth": 8, "rr_depth": 5}
for i in range(a["k"]):
    s = draw_spec(cfg, a["seed"], i)
    cam = Camera.from_dict(s.camera)
    scenes = {"uniform": scene_of(s, "uniform")}
    info = scenes["uniform"][1]
    scenes = {"uniform": scenes["uniform"][0]}
    if any(v.get("lights") == "power" for v in a["variants"]):
        scenes["power"] = scene_of(s, "power")[0]
    hair = "_hair" if a["skin_hair"] else ""
    cached = (f"{a['ref_cache']}/ref_{a['width']}x{a['height']}_{a['ref_spp']}_{a['seed']}_{i}{hair}.npy"
              if a.get("ref_cache") else None)
    try:  # a reference of the same sample (the scene is bit-identical between builds) from an earlier run
        ref, ref_cpu = fill_nonfinite(np.load(cached))[0], float("nan")
    except (TypeError, OSError):
        ref, ref_cpu, _, _ = render(scenes, cam, ref_v, 12345 + i)
        if cached:
            np.save(cached, ref)
    labels = {}
    for n in a["label_samples"]:  # the label pass's rays: CPU-seconds, matte error vs the most rays
        c = time.process_time()
        labels[n] = label_pass(mi, scenes["uniform"], info, cam, subsamples=n, seed=s.render_seed)
        labels[n] = (labels[n], time.process_time() - c)
    top = labels[max(labels)][0].alpha
    for n, (lab, cpu) in labels.items():
        m = top > 0.1  # the lash pixels of the most-rays matte
        print(json.dumps({"sample": i, "label_samples": n, "cpu_s": cpu, "matte_mae": float(np.abs(lab.alpha - top)[m].mean()),
                          "instances_agree": float((lab.instances == labels[max(labels)][0].instances)[m].mean())}), flush=True)
    lash = labels[16][0].alpha > 0.1 if 16 in labels else top > 0.1
    eye_px = (pixels_through(mi, scenes["uniform"], REFRACTIVE_SHAPES, s.render_seed)
              if any(v.get("eye_spp") for v in a["variants"]) else [])
    EXTRA_PIXELS = (lash_pixels(labels[16][0].alpha if 16 in labels else top, 0.05), eye_px, top.size)
    scale = auto_exposure(ref)
    r8 = to8(ref, scale)
    hr = highpass(r8)
    whole = np.ones(lash.shape, bool)
    # fixed order, repeated on the first samples: pass 0 scores (and on sample 0 compiles), later passes time
    for rep in range(a["repeats"] if i < a["timed_samples"] else 1):
        for v in a["variants"]:
            img, cpu, wall, spp = render(scenes, cam, v, s.render_seed)
            v8 = to8(img, scale)
            d = (v8 - r8) ** 2
            hv = highpass(v8) if rep == 0 else None
            if rep == 0:
                np.save(f"{a['save']}/s{i}_{v['name'].replace(' ', '_').replace(',', '')}.npy", to8(img, scale).astype(np.uint8)) if a.get("save") else None
            print(json.dumps({"sample": i, "rep": rep, "variant": v["name"], "spp": spp, "rmse": float(np.sqrt(d.mean())),
                              "sse": float(d.sum()), "sse_lash": float(d[lash].sum()), "n_px": int(d.size),
                              "n_lash": int(lash.sum() * d.shape[-1]),
                              "rmse_lash": float(np.sqrt(d[lash].mean())) if lash.any() else None,
                              "lash_px": int(lash.sum()), "cpu_s": cpu, "wall_s": wall, "ref_cpu_s": ref_cpu,
                              "detail": detail(hv, hr, whole) if rep == 0 else None,
                              "detail_lash": detail(hv, hr, lash) if rep == 0 and lash.any() else None}), flush=True)
    if a.get("save"):
        np.save(f"{a['save']}/s{i}_ref.npy", r8.astype(np.uint8)); np.save(f"{a['save']}/s{i}_lash.npy", lash)
"""


# (sampler, spp, max_depth, rr_depth, light sampling, denoise). spp the samplers accept as
# given: squares (stratified), products n (n + 0 or 1) (multijitter: 30, 42), squares of primes
# (orthogonal), powers of 4 (ldsampler: 32 renders 64)
VARIANTS = [("independent", 64, 8, 5, "uniform", "off"),
            ("multijitter", 49, 8, 5, "uniform", "off"), ("multijitter", 36, 8, 5, "uniform", "off"),
            ("independent", 64, 8, 5, "power", "off"), ("multijitter", 49, 8, 5, "power", "off"),
            ("multijitter", 36, 8, 5, "power", "off"), ("multijitter", 25, 8, 5, "power", "off"),
            ("multijitter", 16, 8, 5, "power", "off"),
            ("multijitter", 16, 8, 5, "uniform", "guided"), ("multijitter", 25, 8, 5, "power", "guided"),
            ("multijitter", 16, 8, 5, "power", "guided"), ("multijitter", 16, 8, 5, "power", "color"),
            ("multijitter", 9, 8, 5, "power", "guided"), ("multijitter", 4, 8, 5, "power", "guided")]


def quality(args):
    chosen = VARIANTS
    if args.variants:  # SAMPLER:SPP:LIGHTS:DENOISE[:MAX_DEPTH[:RR_DEPTH[:LASH_SPP[:EYE_SPP]]]] (depth 8, rr 5,
        chosen = []    # no extra samples); the first is the baseline
        for x in args.variants:
            f = x.split(":") + [""] * 8
            chosen.append((f[0], int(f[1]), int(f[4] or 8), int(f[5] or 5), f[2] or "uniform", f[3] or "off",
                           int(f[6] or 0), int(f[7] or 0)))
    chosen = [c + (0,) * (8 - len(c)) for c in chosen]
    variants = [{"name": f"{s} {n} spp, depth {d}, rr {r}, lights {li}, denoise {dn}" + (f", lash +{ls}" if ls else "")
                 + (f", eye +{es}" if es else ""), "sampler": s, "spp": n, "max_depth": d, "rr_depth": r, "lights": li,
                 "denoise": dn, "lash_spp": ls, "eye_spp": es}
                for s, n, d, r, li, dn, ls, es in chosen]
    l0 = load()
    p = subprocess.Popen([sys.executable, "-c", QUALITY_CODE, json.dumps({**vars(args), "variants": variants})],
                         stdout=subprocess.PIPE, text=True)
    rows, lab = [], []
    for line in p.stdout:
        line = line[line.find("{"):] if "{" in line else line  # a Mitsuba warning's colour code may lead
        if line.startswith("{"):
            (lab if "label_samples" in line else rows).append(json.loads(line))
            if args.raw:
                print(line.rstrip(), flush=True)
    if p.wait():
        raise SystemExit("quality: the render process failed")
    # a sampler rounds some counts (ldsampler to powers of 4, multijitter and stratified to
    # grids): name each variant by what it rendered, not what it was asked for
    for v in variants:
        got = {r["spp"] for r in rows if r["variant"] == v["name"]}
        if got and got != {v["spp"]}:
            new = v["name"].replace(f" {v['spp']} spp", f" {v['spp']} -> {'/'.join(map(str, sorted(got)))} spp")
            for r in rows:
                r["variant"] = new if r["variant"] == v["name"] else r["variant"]
            v["name"] = new
    base = variants[0]["name"]
    scored = [r for r in rows if r["rep"] == 0]
    by = {v["name"]: [r for r in scored if r["variant"] == v["name"]] for v in variants}
    # cost: CPU-seconds of the timed passes (rep >= 1: kernels compiled) of the first samples
    cost = {v["name"]: statistics.median([r["cpu_s"] for r in rows if r["variant"] == v["name"] and r["rep"] >= 1]
                                         or [r["cpu_s"] for r in by[v["name"]]]) for v in variants}
    ks = sorted({r["sample"] for r in scored})

    def ratios(name, key):  # per sample: variant / baseline
        b = {r["sample"]: r[key] for r in by[base]}
        return [r[key] / b[r["sample"]] for r in by[name] if r[key] and b[r["sample"]]]

    print(f"{args.width}x{args.height}, reference {args.ref_spp} spp independent depth 8, {len(ks)} samples "
          f"(seed {args.seed}); CPU-s: median of {args.repeats - 1} timed passes over the first "
          f"{args.timed_samples} samples [{l0} -> {load()}]")
    print(f"{'variant':64s} RMSE  lash   RMSE/b lash/b worst/b worst-lash/b  CPU-s  images/min x  "
          f"samples <= base on both  detail/b lash detail/b (worst)")
    for v in variants:
        r, n = by[v["name"]], v["name"]
        both = sum(1 for x, y in zip(ratios(n, "rmse"), ratios(n, "rmse_lash")) if x <= 1.0 and y <= 1.0)
        print(f"{n:64s} {statistics.median(x['rmse'] for x in r):5.2f} "
              f"{statistics.median(x['rmse_lash'] for x in r if x['rmse_lash'] is not None):5.2f}  "
              f"{statistics.median(ratios(n, 'rmse')):6.3f} {statistics.median(ratios(n, 'rmse_lash')):6.3f} "
              f"{max(ratios(n, 'rmse')):7.3f} {max(ratios(n, 'rmse_lash')):12.3f} {cost[n]:6.2f} "
              f"{cost[base] / cost[n]:12.2f}  {both}/{len(r)}" + (
                  f"  {statistics.median(ratios(n, 'detail')):.3f} {statistics.median(ratios(n, 'detail_lash')):.3f} "
                  f"({min(ratios(n, 'detail_lash')):.3f})" if r and r[0].get("detail") is not None else ""))
    # pooled over the samples: every pixel of every sample weighs the same (the RMSE of the whole set)
    def pooled(name):
        r = by[name]
        return (float(np.sqrt(sum(x["sse"] for x in r) / sum(x["n_px"] for x in r))),
                float(np.sqrt(sum(x["sse_lash"] for x in r) / max(sum(x["n_lash"] for x in r), 1))))
    pb = pooled(base)
    print(f"{'variant, pooled over the samples':64s} RMSE  lash   RMSE/b lash/b  images/min x")
    for v in variants:
        p = pooled(v["name"])
        print(f"{v['name']:64s} {p[0]:5.2f} {p[1]:5.2f}  {p[0] / pb[0]:6.3f} {p[1] / pb[1]:6.3f}  "
              f"{cost[base] / cost[v['name']]:12.2f}")
    for n in sorted({x["label_samples"] for x in lab}):
        r = [x for x in lab if x["label_samples"] == n]
        print(f"label pass, {n:3d} rays per lash pixel: CPU-s median {statistics.median(x['cpu_s'] for x in r):.2f}, "
              f"matte mean abs error vs {max(x['label_samples'] for x in lab)} rays "
              f"{statistics.median(x['matte_mae'] for x in r):.4f}, instance ids agree on "
              f"{100 * statistics.median(x['instances_agree'] for x in r):.1f} % of lash pixels")


SCALING_CODE = r'''
import json, statistics, sys, tempfile, time
from lashgen.synth import runner
from lashgen.synth.config import defaults
a = json.loads(sys.argv[1])
if a["backend"] == "ray":
    import ray
    from ray.cluster_utils import Cluster
    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": a["head_cpus"], "include_dashboard": False})
    for c in a["more_nodes"]:
        cluster.add_node(num_cpus=c)
    ray.init(address=cluster.address, log_to_driver=False)
cfg = defaults(); cfg["image"].update(width=a["width"], height=a["height"], spp=a["spp"])
assigned, overhead, written, real_write = {}, [], [], runner._write

def write(out_dir, sample):  # dispatch overhead: assignment to written row, minus the worker's own time
    real_write(out_dir, sample)
    written.append(time.perf_counter())
    if sample.index >= a["workers"]:  # the first sample of each worker also waits for its start-up
        overhead.append(time.perf_counter() - assigned[sample.index] - sample.seconds)

def event(kind, index, pid):
    if kind == "assigned":
        assigned[index] = time.perf_counter()

runner._write = write
t = time.perf_counter()
runner.run_synth(cfg, n=a["k"], out_dir=tempfile.mkdtemp(), quiet=True, backend=a["backend"], workers=a["workers"],
                 cpus_per_worker=a.get("cpus_per_worker"), on_event=event,
                 log=lambda m: print(f"{time.strftime('%H:%M:%S')} {m.strip()}", file=sys.stderr, flush=True))
total = time.perf_counter() - t
w = a["workers"]
# steady state: the rows after the first w (every worker started and compiled by then)
steady = (len(written) - w) / (written[-1] - written[w - 1]) * 60.0
print(json.dumps({"total": total, "steady": steady, "overhead": statistics.median(overhead) if overhead else float("nan")}))
if a["backend"] == "ray":
    ray.shutdown(); cluster.shutdown()
'''


def scaling(args):
    """Images/min of the same k samples (indices 0 .. k-1) under each setup, one fresh
    process per run: end to end (start-up included) and steady (the rows written after each
    worker's first, over the time they took), and the dispatch overhead per sample
    (assignment to written row minus the worker's own render-and-encode time: the part a
    backend adds, little affected by the machine's load). Setups alternate round by round;
    medians over the rounds."""
    def run(backend, w, head=2, more=(), c=None):
        r = subprocess.run([sys.executable, "-c", SCALING_CODE, json.dumps(
            {**vars(args), "backend": backend, "head_cpus": head, "more_nodes": list(more), "workers": w,
             "cpus_per_worker": c})], check=True, stdout=subprocess.PIPE, text=True)
        return json.loads(r.stdout.strip().splitlines()[-1])

    setups = [("local, 1 worker x 2 threads", lambda: run("local", 1)),
              ("ray, one 2-CPU node, 1 worker x 2 CPUs", lambda: run("ray", 1, c=2)),
              ("local, 2 workers x 1 thread", lambda: run("local", 2)),
              ("ray, one 2-CPU node, 2 workers x 1 CPU", lambda: run("ray", 2, c=1)),
              ("ray, two 1-CPU nodes, 2 workers x 1 CPU", lambda: run("ray", 2, head=1, more=[1], c=1))]
    print(f"{args.width}x{args.height}, {args.spp} spp, k={args.k}, {args.repeats} round(s), setups alternate")
    results = {name: [] for name, _ in setups}
    for rnd in range(args.repeats):
        for name, fn in setups:
            l0 = load()
            r = fn()
            results[name].append((60.0 * args.k / r["total"], r["steady"], r["overhead"]))
            print(f"  round {rnd + 1}: {name}: {60.0 * args.k / r['total']:.2f} images/min end to end "
                  f"({r['total']:.0f} s for {args.k}), {r['steady']:.2f} steady, dispatch overhead "
                  f"{1000 * r['overhead']:.0f} ms per sample [{l0}]", flush=True)
    base = [statistics.median(x[i] for x in results[setups[0][0]]) for i in (0, 1)]
    for name, _ in setups:
        e, st, o = (statistics.median(x[i] for x in results[name]) for i in (0, 1, 2))
        print(f"{name:42s} median {e:.2f} images/min end to end ({e / base[0]:.3f}x local 1 worker), "
              f"{st:.2f} steady ({st / base[1]:.3f}x); dispatch overhead {1000 * o:.0f} ms per sample")


def sizes(args):
    """Bytes (and encoding ms) of each sample's files of dataset DIR under other encodings:
    PNG levels, EXR compressions and half floats for depth, gzip for the meta."""
    import gzip

    import numpy as np

    from lashgen.image import encode_exr, encode_png, read_exr, read_png

    d = Path(args.dir)
    rows = [json.loads(x) for x in (d / "manifest.jsonl").read_text().splitlines() if x.strip()]

    def timed(fn):
        t = time.process_time()
        b = fn()
        return f"{len(b) / 1e6:.3f} MB / {1000 * (time.process_time() - t):.0f} ms"

    for r in rows:
        img, z = read_png(d / r["image"]), read_exr(d / r["depth"])["Z"]
        print(f"sample {r['index']}:")
        print("  image PNG " + ", ".join(f"level {lv}: {timed(lambda: encode_png(img, level=lv))}" for lv in (1, 3, 6, 9)))
        for key in ("matte", "instances", "classes"):
            a = read_png(d / r[key])
            print(f"  {key} PNG " + ", ".join(f"level {lv}: {timed(lambda: encode_png(a, level=lv))}" for lv in (1, 9)))
        print("  depth EXR " + ", ".join(f"{c}{' half' if h else ''}: {timed(lambda: encode_exr({'Z': z}, compression=c, half=h))}"
                                        for c, h in (("zip", False), ("zstd", False), ("pxr24", False), ("zip", True),
                                                     ("piz", True))))
        fg = z > 0
        print(f"  depth as half: max error {np.abs(z.astype(np.float16).astype(np.float32) - z)[fg].max():.4f} mm")
        raw = (d / r["meta"]).read_bytes()
        text = gzip.decompress(raw) if raw[:2] == b"\x1f\x8b" else raw
        print(f"  meta {len(raw) / 1e6:.3f} MB on disk, JSON {len(text) / 1e6:.3f} MB, gzip 6 "
              f"{len(gzip.compress(text, 6)) / 1e6:.3f} MB")


# The render settings of before the equal-quality work (docs/performance.md, the baseline
# row of the equal-quality table); before it, synth ran one local worker.
FORMER_SETTINGS = {"image": {"sampler": "independent", "spp": 64, "light_sampling": "uniform"}}


def settings(args):
    """Former settings and worker layout against today's defaults, end to end, paired; with
    --former-code, the former side runs that checkout's code (e.g. from before kernel sharing)."""
    today = "today's defaults" + (f" with {args.config}" if args.config else "")
    former_name = "former: independent 64 spp, uniform lights, 1 worker" + (
        f", code of {args.former_code}" if args.former_code else "")
    runs = {former_name: [], today: []}
    also = "today's code with " + args.also_config if args.also_config else None
    if also:  # a third side in the same rounds, e.g. the defaults before today's
        runs[also] = []
    with tempfile.TemporaryDirectory() as tmp:
        former = Path(tmp) / "former.json"
        # with today's code, the rest of the former settings too (a former checkout has them as
        # its defaults, and does not know lash_spp)
        former.write_text(json.dumps(FORMER_SETTINGS if args.former_code else
                                     {"image": {**FORMER_SETTINGS["image"], "max_depth": 8, "rr_depth": 5,
                                                "lash_spp": 0, "eye_spp": 0}}))
        changed = Path(tmp) / "today.json"
        changed.write_text(args.config or "{}")
        third = Path(tmp) / "also.json"
        third.write_text(args.also_config or "{}")
        for rep in range(args.repeats):
            order = list(runs) if rep % 2 == 0 else list(runs)[::-1]  # alternate who goes first
            for name in order:
                side = list(runs).index(name)
                out = Path(tmp) / f"{rep}_{side}"
                cmd = [sys.executable, "-m", "lashgen.cli", "synth", "--n", str(args.k), "--out", str(out), "--quiet",
                       "--seed", str(args.seed)]
                if name.startswith("former"):
                    cmd += ["--config", str(former), "--workers", "1"]
                elif name == also:
                    cmd += ["--config", str(third)]
                elif args.config:
                    cmd += ["--config", str(changed)]
                # drjit keeps compiled kernels in $HOME/.drjit: each run gets an empty one, so
                # that every run compiles its kernels as a user's first run does
                home = Path(tmp) / f"home_{rep}_{side}"
                home.mkdir()
                env, cwd = {**os.environ, "HOME": str(home)}, None
                if name.startswith("former") and args.former_code:
                    # that checkout's package first; run from elsewhere, so that `-m` does not
                    # put this checkout's folder before it
                    env["PYTHONPATH"], cwd = os.path.abspath(args.former_code), tmp
                l0 = load()
                wall, cpu = timed_run(cmd, cpu=True, env=env, cwd=cwd)
                runs[name].append(wall)
                print(f"round {rep + 1}, {name}: {wall:.0f} s = {60.0 * args.k / wall:.2f} images/min "
                      f"({cpu / args.k:.1f} CPU-s per image) [{l0} -> {load()}]", flush=True)
    (a, wa), *others = runs.items()
    for b, wb in others:
        ratios = [x / y for x, y in zip(wa, wb)]
        print(f"{args.k} samples of seed {args.seed} at the defaults' size: median {statistics.median(wa):.0f} s vs "
              f"{statistics.median(wb):.0f} s ({b}); images/min / former's: median {statistics.median(ratios):.2f}x "
              f"(rounds {', '.join(f'{r:.2f}' for r in ratios)})")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("what", choices=["overhead", "throughput", "memory", "profile", "quality", "scaling", "sizes",
                                         "settings"])
    ap.add_argument("dir", nargs="?", help="sizes: a dataset folder")
    ap.add_argument("--k", type=int)
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--ref-spp", type=int, default=1024)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--repeats", type=int, help="scaling: rounds (1); quality: passes over each variant on the "
                    "timed samples, the first scores, the rest time (3)")
    ap.add_argument("--timed-samples", type=int, default=2, help="quality: samples whose variants are repeated")
    ap.add_argument("--label-samples", type=int, nargs="+", default=[4, 9, 16, 64],
                    help="quality: label-pass rays per lash pixel to time (matte error against the largest)")
    ap.add_argument("--save", help="quality: folder for the 8-bit images of every variant (.npy)")
    ap.add_argument("--variants", nargs="+", help="quality: SAMPLER:SPP:LIGHTS:DENOISE[:MAX_DEPTH[:RR_DEPTH]] each "
                    "(the first is the baseline), e.g. independent:64:uniform:off multijitter:25:power:off:6")
    ap.add_argument("--ref-cache", help="quality: folder of reference renders, reused by a later run (.npy)")
    ap.add_argument("--raw", action="store_true", help="quality: also print every measurement")
    ap.add_argument("--no-skin-hair", dest="skin_hair", action="store_false",
                    help="quality: scenes without the brows and vellus hair synth draws (the earlier tables)")
    ap.add_argument("--width", type=int)
    ap.add_argument("--height", type=int)
    ap.add_argument("--spp", type=int)
    ap.add_argument("--sizes", type=int, nargs="+", default=[50, 500])
    ap.add_argument("--former-code", help="settings: a checkout whose code runs the former side")
    ap.add_argument("--also-config", help="settings: a third side in the same rounds, today's code with this "
                    "JSON config")
    ap.add_argument("--config", help="settings: a JSON config applied to today's side, e.g. "
                    "'{\"image\": {\"spp\": 30}}'")
    args = ap.parse_args()
    from lashgen.synth.config import defaults

    img = defaults()["image"]
    small = {"memory": (160, 120, 4), "quality": (320, 240, 64), "scaling": (320, 240, 16)}.get(
        args.what, (img["width"], img["height"], img["spp"]))
    args.width = args.width or small[0]
    args.height = args.height or small[1]
    args.spp = args.spp or small[2]
    args.repeats = args.repeats or {"quality": 3, "settings": 2}.get(args.what, 1)
    args.k = args.k or {"throughput": 20, "quality": 8, "profile": 4, "scaling": 12, "settings": 8}.get(args.what, 6)
    {"overhead": overhead, "throughput": throughput, "memory": memory, "profile": profile, "quality": quality,
     "scaling": scaling, "sizes": sizes, "settings": settings}[args.what](args)


if __name__ == "__main__":
    os.environ.setdefault("PYTHONUNBUFFERED", "1")
    main()
