"""``lashgen synth``: render n samples with isolated worker processes, resumably.

The coordinator owns the manifest; workers (spawned processes, each with its own
Mitsuba) render one sample at a time from (config, seed, index) and send back its row.
A worker that dies (drjit's LLVM backend has been seen to segfault in long processes) is
detected, replaced, and its sample retried; a sample whose render raises is reported and
retried up to ``retries`` times. Killing the run at any moment and rerunning the same
command finishes exactly the missing samples. Memory stays flat: the coordinator keeps
only the set of finished indices, and workers are recycled every ``recycle`` samples.
"""

import multiprocessing as mp
import os
import queue
import shutil
import sys
import time
import traceback
from pathlib import Path

from lashgen.errors import LashgenError
from lashgen.fileio import read_json, write_json
from lashgen.synth import manifest

RUN_FILE = "synth.json"  # the run's settings, so a resume cannot silently change them


def render_sample(config, seed, index, out_dir):
    """The work of one sample: draw everything random about it from (config, seed, index),
    render it and write its files. Returns its manifest row.

    ``run_synth`` hands the function this name holds when it starts to every worker (by
    reference: it must be importable), so a test can put a faulty one in its place."""
    from lashgen.synth.sample import draw_spec, render_spec

    return render_spec(draw_spec(config, seed, index), config, out_dir)


def _worker(config, seed, out_dir, tasks, results, threads, work):
    os.environ["LASHGEN_THREADS"] = str(threads)
    while True:
        try:
            index = tasks.get(timeout=1.0)
        except queue.Empty:
            continue
        if index is None:
            return
        try:
            row = work(config, seed, index, out_dir)
            results.put(("done", index, row))
        except BaseException as e:  # report and let the coordinator decide
            msg = f"{type(e).__name__}: {e}"
            if os.environ.get("LASHGEN_DEBUG"):
                msg += "\n" + traceback.format_exc()
            results.put(("error", index, msg))


class Progress:
    """One-line progress bar on stderr with rate and ETA."""

    def __init__(self, total, done, *, stream=sys.stderr, quiet=False):
        self.total, self.done0, self.done = total, done, done
        self.t0 = time.time()
        self.stream, self.quiet = stream, quiet
        self.last = 0.0

    def update(self, done, *, force=False, note=""):
        self.done = done
        now = time.time()
        if self.quiet or (not force and now - self.last < 0.5):
            return
        self.last = now
        new = self.done - self.done0
        rate = new / max(now - self.t0, 1e-9) * 60.0
        left = self.total - self.done
        eta = left / (rate / 60.0) if rate > 0 else float("inf")
        width = 30
        fill = int(width * self.done / max(self.total, 1))
        eta_s = "--" if eta == float("inf") else time.strftime("%H:%M:%S", time.gmtime(eta))
        line = (f"\r[{'#' * fill}{'.' * (width - fill)}] {self.done}/{self.total} samples  "
                f"{rate:5.1f} img/min  ETA {eta_s} {note}")
        self.stream.write(line[:160].ljust(100))
        self.stream.flush()

    def close(self):
        if not self.quiet:
            self.update(self.done, force=True)
            self.stream.write("\n")
            self.stream.flush()


def _check_run_file(out_dir, settings):
    """Write the run file of a new dataset, or check a resumed one's against ``settings``.
    A dataset whose run file is missing (but which has samples), unreadable or not a run
    file is refused and never rewritten: its settings are unknown, so new samples could
    mix two settings in one dataset."""
    path = Path(out_dir) / RUN_FILE
    if path.exists() or path.is_symlink():
        old = read_json(path, what="run file")
        if not isinstance(old, dict) or "config" not in old:
            raise LashgenError(f"{path}: not a synth run file (an object with version, n, seed and config); "
                               f"refusing to touch this dataset, use another --out")
        if old != settings:
            diff = sorted(k for k in set(old) | set(settings) if old.get(k) != settings.get(k))
            raise LashgenError(f"{out_dir}: holds a dataset made with other settings ({', '.join(diff)} differ); "
                               f"use another --out or the same options")
        return
    if (Path(out_dir) / manifest.MANIFEST).exists():
        raise LashgenError(f"{path}: missing, but {out_dir} holds samples; its settings are unknown, so it "
                           f"cannot be resumed (use another --out)")
    write_json(path, settings)


def clean_temporaries(out_dir):
    """Remove partial files left by a killed run (temporary '.part' names, work dirs)."""
    removed = 0
    for p in Path(out_dir).rglob(".*.part"):
        p.unlink(missing_ok=True)
        removed += 1
    shutil.rmtree(Path(out_dir) / ".work", ignore_errors=True)
    return removed


def run_synth(config, *, n, out_dir, seed=0, workers=1, retries=3, recycle=50, quiet=False, log=None):
    """Render samples 0..n-1 into out_dir (skipping those already in the manifest).
    Returns (finished, failed): counts after this run."""
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise LashgenError(f"{out_dir}: is a file, not a dataset folder")
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise LashgenError(f"{out_dir}: cannot create the dataset folder ({e.strerror})") from None
    log = log or (lambda msg: print(msg, file=sys.stderr))
    _check_run_file(out_dir, {"version": 1, "n": int(n), "seed": int(seed), "config": config})
    cut = manifest.repair(out_dir)
    if cut:
        log(f"manifest: removed a partial last line ({cut} bytes) left by an interrupted run")
    clean_temporaries(out_dir)
    rows, problems = manifest.read_rows(out_dir)
    done = {int(r["index"]) for r in rows}
    todo = [i for i in range(n) if i not in done]
    progress = Progress(n, len(done & set(range(n))), quiet=quiet)
    if not todo:
        progress.close()
        return len(done & set(range(n))), 0
    workers = max(1, min(int(workers), len(todo)))
    threads = max(1, (os.cpu_count() or 1) // workers)
    ctx = mp.get_context("spawn")
    results = ctx.Queue()
    pending = list(reversed(todo))
    attempts = {}
    failed = {}
    procs = {}  # slot -> (process, task queue, current index or None, samples done)
    work = render_sample

    def start(slot):
        tq = ctx.Queue()
        p = ctx.Process(target=_worker, args=(config, seed, str(out_dir), tq, results, threads, work), daemon=True)
        p.start()
        procs[slot] = [p, tq, None, 0]

    def assign(slot):
        if pending:
            idx = pending.pop()
            attempts[idx] = attempts.get(idx, 0) + 1
            procs[slot][2] = idx
            procs[slot][1].put(idx)
        else:
            procs[slot][2] = None

    for slot in range(workers):
        start(slot)
        assign(slot)
    try:
        while any(v[2] is not None for v in procs.values()):
            try:
                kind, idx, payload = results.get(timeout=0.5)
            except queue.Empty:
                kind = None
            if kind is not None:
                slot = next((s for s, v in procs.items() if v[2] == idx), None)
                if kind == "done":
                    try:
                        manifest.append_row(out_dir, payload)
                    except OSError as e:
                        raise LashgenError(f"{out_dir / manifest.MANIFEST}: cannot append ({e.strerror or e}); "
                                           f"finished samples are kept, rerun to resume") from None
                    done.add(idx)
                    failed.pop(idx, None)
                else:
                    log(f"\nsample {idx}: failed ({payload})" + ("; retrying" if attempts[idx] <= retries else ""))
                    if attempts[idx] <= retries:
                        pending.append(idx)
                    else:
                        failed[idx] = payload
                if slot is not None:
                    procs[slot][3] += 1
                    if procs[slot][3] >= recycle and pending:  # bound any slow growth in a worker
                        procs[slot][1].put(None)
                        procs[slot][0].join(timeout=30)
                        start(slot)
                    assign(slot)
                progress.update(len(done & set(range(n))))
            # detect dead workers: requeue what they were doing
            for slot, (p, tq, idx, _) in list(procs.items()):
                if idx is not None and not p.is_alive():
                    code = p.exitcode
                    log(f"\nworker for sample {idx} died (exit code {code}); "
                        + ("retrying in a new worker" if attempts[idx] <= retries else "giving up on it"))
                    if attempts[idx] <= retries:
                        pending.append(idx)
                    else:
                        failed[idx] = f"worker died (exit code {code})"
                    start(slot)
                    assign(slot)
    finally:
        for p, tq, _, _ in procs.values():
            try:
                tq.put(None)
            except Exception:
                pass
        for p, _, _, _ in procs.values():
            p.join(timeout=10)
            if p.is_alive():
                p.kill()
        progress.close()
        shutil.rmtree(out_dir / ".work", ignore_errors=True)
    return len(done & set(range(n))), len(failed)
