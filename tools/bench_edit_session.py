"""A long editor session against a real ``lashgen edit`` process: edits and previews in a
row, memory of the server and of its preview worker sampled along the way, the worker killed
mid-render once, and the processes left after the editor stops.

    python tools/bench_edit_session.py --edits 1000 --previews 200 --json docs/results/edit_session.json

Memory is "flat" when, after the warm-up (the first tenth of the edits), the largest sample
of each process is within 10 % of the first one.
"""

import argparse
import json
import os
from pathlib import Path
import signal
import time

import numpy as np

from lashgen.edit.client import preview_workers, process_tree, rss_mib, spawn_editor

ANY_SPP = 10**6  # preview(v - 1, ANY_SPP): the first image of version v or later


def random_edit(rng, schema):
    """A valid edit of a random profile point: a lid, a parameter (or density), mean or std."""
    lid = str(rng.choice(schema["lids"]))
    prof = schema["profiles"][lid]
    name = str(rng.choice(sorted(prof)))
    kind = "mean" if name == "density" else str(rng.choice(["mean", "std"]))
    lo, hi = prof[name]["range"] if name == "density" else prof[name][kind]["range"]
    j = int(rng.integers(len(lo)))
    return {"lid": lid, "name": name, "kind": kind, "index": j, "value": float(rng.uniform(lo[j], hi[j]))}


def run(edits, previews, size, seed, kill_at):
    process, client = spawn_editor(["--preview-size", size])
    rng = np.random.default_rng(seed)
    every = max(1, edits // max(previews, 1))
    samples, preview_s, refused, restart = [], [], 0, None
    try:
        schema = client.get("/api/state")["schema"]
        t0 = time.monotonic()
        for i in range(edits):
            status, _, _ = client.request("/api/edit", random_edit(rng, schema))
            refused += status != 200  # a point that another profile's limits refuse (std above mean...)
            version = client.get("/api/state")["state"]["version"]
            if i == kill_at:
                (worker,) = preview_workers(process.pid)
                os.kill(worker, signal.SIGKILL)
                k0 = time.monotonic()
                # the killed worker's image of this version may be out already: wait for the new
                # worker, then time the preview of a new edit, which only it can render
                while preview_workers(process.pid) in ([], [worker]) and time.monotonic() - k0 < 120:
                    time.sleep(0.05)
                k1 = time.monotonic()
                client.request("/api/edit", random_edit(rng, schema))
                version = client.get("/api/state")["state"]["version"]
                img = client.preview(version - 1, ANY_SPP, timeout=300)
                restart = {"edit": i, "seconds_to_new_worker": round(k1 - k0, 2),
                           "seconds_to_next_preview": round(time.monotonic() - k0, 2),
                           "preview_version": None if img is None else img["version"], "version": version,
                           "new_worker": preview_workers(process.pid) not in ([], [worker])}
            elif i % every == 0 and len(preview_s) < previews:
                p0 = time.monotonic()
                img = client.preview(version - 1, ANY_SPP, timeout=300)
                if img is None:
                    raise SystemExit(f"no preview of version {version} in 300 s")
                preview_s.append(time.monotonic() - p0)
            if i % max(1, edits // 50) == 0 or i == edits - 1:
                workers = preview_workers(process.pid)
                samples.append({"edit": i, "server_mib": round(rss_mib(process.pid), 1),
                                "worker_mib": round(sum(rss_mib(w) for w in workers), 1),
                                "processes": len(process_tree(process.pid))})
        seconds = time.monotonic() - t0
        family = process_tree(process.pid)
    finally:
        process.send_signal(signal.SIGTERM)
        process.wait(timeout=60)
    time.sleep(3)
    left = [p for p in family if os.path.exists(f"/proc/{p}")]
    return samples, preview_s, refused, restart, seconds, left


def flat(samples, key, warm, skip=()):
    """(first after warm-up, largest after it, ratio) of one memory series."""
    after = [s[key] for s in samples if s["edit"] >= warm and s["edit"] not in skip]
    return after[0], max(after), max(after) / after[0]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--edits", type=int, default=1000)
    ap.add_argument("--previews", type=int, default=200)
    ap.add_argument("--size", default="320x240", help="preview size (the editor's default)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    kill_at = args.edits // 2
    samples, preview_s, refused, restart, seconds, left = run(args.edits, args.previews, args.size, args.seed,
                                                              kill_at)
    warm = args.edits // 10
    s0, s_max, s_ratio = flat(samples, "server_mib", warm)
    # the worker restarts at kill_at: its memory is compared within each life
    w_before = flat([s for s in samples if s["edit"] < kill_at], "worker_mib", warm)
    w_after = flat([s for s in samples if s["edit"] > kill_at + warm], "worker_mib", 0)
    out = {"edits": args.edits, "previews": len(preview_s), "preview_size": args.size, "refused_edits": refused,
           "seconds": round(seconds, 1), "preview_seconds_median": round(float(np.median(preview_s)), 3),
           "server_mib_after_warmup": [s0, s_max], "server_ratio": round(s_ratio, 3),
           "worker_mib_after_warmup": [w_before[0], w_before[1]], "worker_ratio": round(w_before[2], 3),
           "restarted_worker_mib": [w_after[0], w_after[1]], "restarted_worker_ratio": round(w_after[2], 3),
           "kill": restart, "processes_left_after_stop": len(left),
           "flat_within_10_percent": bool(s_ratio <= 1.10 and w_before[2] <= 1.10 and w_after[2] <= 1.10),
           "samples": samples}
    text = json.dumps(out, indent=1)
    print(json.dumps({k: v for k, v in out.items() if k != "samples"}, indent=1))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(text + "\n")


if __name__ == "__main__":
    main()
