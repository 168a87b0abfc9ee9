"""Progressive Mitsuba preview of the edited lashes, in a worker process.

The server submits a job per change (parameters, seed, eye); the worker keeps only the
newest. It renders the studio rig's camera in passes of growing sample count (a quick
low-spp image first), averages them and sends a PNG after each pass; before every pass it
looks for a newer job and, if there is one, drops the current one (cancellation between
passes). Eye-region shapes and lights are built once per eye and reused by every scene;
Mitsuba's kernel cache lets later renders skip compilation.

The worker is a separate process so that rendering never holds the server's GIL, and so
that the server process itself never imports mitsuba.
"""

import multiprocessing as mp
import os
import queue
import tempfile
import threading
import time
import traceback

PASSES = (1, 3, 12, 48, 64)  # samples per pixel of each pass; the image after a pass averages all so far
CHUNK_SPP = 2  # a pass renders in chunks of at most this many spp, looking for newer jobs between them
DEFAULT_SIZE = (320, 240)
MAX_DEPTH = 6
MAX_RESTARTS_A_MINUTE = 3  # a worker that dies more often than this (a crash on every job) is not restarted
STOP = "stop"


class _Scenes:
    """Mitsuba objects of the preview, built in the worker: the eye's shapes (loaded once per
    eye and reused by every scene) and the rig's camera and lights."""

    def __init__(self, mi, rig_name, size):
        from lashgen.render.rigs import load_rig
        from lashgen.render.scene import Look

        self.mi = mi
        self.rig = load_rig(rig_name)
        self.camera = self.rig.cameras_at(*size)[0]
        self.look = Look()
        self.eyes = {}  # key -> (EyeRegion, {scene id: loaded mitsuba mesh})
        self.exposure = {}  # key -> exposure scale, fixed per eye so refinements keep their brightness
        self.workdir = tempfile.mkdtemp(prefix="lashgen-preview-")

    def add_eye(self, key, eye):
        from lashgen.render.scene import load_eye_shapes

        self.eyes = {key: (eye, load_eye_shapes(self.mi, eye, self.look))}  # one eye at a time

    def scene(self, key, lashes):
        """The one scene builder's scene with the cached eye shapes: an edit rebuilds only the
        lashes (their curve file goes to the worker's folder)."""
        from lashgen.render.scene import build_scene

        eye, shapes = self.eyes[key]
        scene, _ = build_scene(self.mi, eye, lashes, [self.camera], self.rig.lights, self.look, spp=PASSES[0],
                               max_depth=MAX_DEPTH, target=self.rig.target, workdir=self.workdir,
                               eye_shapes=shapes)
        return scene


def _encode_png(linear):
    import cv2
    import numpy as np

    from lashgen.image import to_png8

    ok, buf = cv2.imencode(".png", np.ascontiguousarray(to_png8(linear)[..., ::-1]))
    return buf.tobytes()


def _chunks(spp):
    """Split a pass of ``spp`` samples per pixel into chunks of at most CHUNK_SPP."""
    n = -(-spp // CHUNK_SPP)
    return [spp // n + (1 if i < spp % n else 0) for i in range(n)]


def _latest(jobs, job=None):
    """The newest job in the queue (or ``job`` when the queue is empty); STOP wins. A dropped
    job's eye region goes on with the newer job of the same eye (the server sends each eye once)."""
    while True:
        try:
            newer = jobs.get_nowait()
        except queue.Empty:
            return job
        if newer == STOP:
            return STOP
        if job is not None and newer["eye"] is None and job["eye"] is not None and job["eye_key"] == newer["eye_key"]:
            newer["eye"] = job["eye"]
        job = newer


def _worker(jobs, results, size, rig_name, variant):  # runs in the worker process
    try:
        import numpy as np

        from lashgen.image import auto_exposure, fill_nonfinite
        from lashgen.model import LashSetParams, sample_lashes
        from lashgen.render.backend import mitsuba

        mi = mitsuba(variant)
        scenes = _Scenes(mi, rig_name, size)
        results.put(("ready", time.time()))
    except Exception as e:  # noqa: BLE001 - reported to the server, shown on the page
        results.put(("failed", f"preview renderer could not start: {e}"))
        return
    parent = os.getppid()
    job = None
    while True:
        while job is None:
            try:
                job = jobs.get(timeout=1.0)
            except queue.Empty:
                if os.getppid() != parent:  # the server is gone
                    return
        job = _latest(jobs, job)
        if job == STOP:
            return
        current, job = job, None
        try:
            if current.get("eye") is not None:
                scenes.add_eye(current["eye_key"], current["eye"])
            eye = scenes.eyes[current["eye_key"]][0]
            lashes = sample_lashes(LashSetParams.from_dict(current["params"]), eye, current["seed"])
            scene = scenes.scene(current["eye_key"], lashes)
            built = time.time() - current["submitted"]
            acc, total, chunk = None, 0, 0
            for spp in PASSES:
                for part in _chunks(spp):
                    if total:
                        job = _latest(jobs)
                        if job is not None:  # a newer edit: drop this one
                            break
                    # a NaN sample would spoil the accumulated preview and its exposure
                    img = fill_nonfinite(mi.render(scene, spp=part, seed=chunk))[0].astype(np.float64)
                    chunk += 1
                    acc = img * part if acc is None else acc + img * part
                    total += part
                if job is not None:
                    break
                mean = acc / total
                if current["eye_key"] not in scenes.exposure:
                    scenes.exposure[current["eye_key"]] = auto_exposure(mean)
                png = _encode_png(mean * scenes.exposure[current["eye_key"]])
                results.put(("image", current["version"], total, png, time.time() - current["submitted"], built))
        except Exception as e:  # noqa: BLE001
            results.put(("error", current["version"], f"{type(e).__name__}: {e}",
                         traceback.format_exc(limit=3)))


class PreviewRenderer:
    """Server side of the preview: submit jobs, wait for images.

    size : (width, height) pixels; rig : rig name or file; variant : Mitsuba variant or None
    """

    def __init__(self, *, size=DEFAULT_SIZE, rig="studio", variant=None):
        self.size = tuple(size)
        self._args = (tuple(size), rig, variant)
        self.cond = threading.Condition()
        self.latest = None  # {"version", "spp", "png", "seconds"}
        self.error = None  # (version, message)
        self.status = "starting"
        self.restarts = 0
        self._deaths = []  # times the worker was found dead, for the restart limit
        self._closed = False
        self._last_job = None
        self._start_worker()
        self._reader = threading.Thread(target=self._read, daemon=True, name="lashgen-preview-results")
        self._reader.start()

    def _start_worker(self):
        """A fresh worker process with fresh queues (a killed worker may leave its queues broken)."""
        ctx = mp.get_context("spawn")
        self.jobs, self.results = ctx.Queue(), ctx.Queue()
        self.process = ctx.Process(target=_worker, args=(self.jobs, self.results, *self._args),
                                   daemon=True, name="lashgen-preview")
        self.process.start()
        self._sent_eye = None  # the new worker has no eye yet

    def _restart(self):
        """Replace a worker that died (killed, or out of memory) and hand it the newest job."""
        old = self.process
        old.join(timeout=1)
        for q in (self.jobs, self.results):
            q.cancel_join_thread()
            q.close()
        self.restarts += 1
        self.status = "restarting"
        self._start_worker()
        if self._last_job is not None:
            self.submit(*self._last_job)

    def _read(self):
        while not self._closed:
            results = self.results
            try:
                msg = results.get(timeout=0.5)
            except queue.Empty:
                # a worker that said it cannot start is not restarted: it would fail the same way
                if not self.process.is_alive() and not self._closed and self.status != "failed":
                    with self.cond:
                        now = time.time()
                        self._deaths = [t for t in self._deaths if now - t < 60.0] + [now]
                        if len(self._deaths) > MAX_RESTARTS_A_MINUTE:
                            self.status = "failed"
                            self.error = (-1, f"preview renderer stopped {len(self._deaths)} times in a minute")
                        else:
                            self._restart()
                            self.error = None
                        self.cond.notify_all()
                continue
            except (EOFError, OSError, ValueError):
                if self._closed:
                    return
                time.sleep(0.1)  # the queue was replaced under us by a restart
                continue
            with self.cond:
                if msg[0] == "ready":
                    self.status = "ready"
                elif msg[0] == "failed":
                    self.status, self.error = "failed", (-1, msg[1])
                elif msg[0] == "image":
                    _, version, spp, png, seconds, built = msg
                    if self.latest is None or version >= self.latest["version"]:
                        self.latest = {"version": version, "spp": spp, "png": png, "seconds": seconds,
                                       "build_seconds": built}
                elif msg[0] == "error":
                    self.error = (msg[1], msg[2])
                self.cond.notify_all()

    def submit(self, version, params, seed, eye_key, eye):
        """Ask for a preview of this state; ``params`` is a parameter-file dict. The eye
        region is sent only when its key changed."""
        with self.cond:  # not while a restart swaps the queues
            self._last_job = (version, params, seed, eye_key, eye)
            job = {"version": int(version), "params": params, "seed": int(seed), "eye_key": eye_key,
                   "eye": None if eye_key == self._sent_eye else eye, "submitted": time.time()}
            self._sent_eye = eye_key
            self.jobs.put(job)

    def wait(self, version, spp=0, *, timeout=10.0):
        """The newest image once it is of a newer version, or of ``version`` with more than
        ``spp`` samples per pixel; None on timeout. Returns (image dict or None, error)."""

        def ready():
            img = self.latest
            newer = img is not None and (img["version"] > version or (img["version"] == version and img["spp"] > spp))
            failed = self.error is not None and self.error[0] in (-1, version)
            return newer or failed or self._closed

        with self.cond:
            self.cond.wait_for(ready, timeout=timeout)
            img = self.latest
            ok = img is not None and (img["version"] > version or (img["version"] == version and img["spp"] > spp))
            err = self.error if self.error is not None and self.error[0] in (-1, version) else None
            return (img if ok else None), (None if err is None else err[1])

    def close(self):
        self._closed = True
        try:
            self.jobs.put(STOP)
        except (OSError, ValueError):
            pass
        self.process.join(timeout=3)
        if self.process.is_alive():
            self.process.terminate()
            self.process.join(timeout=2)
