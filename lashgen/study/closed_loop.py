"""``lashgen study closed-loop``: people drawn from a prior, each captured, reconstructed,
appearance-fitted and model-fitted, then a prior calibrated from the fits and held against the
one that drew them.

Study folder:
  study.json                 the settings (a rerun with other settings is refused; a larger --n
                             extends the study, person i is the same person whatever n)
  generating_prior.json      the prior the people are drawn from
  people/pNNN/true_params.json   the person's true lash-set parameters
  people/pNNN/capture/       ``lashgen capture`` of the person (truth.json: every true lash)
  people/pNNN/strands.json   ``lashgen reconstruct`` (+ strands.report.json, scored on the truth)
  people/pNNN/appearance.json    ``lashgen fit-appearance`` (+ appearance.report.json)
  people/pNNN/params.json    ``lashgen fit-model`` (+ params.report.json)
  people/pNNN/done/STAGE.json    written last by each stage: its seconds and CPU seconds, or
                             the one-line error that stopped the person there
  recovered_prior.json, truth_prior.json   ``calibrate`` over the fits / over the true params
  report.json, report.md, profiles.png     lashgen.study.compare and lashgen.study.figure

Resume: a stage counts as done only once its ``done`` file is written, and a stage that was
cut short is started again from nothing (its partial outputs removed), so a run killed
anywhere and run again continues where it stopped and gives the same files.
"""

from dataclasses import asdict, dataclass, fields
import os
from pathlib import Path
import resource
import shutil
import time

from lashgen.errors import LashgenError
from lashgen.fileio import atomic_write_text, make_output_folder, output_lock, pretty_json, read_json, write_json
from lashgen.model.params import LASH_MODELS
from lashgen.progress import Bar
from lashgen.seeds import render_seed, stream
from lashgen.settings import SETTINGS_VERSION, check, from_dict, setting

STAGES = ("capture", "reconstruct", "appearance", "model")
# what each stage writes in the person's folder (removed before a cut-short stage runs again)
STAGE_OUTPUTS = {
    "capture": ("true_params.json", "capture"),
    "reconstruct": ("strands.json", "strands.report.json"),
    "appearance": ("appearance.json", "appearance.report.json"),
    "model": ("params.json", "params.report.json"),
}
BACKENDS = ("local", "ray")
# the capture12 cameras of a study with fewer views: the pairs that see the lid margin from
# either side of the eye, as a small studio or a phone rig would place them
VIEW_SETS = {2: ("cam05", "cam06"), 4: ("cam01", "cam02", "cam09", "cam10")}


@dataclass(frozen=True)
class StudySettings:
    """What every person of a study goes through. The defaults are the capture12 rig at its
    native size and the commands' own defaults, so a study measures what a user gets."""

    seed: int = setting(0, 0, 2**32 - 1, help="seed of the people drawn (person i is the same for any --n)")
    prior: str | None = setting(None, help="generating prior file (lashgen calibrate; default: the built-in prior)")
    resolution: tuple = setting((2048, 1536), option=False, help="WIDTHxHEIGHT of the captures")
    spp: int = setting(16, 1, 65536, help="samples per pixel of the captures")
    views: int = setting(12, choices=(2, 4, 12), help="views of the capture12 rig used (VIEW_SETS)")
    lash_model: str = setting("hair", choices=LASH_MODELS, help="lash appearance model of captures and fits")
    masks: str = setting("builtin", choices=("builtin", "truth"),
                         help="reconstruction's lash maps: the built-in segmenter or the capture's truth mattes")
    reconstruct_settings: str | None = setting(None, help="reconstruction settings file (lashgen reconstruct "
                                                          "--settings; default: its defaults)")
    fit_iterations: int = setting(30, 0, 100000, help="fit-appearance's Adam iterations")
    fit_scale: float = setting(1.0, 0.1, 1.0, help="fit-appearance at this share of the captures' width")
    fit_views: int = setting(0, 0, 12, help="views fit-appearance renders per iteration (0: every view)")
    bootstrap: int = setting(2000, 100, 1000000, help="bootstrap resamples of the people for the intervals")

    def __post_init__(self):
        check(self)

    def to_dict(self):
        d = asdict(self)
        d["resolution"] = list(self.resolution)
        return {"version": SETTINGS_VERSION, **d}


def read_settings(path):
    return from_dict(StudySettings, read_json(path, what="study settings"), source=str(path))


def person_name(i):
    return f"p{i:03d}"


def person_seed(settings, i):
    """The capture seed of person i (its eye, look and photos' noise)."""
    return render_seed(settings.seed, "study.capture", i)


def generating_prior(settings):
    """The prior ``settings.prior`` names (read once, when a study starts: the stages read the
    study folder's copy, generating_prior.json)."""
    from lashgen.model import default_prior, load_prior

    return default_prior() if settings.prior is None else load_prior(settings.prior)


def study_prior(pdir):
    """The study's generating prior, from the folder that holds the person folder ``pdir``."""
    from lashgen.model import load_prior

    return load_prior(Path(pdir).parent.parent / "generating_prior.json")


# -- one stage of one person ---------------------------------------------------------------

def _view_names(settings):
    return None if settings.views == 12 else list(VIEW_SETS[settings.views])


def _capture(settings, i, pdir):
    from lashgen.capture.run import run_capture
    from lashgen.model import save_params

    person = study_prior(pdir).random_person(stream(settings.seed, "study.person", i))
    save_params(person, pdir / "true_params.json")
    run_capture(pdir / "capture", seed=person_seed(settings, i), resolution=tuple(settings.resolution),
                spp=settings.spp, lash_model=settings.lash_model, params=str(pdir / "true_params.json"),
                views=_view_names(settings), quiet=True)


def _reconstruct(settings, i, pdir):
    from lashgen.reconstruct.pipeline import reconstruct
    from lashgen.reconstruct.settings import ReconstructSettings

    reconstruct(pdir / "capture", pdir / "strands.json", masks=settings.masks, quiet=True,
                settings=ReconstructSettings.load(settings.reconstruct_settings))


def _appearance(settings, i, pdir):
    from lashgen.appearance.fit import AppearanceSettings, fit_appearance, write_result
    from lashgen.model import read_strands

    if len(read_strands(pdir / "strands.json")) == 0:
        raise LashgenError("reconstruct found no lashes to fit")
    w, h = settings.resolution
    size = None if settings.fit_scale >= 1.0 else (max(16, round(w * settings.fit_scale)),
                                                    max(16, round(h * settings.fit_scale)))
    fit_settings = AppearanceSettings(model=settings.lash_model, iterations=settings.fit_iterations,
                                      resolution=size, views_per_iteration=settings.fit_views)
    result = fit_appearance(pdir / "capture", strands_path=pdir / "strands.json", settings=fit_settings, quiet=True)
    write_result(result, pdir / "strands.json", pdir / "appearance.json", report_path=pdir / "appearance.report.json")


def _model(settings, i, pdir):
    from lashgen.estimate.lashfit import fit_strands
    from lashgen.estimate.report import report_dict
    from lashgen.estimate.setparams import estimate_params
    from lashgen.eye import load_eye
    from lashgen.model import read_strands, save_params

    eye = load_eye(str(pdir / "capture" / "eye_skin.obj"))
    prior = study_prior(pdir)
    t = time.perf_counter()
    fit = fit_strands(read_strands(pdir / "appearance.json"), eye, source=str(pdir / "appearance.json"))
    t_fit = time.perf_counter() - t
    params, set_report = estimate_params(fit, fallback=prior.default_params(), prior=prior)
    save_params(params, pdir / "params.json")
    write_json(pdir / "params.report.json",
               report_dict(fit, strands=str(pdir / "appearance.json"), eye=eye.describe(), params=pdir / "params.json",
                           set_report=set_report, timing={"fit": round(t_fit, 4)}))


RUN = {"capture": _capture, "reconstruct": _reconstruct, "appearance": _appearance, "model": _model}


def done_path(pdir, stage):
    return pdir / "done" / f"{stage}.json"


def stage_state(pdir, stage):
    """The stage's done record ({'seconds', 'cpu_seconds'}, {'error'} or {'skipped'}), or None
    if it has not run."""
    path = done_path(pdir, stage)
    return read_json(path, what="study stage record") if path.exists() else None


def _clear(pdir, stage):
    """Remove what a cut-short run of ``stage`` left: its outputs, and the temporary files and
    locks of atomic writes a kill leaves beside them."""
    for name in STAGE_OUTPUTS[stage]:
        path = pdir / name
        if path.is_dir():
            shutil.rmtree(path)
        elif path.exists():
            path.unlink()
        for left in pdir.glob(f".{name}.*"):
            left.unlink()


def _cpu():
    r = resource.getrusage(resource.RUSAGE_SELF)
    c = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime + c.ru_utime + c.ru_stime


def run_stage(study_dir, i, stage):
    """Run ``stage`` of person i in the study folder unless done; returns its done record.
    A stage that fails with a LashgenError (no lashes found, nothing to fit) stops that person:
    the error is recorded and the later stages are skipped, the other people go on."""
    study_dir = Path(study_dir)
    if not (study_dir / "study.json").exists():
        import socket

        raise LashgenError(f"{study_dir}: no study.json on {socket.gethostname()}: --backend ray needs the study "
                           f"folder on a filesystem every node mounts")
    settings = read_settings(study_dir / "study.json")
    pdir = study_dir / "people" / person_name(i)
    state = stage_state(pdir, stage)
    earlier = [stage_state(pdir, s) for s in STAGES[: STAGES.index(stage)]]
    if any(e is None for e in earlier):
        raise LashgenError(f"{pdir}: stage {stage} before the stages it needs")
    failed = next((e for e in earlier if "error" in e), None)
    if state is not None and ("skipped" not in state or failed is not None):
        return state
    if failed is not None:
        record = {"skipped": f"an earlier stage failed: {failed['error']}"}
    else:
        _clear(pdir, stage)
        pdir.mkdir(parents=True, exist_ok=True)
        t, cpu = time.perf_counter(), _cpu()
        try:
            RUN[stage](settings, i, pdir)
            record = {"seconds": round(time.perf_counter() - t, 2), "cpu_seconds": round(_cpu() - cpu, 2)}
        except LashgenError as e:
            record = {"error": str(e)}
    write_json(done_path(pdir, stage), record)
    return record


def forget_failures(pdir):
    """Remove a person's error and skipped records, so that a rerun tries those stages again."""
    for stage in STAGES:
        state = stage_state(pdir, stage)
        if state is not None and ("error" in state or "skipped" in state):
            done_path(pdir, stage).unlink()


# -- the study ------------------------------------------------------------------------------

def _start(out, settings):
    """Check that the study folder holds this study, or start one there."""
    path = out / "study.json"
    if path.exists():
        old = read_settings(path)
        if old != settings:
            diff = [f.name for f in fields(StudySettings) if getattr(old, f.name) != getattr(settings, f.name)]
            raise LashgenError(f"{path}: this folder holds a study with other settings ({', '.join(diff)}: "
                               f"{', '.join(repr(getattr(old, d)) for d in diff)}); give the same settings "
                               f"to resume it, or another --out")
    else:
        atomic_write_text(path, pretty_json(settings.to_dict()))
    if not (out / "generating_prior.json").exists():
        atomic_write_text(out / "generating_prior.json", pretty_json(generating_prior(settings).to_dict()))


def run_person(study_dir, i):
    """Every stage of person i that is not done yet; returns {stage: done record}."""
    return {stage: run_stage(study_dir, i, stage) for stage in STAGES}


def _ray_person(study_dir, i, env, threads):
    from lashgen.synth.runner import use_render_threads

    os.environ.update(env)
    use_render_threads(threads)  # Ray starts a task with every core's threads; it holds cpus_per_person
    return run_person(study_dir, i)


def _run_ray(out, people, on_done, *, address, cpus_per_person):
    """The people as Ray tasks, one task a person (every stage); ``on_done(i)`` as each ends.
    A task that crashes stops the study, and the tasks still running are cancelled first, so
    that none writes into the folder once its lock is released."""
    from lashgen.synth.ray_backend import FORWARDED_ENV, connect_ray, import_ray

    ray = import_ray()
    started = connect_ray(address, print)
    env = {k: os.environ[k] for k in FORWARDED_ENV if k in os.environ}
    task = ray.remote(_ray_person).options(num_cpus=cpus_per_person, max_retries=0)
    threads = max(1, round(cpus_per_person))
    pending = {task.remote(str(out.resolve()), i, env, threads): i for i in people}
    try:
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            try:
                ray.get(ready[0])
            except ray.exceptions.RayTaskError as e:  # the remote error, without Ray's traceback
                raise (e.cause if getattr(e, "cause", None) is not None else e) from None
            on_done(pending.pop(ready[0]))
    finally:
        for ref in pending:
            ray.cancel(ref, force=True)
        if pending:
            ray.wait(list(pending), num_returns=len(pending), timeout=60)
        if started:
            ray.shutdown()


def run_study(out, n, settings=None, *, backend="local", address=None, cpus_per_person=1.0, retry_failed=False,
              quiet=False):
    """Run (or resume) a study of n people in ``out``; returns the report dict.
    ``retry_failed``: stages that stopped a person with an error run again."""
    from lashgen.study.compare import study_report, write_report

    settings = settings or StudySettings()
    if backend not in BACKENDS:
        raise LashgenError(f"--backend: {backend!r} must be one of {', '.join(BACKENDS)}")
    if n < 1:
        raise LashgenError(f"--n: {n} must be >= 1")
    if not cpus_per_person > 0:
        raise LashgenError(f"--cpus-per-person: {cpus_per_person:g} must be > 0")
    out = Path(out)
    make_output_folder(out, what="study folder")
    with output_lock(out):  # one run at a time works in a study folder
        _start(out, settings)
        people = list(range(n))
        pdirs = {i: out / "people" / person_name(i) for i in people}
        if retry_failed:
            for pdir in pdirs.values():
                forget_failures(pdir)
        bars = {stage: Bar(stage, n, unit="person", quiet=quiet,
                           done=sum(stage_state(pdirs[i], stage) is not None for i in people)) for stage in STAGES}
        missing = {i: [s for s in STAGES if stage_state(pdirs[i], s) is None] for i in people}
        todo = [i for i in people if missing[i]]

        def count(stage):
            bars[stage].update(bars[stage].done + 1)

        if backend == "ray" and todo:
            _run_ray(out, todo, lambda i: [count(s) for s in missing[i]], address=address,
                     cpus_per_person=cpus_per_person)
        else:
            for i in todo:  # person by person: a study stopped early has whole people to report
                for stage in missing[i]:
                    run_stage(out, i, stage)
                    count(stage)
        for bar in bars.values():
            bar.close()
        report, true_list, fitted_list = study_report(out, people, settings)
        write_report(out, report, true_list, fitted_list)
    return report
