"""``lashgen synth``: render n samples with isolated workers, resumably.

One driver loop (``run_synth``) and two worker pools: ``LocalPool`` (spawned processes on
this machine) and ``lashgen.synth.ray_backend.RayPool`` (Ray actors anywhere in a Ray
cluster). Workers render one sample at a time from (config, seed, index) and hand back
its encoded files (``EncodedSample``); the driver alone writes files and appends the
manifest row, so the dataset folder needs no shared file system and both pools give the
same files, manifest, resume and ``lashgen verify`` behaviour.

A worker that dies (drjit's LLVM backend has been seen to segfault in long processes; an
OOM kill; a lost node) is detected, replaced, and its sample retried; a sample whose
render raises is reported and retried up to ``retries`` times. A row is appended only
after all of its files are written, so killing the run at any moment and rerunning the
same command finishes exactly the missing samples. Memory stays flat: the driver keeps
only the set of finished indices and one sample per worker in flight, and workers are
recycled every ``recycle`` samples (Mitsuba grows over many scenes).

A pool has ``slots`` (worker numbers), ``submit(slot, index)``, ``poll(timeout)`` ->
events ``("done", slot, index, EncodedSample)`` / ``("error", slot, index, message)`` /
``("died", slot, index, why)``, ``restart(slot)``, ``pid(slot)`` and ``close()``.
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
from lashgen.fileio import make_output_folder, output_lock, read_json, write_json
from lashgen.progress import Bar
from lashgen.synth import manifest

RUN_FILE = "synth.json"  # the run's settings, so a resume cannot silently change them
BACKENDS = ("local", "ray")


def render_sample(config, seed, index, scratch):
    """The work of one sample: draw everything random about it from (config, seed, index),
    render it and encode its files (``scratch``: the worker's folder for temporary files).
    Returns its EncodedSample; the driver writes it.

    ``run_synth`` hands the function this name holds when it starts to every worker (by
    reference: it must be importable), so a test can put a faulty one in its place."""
    from lashgen.synth.sample import draw_spec, encode_sample

    return encode_sample(draw_spec(config, seed, index), config, scratch=scratch)


def error_message(e):
    msg = f"{type(e).__name__}: {e}"
    if os.environ.get("LASHGEN_DEBUG"):
        msg += "\n" + traceback.format_exc()
    return msg


# thread pools of the libraries a worker uses outside the path tracer (OpenBLAS, OpenMP, MKL):
# unset, each takes every core, and several workers on one machine then oversubscribe it
# (measured: 2 workers x 1 thread took 32.0 s for 8 samples, 18.5 s with these set to 1;
# docs/performance.md). They are read when a library loads, so they are set for the worker
# process before it starts.
LIBRARY_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def worker_environment(threads, environ=None):
    """The environment a worker process starts with: ``environ`` (default os.environ) with
    every library thread pool (LIBRARY_THREAD_VARS) the size of the worker's render threads,
    unless the user set one."""
    env = dict(os.environ if environ is None else environ)
    for name in LIBRARY_THREAD_VARS:
        env.setdefault(name, str(threads))
    return env


WORKER_MEMORY_GIB = 1.5  # what one local worker may take at the defaults (peak 1.0 GiB measured)


def available_memory_gib(meminfo="/proc/meminfo"):
    """MemAvailable in GiB, or None where /proc/meminfo is not readable."""
    try:
        for line in Path(meminfo).read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) / 2**20
    except (OSError, ValueError, IndexError):
        pass
    return None


def default_local_workers(cores=None, memory_gib=None):
    """Local workers when --workers is not given: one per core, each with one render thread
    (two 1-thread workers rendered 1.40x the images of one 2-thread worker: the part of a
    sample outside path tracing is serial, and the other worker's render fills it), as many
    as the available memory holds at WORKER_MEMORY_GIB each, at least one."""
    cores = int(cores or os.cpu_count() or 1)
    memory_gib = available_memory_gib() if memory_gib is None else memory_gib
    fit = cores if memory_gib is None else int(memory_gib // WORKER_MEMORY_GIB)
    return max(1, min(cores, fit))


class _environment:
    """Context manager: os.environ holds ``env`` inside (a spawned process starts with the
    parent's os.environ at ``start()``); the variables it changed are restored after."""

    def __init__(self, env):
        self.env = env

    def __enter__(self):
        self.saved = {k: os.environ.get(k) for k, v in self.env.items() if os.environ.get(k) != v}
        os.environ.update({k: self.env[k] for k in self.saved})

    def __exit__(self, *exc):
        for k, v in self.saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def use_render_threads(threads):
    """In a worker process (local or a Ray actor): Mitsuba's render threads (read by
    render.backend when it loads) and OpenCV's own pool (textures, label dilation), which
    reads no environment variable."""
    import cv2

    os.environ["LASHGEN_THREADS"] = str(threads)
    cv2.setNumThreads(int(threads))


def _worker(config, seed, scratch, tasks, results, threads, work):
    use_render_threads(threads)
    parent = os.getppid()
    while True:
        try:
            index = tasks.get(timeout=1.0)
        except queue.Empty:
            if os.getppid() != parent:  # the driver was killed: do not linger as an orphan
                # a result put before the driver died cannot reach a reader: its feeder thread
                # stays blocked on the full pipe and a normal exit would wait for it forever
                results.cancel_join_thread()
                os._exit(0)
            continue
        if index is None:
            return
        try:
            results.put(("done", index, work(config, seed, index, scratch)))
        except BaseException as e:  # report and let the driver decide
            results.put(("error", index, error_message(e)))


class LocalPool:
    """``workers`` spawned processes on this machine, each with ``threads`` render threads
    and its scratch folder in out_dir/.work/."""

    def __init__(self, config, seed, out_dir, *, workers, threads, work):
        self.config, self.seed, self.threads, self.work_fn = config, seed, threads, work
        self.work = Path(out_dir) / ".work"
        self.ctx = mp.get_context("spawn")
        self.results = self.ctx.Queue()
        self.procs = {}  # slot -> [process, task queue, index in flight or None]
        self.slots = list(range(workers))
        for slot in self.slots:
            self.restart(slot)

    def restart(self, slot):
        old = self.procs.get(slot)
        if old is not None and old[0].is_alive():
            old[1].put(None)
            old[0].join(timeout=30)
            if old[0].is_alive():
                old[0].kill()
        tq = self.ctx.Queue()
        scratch = self.work / f"w{slot}-{time.monotonic_ns()}"
        p = self.ctx.Process(target=_worker, args=(self.config, self.seed, str(scratch), tq, self.results,
                                                   self.threads, self.work_fn), daemon=True)
        with _environment(worker_environment(self.threads)):
            p.start()
        self.procs[slot] = [p, tq, None]

    def submit(self, slot, index):
        self.procs[slot][2] = index
        self.procs[slot][1].put(index)

    def pid(self, slot):
        return self.procs[slot][0].pid

    def poll(self, timeout):
        events = []
        try:
            kind, index, payload = self.results.get(timeout=timeout)
        except queue.Empty:
            kind = None
        if kind is not None:
            slot = next((s for s, v in self.procs.items() if v[2] == index), None)
            if slot is not None:
                self.procs[slot][2] = None
                events.append((kind, slot, index, payload))
        for slot, (p, _, index) in self.procs.items():
            if index is not None and not p.is_alive():
                self.procs[slot][2] = None
                events.append(("died", slot, index, f"exit code {p.exitcode}"))
        return events

    def close(self):
        for p, tq, _ in self.procs.values():
            try:
                tq.put(None)
            except Exception:
                pass
        for p, _, _ in self.procs.values():
            p.join(timeout=10)
            if p.is_alive():
                p.kill()
        shutil.rmtree(self.work, ignore_errors=True)


def _check_run_file(out_dir, settings):
    """Write the run file of a new dataset, or check a resumed one's against ``settings`` (a
    larger n alone grows it: ``_grow_run``).
    A dataset whose run file is missing (but which has samples), unreadable or not a run
    file is refused and never rewritten: its settings are unknown, so new samples could
    mix two settings in one dataset."""
    path = Path(out_dir) / RUN_FILE
    if path.exists() or path.is_symlink():
        old = read_json(path, what="run file")
        if not isinstance(old, dict) or "config" not in old:
            raise LashgenError(f"{path}: not a synth run file (an object with version, n, seed and config); "
                               f"refusing to touch this dataset, use another --out")
        old = _with_later_keys(old)
        if old != settings:
            diff = _differing(old, settings)
            if diff == ["n"] and isinstance(old["n"], int):
                return _grow_run(path, old["n"], settings)
            if diff == ["config"]:  # name the config keys that differ, e.g. image.spp
                diff = _differing(old["config"], settings["config"], nested=True) or diff
            raise LashgenError(f"{out_dir}: holds a dataset made with other settings ({', '.join(diff)} differ); "
                               f"use another --out or the same options")
        return
    if (Path(out_dir) / manifest.MANIFEST).exists():
        raise LashgenError(f"{path}: missing, but {out_dir} holds samples; its settings are unknown, so it "
                           f"cannot be resumed (use another --out)")
    write_json(path, settings)


def _grow_run(path, old_n, settings):
    """A larger --n grows a dataset (sample i depends only on the seed and i, so the samples
    already written stay as they are); a smaller one is refused, since the run file and
    `verify` would no longer agree on what the dataset holds."""
    if settings["n"] < old_n:
        raise LashgenError(f"{path.parent}: holds a dataset of n {old_n}; --n can grow it but not shrink it "
                           f"(use --n {old_n} or more, or another --out)")
    write_json(path, settings)


def _differing(a, b, *, nested=False):
    """Sorted keys whose values differ between two dicts; ``nested``: of sections of keys
    ("image.spp"), where a section is a dict on both sides."""
    keys = sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))
    if not nested:
        return keys
    return [f"{sec}.{k}" for sec in keys if isinstance(a.get(sec), dict) and isinstance(b.get(sec), dict)
            for k in _differing(a[sec], b[sec])]


def later_keys():
    """section -> {key: value}: the settings added since a run file could have been written,
    with the values that render as the code before them did (no extra samples, no stray hair,
    no cosmetics or clumps, no make-up, no photo steps; the ranges at their defaults, drawn from only when
    on). Such a dataset resumes with `--spp 30 --lash-spp 0 --eye-spp 0 --no-photo` and a
    config of those values (its spp is in its run file)."""
    from lashgen.synth.config import defaults

    d = defaults()
    hair = {k: v for k, v in d["hair"].items() if k.startswith(("stray_", "fringe_"))}
    photo = {k: (0.0 if k.startswith("p_") else v) for k, v in d["photo"].items()}
    lashes = {**d["lashes"], "clumping": [0.0, 0.0], "mascara": 0.0, "extensions": 0.0, "light": 0.0}
    makeup = {**d["makeup"], "eyeliner": 0.0, "eyeshadow": 0.0, "freckles": 0.0}
    return {"image": {"lash_spp": 0, "lash_threshold": 0.05, "eye_spp": 0}, "hair": {**hair, "stray": 0.0, "fringe": 0.0, "glasses": 0.0},
            "photo": photo, "lashes": lashes, "makeup": makeup}


def _with_later_keys(old):
    config = old.get("config")
    if not isinstance(config, dict) or not isinstance(config.get("image"), dict):
        return old
    filled = dict(config)
    for section, later in later_keys().items():
        have = config.get(section, {})
        if isinstance(have, dict):
            filled[section] = {**later, **have}
    return {**old, "config": filled}


def clean_temporaries(out_dir):
    """Remove partial files left by a killed run (temporary '.part' names, work dirs)."""
    removed = 0
    for p in Path(out_dir).rglob(".*.part"):
        p.unlink(missing_ok=True)
        removed += 1
    shutil.rmtree(Path(out_dir) / ".work", ignore_errors=True)
    return removed


def run_synth(config, *, n, out_dir, seed=0, workers=None, retries=3, recycle=50, quiet=False, log=None,
              backend="local", address=None, cpus_per_worker=None, gpus_per_worker=0.0, on_event=None):
    """Render samples 0..n-1 into out_dir (skipping those already in the manifest).
    Returns (finished, failed): counts after this run.

    backend : "local" (``workers`` processes sharing this machine's cores, default
        ``default_local_workers()``: one per core as memory allows) or
        "ray" (``workers`` actors, default: as many as the cluster's CPUs / GPUs allow, each
        reserving ``cpus_per_worker`` CPUs, default 1, and ``gpus_per_worker`` GPUs) on the
        Ray cluster at ``address`` (None: RAY_ADDRESS or a new local one; "auto": the one
        started on this machine by ``ray start``).
    on_event : None or a function (event, index, worker pid) called when a sample is
        "assigned" to a worker and when it is "written"; an exception raised there stops the
        run as Ctrl-C would (tests use it to kill workers and drivers at chosen moments).
    """
    if backend not in BACKENDS:
        raise LashgenError(f"backend: {backend!r} is not one of {', '.join(BACKENDS)}")
    out_dir = make_output_folder(out_dir, what="dataset folder")
    with output_lock(out_dir):  # one writer per dataset: a second run is refused before it writes
        return _render_missing(config, n=n, out_dir=out_dir, seed=seed, workers=workers, retries=retries,
                               recycle=recycle, quiet=quiet, log=log, backend=backend, address=address,
                               cpus_per_worker=cpus_per_worker, gpus_per_worker=gpus_per_worker, on_event=on_event)


def _render_missing(config, *, n, out_dir, seed, workers, retries, recycle, quiet, log, backend, address,
                    cpus_per_worker, gpus_per_worker, on_event):
    """run_synth's work, under the dataset's lock."""
    log = log or (lambda msg: print(msg, file=sys.stderr))
    _check_run_file(out_dir, {"version": 2, "n": int(n), "seed": int(seed), "config": config})
    cut = manifest.repair(out_dir)
    if cut:
        log(f"manifest: removed a partial last line ({cut} bytes) left by an interrupted run")
    clean_temporaries(out_dir)
    rows, problems = manifest.read_rows(out_dir)
    done = {int(r["index"]) for r in rows}
    todo = [i for i in range(n) if i not in done]
    progress = Bar("synth", n, unit="img", done=len(done & set(range(n))), quiet=quiet)
    if not todo:
        progress.close()
        return len(done & set(range(n))), 0
    if backend == "local":
        workers = max(1, min(int(workers or default_local_workers()), len(todo)))
        pool = LocalPool(config, seed, out_dir, workers=workers, threads=max(1, (os.cpu_count() or 1) // workers),
                         work=render_sample)
    else:
        from lashgen.synth.ray_backend import RayPool

        pool = RayPool(config, seed, workers=workers, most=len(todo), address=address, work=render_sample,
                       cpus_per_worker=cpus_per_worker, gpus_per_worker=gpus_per_worker, log=log)
    pending = list(reversed(todo))
    attempts, failed = {}, {}
    busy = {}  # slot -> index in flight
    served = {slot: 0 for slot in pool.slots}  # samples since the worker started

    def assign(slot):
        if pending:
            idx = pending.pop()
            attempts[idx] = attempts.get(idx, 0) + 1
            busy[slot] = idx
            pool.submit(slot, idx)
            if on_event is not None:
                on_event("assigned", idx, pool.pid(slot))

    def retry(idx, why):
        if attempts[idx] <= retries:
            pending.append(idx)
        else:
            failed[idx] = why
        return attempts[idx] <= retries

    try:
        for slot in pool.slots:
            assign(slot)
        while busy:
            for kind, slot, idx, payload in pool.poll(0.5):
                busy.pop(slot, None)
                if kind == "done":
                    _write(out_dir, payload)
                    done.add(idx)
                    failed.pop(idx, None)
                    if on_event is not None:
                        on_event("written", idx, None)
                elif kind == "error":
                    log(f"\nsample {idx}: failed ({payload})" + ("; retrying" if retry(idx, payload) else ""))
                else:
                    again = retry(idx, f"worker died ({payload})")
                    log(f"\nworker for sample {idx} died ({payload}); "
                        + ("retrying in a new worker" if again else "giving up on it"))
                    served[slot] = 0
                    pool.restart(slot)
                if kind != "died":
                    served[slot] += 1
                    if served[slot] >= recycle and pending:  # bound any slow growth in a worker
                        served[slot] = 0
                        pool.restart(slot)
                assign(slot)
                progress.update(len(done & set(range(n))))
    finally:
        pool.close()
        progress.close()
    return len(done & set(range(n))), len(failed)


def _write(out_dir, sample):
    """Write a finished sample's files, then its manifest row (the commit point)."""
    from lashgen.synth.sample import write_sample

    try:
        row = write_sample(out_dir, sample)
        manifest.append_row(out_dir, row)
    except OSError as e:
        raise LashgenError(f"{out_dir}: cannot write sample {sample.index} ({e.strerror or e}); "
                           f"finished samples are kept, rerun to resume") from None
