"""``lashgen synth --backend ray``: the synth workers as Ray actors (optional extra ``[ray]``).

Each actor is one long-lived worker process that keeps its compiled Mitsuba kernels
between samples and renders one sample per call, returning its encoded files; the
driver (``lashgen.synth.runner.run_synth``, the same loop as the local backend) writes
them. Every node needs lashgen installed (the same version); the dataset folder exists
only on the driver's machine.

Fault handling is the driver's, not Ray's: actors are created with ``max_restarts=0``
and ``max_task_retries=0`` (Ray's at-most-once defaults, stated explicitly), so an actor
that dies (a segfault, an OOM kill, a lost node) fails its one call with an actor error;
the driver then starts a fresh actor in that slot and queues the sample again (up to
``retries`` times), exactly as for a dead local worker. Letting Ray restart actors or
retry calls would instead re-run calls whose results the driver may already have, and
hide deaths from the retry count.
"""

import os
from pathlib import Path
import shutil
import tempfile

from lashgen.errors import LashgenError

MAX_RESTARTS = 0      # a dead actor stays dead; the driver starts a new one in its slot
MAX_TASK_RETRIES = 0  # a call on a dead actor fails at once; the driver resubmits the sample
FORWARDED_ENV = ("LASHGEN_VARIANT", "LASHGEN_DEBUG", "DRJIT_LIBLLVM_PATH")


def import_ray():
    try:
        import ray
    except ImportError:
        raise LashgenError("--backend ray: Ray is not installed; run: pip install 'lashgen[ray]'") from None
    return ray


class SynthActor:
    """One worker: renders samples of one run; stateful only through Mitsuba's kernel cache."""

    def __init__(self, config, seed, threads, env, work):
        from lashgen.synth.runner import use_render_threads

        os.environ.update(env)
        use_render_threads(threads)  # Ray itself starts actors with OMP_NUM_THREADS = their CPUs
        self.config, self.seed, self.work = config, seed, work
        root = Path(tempfile.gettempdir())
        for old in root.glob("lashgen-actor-*"):  # scratch of killed actors (ray.kill skips __del__)
            if not _alive(old.name.rsplit("-", 1)[-1]):
                shutil.rmtree(old, ignore_errors=True)
        self.scratch = root / f"lashgen-actor-{os.getpid()}"
        self.scratch.mkdir(exist_ok=True)

    def pid(self):
        return os.getpid()

    def render(self, index):
        return self.work(self.config, self.seed, index, self.scratch)


def _alive(pid):
    try:
        os.kill(int(pid), 0)
    except (ValueError, ProcessLookupError):
        return False
    except PermissionError:
        return True
    return True


def connect_ray(address, log):
    """Connect to (or start) Ray; returns True when this call started the connection."""
    ray = import_ray()
    if ray.is_initialized():
        return False
    if address is None and not os.environ.get("RAY_ADDRESS"):
        address = "local"  # a private Ray for this run (None would join any `ray start` cluster here)
    try:
        ray.init(address=address, log_to_driver=False, configure_logging=True, logging_level="warning")
    except ConnectionError as e:
        raise LashgenError(f"--address {address}: cannot connect to a Ray cluster ({e})") from None
    return True


class RayPool:
    """``workers`` Ray actors (default: as many as the cluster's free CPUs, or GPUs, allow)."""

    def __init__(self, config, seed, *, work, workers=None, most=None, address=None, cpus_per_worker=None,
                 gpus_per_worker=0.0, log=print):
        cpus = 1.0 if cpus_per_worker is None else float(cpus_per_worker)
        gpus = float(gpus_per_worker or 0.0)
        if cpus <= 0:
            raise LashgenError(f"--cpus-per-worker: {cpus:g} must be > 0")
        if gpus < 0:
            raise LashgenError(f"--gpus-per-worker: {gpus:g} must be >= 0")
        ray = import_ray()
        self.ray = ray
        self.owns = connect_ray(address, log)
        if workers is None:
            res = ray.cluster_resources()
            fits = [int(res.get("CPU", 0) // cpus)] + ([int(res.get("GPU", 0) // gpus)] if gpus > 0 else [])
            workers = min(fits)
            if workers < 1:
                raise LashgenError(f"--backend ray: the cluster has {res.get('CPU', 0):g} CPUs and "
                                   f"{res.get('GPU', 0):g} GPUs, too few for one worker of {cpus:g} CPUs, "
                                   f"{gpus:g} GPUs")
        workers = max(1, min(int(workers), int(most or workers)))
        env = {k: os.environ[k] for k in FORWARDED_ENV if k in os.environ}
        self.cls = ray.remote(SynthActor).options(num_cpus=cpus, num_gpus=gpus, max_restarts=MAX_RESTARTS,
                                                   max_task_retries=MAX_TASK_RETRIES)
        self.args = (config, seed, max(1, int(round(cpus))), env, work)
        self.actors, self.pids, self.calls = {}, {}, {}  # slot -> actor, pid ref, (ref, index)
        self.slots = list(range(workers))
        for slot in self.slots:
            self.restart(slot)

    def restart(self, slot):
        old = self.actors.pop(slot, None)
        if old is not None:
            self.ray.kill(old, no_restart=True)
        self.calls.pop(slot, None)
        self.actors[slot] = self.cls.remote(*self.args)
        self.pids[slot] = self.actors[slot].pid.remote()

    def submit(self, slot, index):
        self.calls[slot] = (self.actors[slot].render.remote(index), index)

    def pid(self, slot):
        try:
            return self.ray.get(self.pids[slot])
        except self.ray.exceptions.RayError:
            return None

    def poll(self, timeout):
        refs = {ref: slot for slot, (ref, _) in self.calls.items()}
        if not refs:
            return []
        ready, _ = self.ray.wait(list(refs), num_returns=1, timeout=timeout)
        events = []
        for ref in ready:
            slot = refs[ref]
            _, index = self.calls.pop(slot)
            try:
                events.append(("done", slot, index, self.ray.get(ref)))
            except self.ray.exceptions.RayTaskError as e:  # the render raised: the actor lives on
                cause = e.cause if getattr(e, "cause", None) is not None else e
                from lashgen.synth.runner import error_message

                events.append(("error", slot, index, error_message(cause)))
            except self.ray.exceptions.RayError as e:  # actor died: crash, OOM kill, node lost
                events.append(("died", slot, index, f"{type(e).__name__}: {str(e).splitlines()[0][:200]}"))
        return events

    def close(self):
        for actor in self.actors.values():
            try:
                self.ray.kill(actor, no_restart=True)
            except Exception:
                pass
        self.actors.clear()
        if self.owns:
            self.ray.shutdown()
