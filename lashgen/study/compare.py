"""What a closed-loop study gives back: per person, each lid's lash count, mean length, curvature,
radius and eumelanin as the truth has them and as each stage leaves them; the recovered prior
against the generating one with bootstrap intervals over the people; and the cost of each stage.

Renderer-free: it reads the study folder's files (lashgen.study.closed_loop) and nothing else.
"""

import json
from pathlib import Path

import numpy as np

from lashgen.fileio import atomic_write_text, pretty_json, write_json
from lashgen.model.params import INDEX, LIDS, PARAMS
from lashgen.model.profiles import N_CONTROL, evaluate, integral
from lashgen.polyline import arc_length
from lashgen.seeds import stream

# the quantities followed through the stages, and the stages that measure each
QUANTITIES = ("count", "length", "curvature", "radius", "eumelanin")
STAGE_COLUMNS = ("truth", "reconstruct", "appearance", "fit", "model")
# per-person targets: |semantic - truth| / truth at most this
TARGETS = {"count": 0.15, "length": 0.10, "curvature": 0.20}
# the profile a prior's entry belongs to -> the quantity whose losses explain a miss in it
PROFILE_QUANTITY = {"density": "count", "length": "length", "curvature": "curvature", "thickness": "radius",
                    "eumelanin": "eumelanin", "pheomelanin": "eumelanin"}
U = np.linspace(0.0, 1.0, 101)
# profiles whose values are positive, so a miss reads as a share of the generating mean (angles
# and curvature are signed: their misses read in the population's sd instead)
POSITIVE = ("density", "length", "v", "thickness", "albedo_r", "albedo_g", "albedo_b", "eumelanin", "pheomelanin")


def _read(path):
    return json.loads(Path(path).read_text(encoding="utf-8"))


def _strands(path):
    from lashgen.model import read_strands

    return read_strands(path)


def _mean(values):
    values = [v for v in values if v is not None and np.isfinite(v)]
    return float(np.mean(values)) if values else None


def semantic_values(params, lid):
    """What a lid's parameters say about its lashes: the expected count (the density's
    integral), the density-weighted mean length and curvature over the lid, and the lash
    profiles' means along the lash (radius, eumelanin)."""
    p = params.lid(lid)
    d = np.maximum(evaluate(p.density, U), 0.0)
    w = d / d.sum() if d.sum() > 0 else np.full_like(U, 1.0 / len(U))
    return {"count": float(integral(p.density)),
            "length": float(w @ evaluate(p.mean[INDEX["length"]], U)),
            "curvature": float(w @ evaluate(p.mean[INDEX["curvature"]], U)),
            "radius": float(np.mean(p.mean[INDEX["thickness"]])),
            "eumelanin": float(np.mean(p.mean[INDEX["eumelanin"]]))}


def person_values(pdir):
    """{lid: {stage: {quantity: value or None}}} of one person who went through every stage."""
    from lashgen.model import load_params

    pdir = Path(pdir)
    truth = _strands(pdir / "capture" / "truth.json")
    recon = _strands(pdir / "strands.json")
    appearance = _strands(pdir / "appearance.json")
    fit = _read(pdir / "params.report.json")["lashes"]
    params = load_params(pdir / "params.json")
    out = {}
    for lid in LIDS:
        t = truth.by_lid(lid)
        r = recon.by_lid(lid)
        a = appearance.by_lid(lid)
        f = [k for k, e in enumerate(fit["eyelid"]) if e == lid]
        out[lid] = {
            "truth": {"count": len(t), "length": _mean([s.params["length"] for s in t]),
                      "curvature": _mean([s.params["curvature"] for s in t]),
                      "radius": _mean([np.mean(s.params["thickness"]) for s in t]),
                      "eumelanin": _mean([np.mean(s.params["eumelanin"]) for s in t])},
            "reconstruct": {"count": len(r), "length": _mean([arc_length(s.points)[-1] for s in r])},
            "appearance": {"radius": _mean([float(np.mean(s.radius)) for s in a if s.radius is not None]),
                           "eumelanin": _mean([float(np.mean(s.melanin[:, 0])) for s in a if s.melanin is not None])},
            "fit": {"count": len(f), "length": _mean([fit["length"][k] for k in f]),
                    "curvature": _mean([fit["curvature"][k] for k in f])},
            "model": semantic_values(params, lid),
        }
    return out


def relative_error(value, truth):
    if value is None or truth is None or truth == 0:
        return None
    return float(value / truth - 1.0)


def person_errors(values):
    """{lid: {quantity: relative error of the model's value against the truth}} and whether the
    per-person targets hold."""
    errors, met = {}, {}
    for lid, v in values.items():
        errors[lid] = {q: relative_error(v["model"].get(q), v["truth"].get(q)) for q in QUANTITIES}
        met[lid] = {q: errors[lid][q] is not None and abs(errors[lid][q]) <= lim for q, lim in TARGETS.items()}
    return errors, met


def profile_errors(true_params, fitted_params):
    """{lid: {profile: {'bias', 'mean_abs'}}}: the fitted person's mean profiles against the
    person's true ones, over the control points (units of each parameter; density relative)."""
    out = {}
    for lid in LIDS:
        t, f = true_params.lid(lid), fitted_params.lid(lid)
        rows = {"density": (f.density - t.density) / np.maximum(t.density, 1e-9)}
        for name in PARAMS:
            rows[name] = f.mean[INDEX[name]] - t.mean[INDEX[name]]
        out[lid] = {k: {"bias": float(np.mean(v)), "mean_abs": float(np.mean(np.abs(v)))} for k, v in rows.items()}
    return out


def _profiles(params, lid):
    """(1 + len(PARAMS), p): the density and every mean profile of a lid."""
    p = params.lid(lid)
    return np.vstack([p.density[None], p.mean])


def bootstrap_means(rows, index):
    """(B, ...) means over the people of every bootstrap resample: rows (S, ...), index (B, S)."""
    return rows[index].mean(axis=1)


def prior_comparison(generating, true_list, fitted_list, *, rng, resamples, fallbacks=None):
    """Per lid and profile: the generating prior's mean, the mean of the people's true and
    fitted profiles with 95 % bootstrap intervals over the people, the paired difference
    (fitted - true) with its interval, and whether the generating mean lies inside the
    recovered mean's interval at every control point. ``fallbacks``: per person {lid: names
    of the profiles fit-model took from the prior's average person}; a profile that any
    person took from the prior is not counted as recovered (it would match by construction)."""
    fallbacks = fallbacks or [{} for _ in true_list]
    s = len(true_list)
    index = rng.integers(0, s, size=(resamples, s))
    names = ("density",) + PARAMS
    out = {}
    for lid in LIDS:
        g = np.vstack([generating.density[lid]["mean"][None], generating.profiles[lid]["mean"]])
        g_sd = np.vstack([generating.density[lid]["subject_sd"][None], generating.profiles[lid]["subject_sd"]])
        t = np.stack([_profiles(p, lid) for p in true_list])
        f = np.stack([_profiles(p, lid) for p in fitted_list])
        tb, fb, db = bootstrap_means(t, index), bootstrap_means(f, index), bootstrap_means(f - t, index)
        lid_out = {}
        for k, name in enumerate(names):
            f_lo, f_hi = np.percentile(fb[:, k], [2.5, 97.5], axis=0)
            t_lo, t_hi = np.percentile(tb[:, k], [2.5, 97.5], axis=0)
            d_lo, d_hi = np.percentile(db[:, k], [2.5, 97.5], axis=0)
            inside = (g[k] >= f_lo) & (g[k] <= f_hi)
            miss = np.where(g[k] < f_lo, f_lo - g[k], np.where(g[k] > f_hi, g[k] - f_hi, 0.0))
            lid_out[name] = {
                "generating": g[k].tolist(), "generating_band": [(g[k] - 2 * g_sd[k]).tolist(),
                                                                 (g[k] + 2 * g_sd[k]).tolist()],
                "truth": t[:, k].mean(0).tolist(),
                "truth_interval": [t_lo.tolist(), t_hi.tolist()],
                "recovered": f[:, k].mean(0).tolist(), "recovered_interval": [f_lo.tolist(), f_hi.tolist()],
                "difference": (f[:, k] - t[:, k]).mean(0).tolist(), "difference_interval": [d_lo.tolist(), d_hi.tolist()],
                "from_prior": sum(name in fb.get(lid, ()) for fb in fallbacks),
                "inside": bool(inside.all()) and not any(name in fb.get(lid, ()) for fb in fallbacks),
                "points_outside": int((~inside).sum()),
                "largest_miss": float(miss.max()),
                "largest_miss_relative": float((miss / np.maximum(g[k], 1e-9)).max()) if name in POSITIVE else None,
                "largest_miss_sd": float((miss / np.maximum(g_sd[k], 1e-9)).max()),
            }
        out[lid] = lid_out
    return out


def stage_losses(values_list):
    """{lid: {quantity: {stage: median over people of (stage's value / the truth)}}}: where
    each quantity is lost (a count ratio of 0.8 at reconstruct: a fifth of the lashes not
    reconstructed; 0.9 at fit after it: a further tenth dropped by the fit's filters)."""
    out = {}
    for lid in LIDS:
        out[lid] = {}
        for q in QUANTITIES:
            row = {}
            for stage in STAGE_COLUMNS[1:]:
                ratios = [v[lid][stage][q] / v[lid]["truth"][q] for v in values_list
                          if v[lid][stage].get(q) is not None and v[lid]["truth"].get(q)]
                if ratios:
                    row[stage] = float(np.median(ratios))
            out[lid][q] = row
    return out


def losing_stage(losses):
    """(stage, its ratio relative to the stage before) that moves a quantity most, or None."""
    prev, worst = 1.0, None
    for stage in STAGE_COLUMNS[1:]:
        if stage not in losses:
            continue
        step = losses[stage] / prev if prev else None
        if step is not None and (worst is None or abs(np.log(max(step, 1e-9))) > abs(np.log(max(worst[1], 1e-9)))):
            worst = (stage, step)
        prev = losses[stage]
    return worst


def cost_table(out, people):
    """{stage: {'median_s', 'median_cpu_s', 'total_s'}} over the people that ran the stage."""
    from lashgen.study.closed_loop import STAGES, person_name, stage_state

    table = {}
    for stage in STAGES:
        recs = [stage_state(out / "people" / person_name(i), stage) for i in people]
        secs = [r["seconds"] for r in recs if r and "seconds" in r]
        cpus = [r["cpu_seconds"] for r in recs if r and "cpu_seconds" in r]
        table[stage] = {"people": len(secs), "median_s": float(np.median(secs)) if secs else None,
                        "median_cpu_s": float(np.median(cpus)) if cpus else None, "total_s": float(np.sum(secs))}
    per_person = [t["median_s"] for t in table.values() if t["median_s"] is not None]
    table["person"] = {"median_s": float(np.sum(per_person)) if per_person else None}
    return table


def study_report(out, people, settings):
    """The study's report dict from its folder (every person who finished every stage)."""
    from lashgen.estimate.calibrate import calibrate
    from lashgen.model import load_params
    from lashgen.model import load_prior
    from lashgen.study.closed_loop import STAGES, person_name, stage_state

    out = Path(out)
    finished, stopped, values, true_list, fitted_list, fallbacks = [], {}, [], [], [], []
    per_person = {}
    for i in people:
        pdir = out / "people" / person_name(i)
        states = {s: stage_state(pdir, s) for s in STAGES}
        bad = next(((s, r) for s, r in states.items() if r is not None and "error" in r), None)
        if bad is not None:
            stopped[person_name(i)] = {"stage": bad[0], "error": bad[1]["error"]}
            continue
        finished.append(i)
        v = person_values(pdir)
        errors, met = person_errors(v)
        true_p, fit_p = load_params(pdir / "true_params.json"), load_params(pdir / "params.json")
        set_report = _read(pdir / "params.report.json")["set_params"]
        fallbacks.append({lid: set(r["fallback"]) for lid, r in set_report.items()})
        scores = _read(pdir / "strands.report.json").get("scores", {})
        per_person[person_name(i)] = {"values": v, "errors": errors, "targets_met": met,
                                      "profile_errors": profile_errors(true_p, fit_p),
                                      "reconstruction": scores.get("thresholds", {}).get("0.2mm_20deg", {})
                                      .get("overall")}
        values.append(v)
        true_list.append(true_p)
        fitted_list.append(fit_p)
    report = {"settings": settings.to_dict(), "people": len(people), "finished": len(finished), "stopped": stopped,
              "per_person": per_person, "cost": cost_table(out, people)}
    if finished:
        generating = load_prior(out / "generating_prior.json")
        rng = stream(settings.seed, "study.bootstrap")
        report["prior"] = prior_comparison(generating, true_list, fitted_list, rng=rng, resamples=settings.bootstrap,
                                           fallbacks=fallbacks)
        report["stage_losses"] = stage_losses(values)
        report["targets"] = _target_summary(per_person)
        report["misses"] = _misses(report["prior"], report["stage_losses"])
        write_json(out / "recovered_prior.json", calibrate(fitted_list, source="lashgen study closed-loop: fits")
                   .to_dict())
        write_json(out / "truth_prior.json", calibrate(true_list, source="lashgen study closed-loop: true params")
                   .to_dict())
    return report


def _target_summary(per_person):
    """Per lid and target: the people that meet it, and the median |error|."""
    out = {}
    for lid in LIDS:
        out[lid] = {}
        for q in TARGETS:
            errs = [p["errors"][lid][q] for p in per_person.values() if p["errors"][lid][q] is not None]
            out[lid][q] = {"met": sum(p["targets_met"][lid][q] for p in per_person.values()),
                           "of": len(per_person), "limit": TARGETS[q],
                           "median_abs_error": float(np.median(np.abs(errs))) if errs else None,
                           "median_error": float(np.median(errs)) if errs else None}
    return out


def _misses(prior, losses):
    """Every profile whose generating mean falls outside the recovered interval, with the
    stage that moves its quantity most."""
    out = []
    for lid, entries in prior.items():
        for name, e in entries.items():
            if e["inside"]:
                continue
            q = PROFILE_QUANTITY.get(name)
            cause = losing_stage(losses[lid][q]) if q else None
            if e["from_prior"]:
                cause = (f"model ({e['from_prior']} people: too few lashes, the prior's average person)", None)
            out.append({"lid": lid, "profile": name, "points_outside": e["points_outside"],
                        "largest_miss": e["largest_miss"], "largest_miss_relative": e["largest_miss_relative"],
                        "largest_miss_sd": e["largest_miss_sd"],
                        "stage": cause[0] if cause else "fit (measured only after the model fit)",
                        "stage_ratio": cause[1] if cause else None})
    return out


def _f(x, fmt="{:.3g}"):
    return "—" if x is None else fmt.format(x)


def report_markdown(report):
    """The report as a short markdown page."""
    lines = [f"# Closed-loop study: {report['finished']} of {report['people']} people through every stage", ""]
    s = report["settings"]
    lines.append(f"Captures {s['resolution'][0]}x{s['resolution'][1]} at {s['spp']} spp, {s['views']} views, "
                 f"{s['masks']} masks, {s['lash_model']} lashes, fit-appearance {s['fit_iterations']} iterations at "
                 f"{s['fit_scale']:g} of the width ({s.get('fit_views') or 'every'} views an iteration); seed {s['seed']}.")
    for name, st in report["stopped"].items():
        lines.append(f"- {name} stopped at {st['stage']}: {st['error']}")
    if "prior" not in report:
        return "\n".join(lines) + "\n"
    lines += ["", "## Per person (semantic parameters against the person's true lashes)", "",
              "| lid | target | met | median error | median abs error |", "|---|---|---|---|---|"]
    for lid, rows in report["targets"].items():
        for q, t in rows.items():
            lines.append(f"| {lid} | {q} within {t['limit']:.0%} | {t['met']} / {t['of']} | "
                         f"{_f(t['median_error'], '{:+.1%}')} | {_f(t['median_abs_error'], '{:.1%}')} |")
    lines += ["", "## Where each quantity goes (median over people of stage / truth)", "",
              "| lid | quantity | " + " | ".join(STAGE_COLUMNS[1:]) + " |", "|---|---|" + "---|" * 4]
    for lid, rows in report["stage_losses"].items():
        for q, row in rows.items():
            lines.append(f"| {lid} | {q} | " + " | ".join(_f(row.get(st), "{:.3f}") for st in STAGE_COLUMNS[1:]) + " |")
    lines += ["", "## The recovered prior against the generating one", "",
              f"{sum(e['inside'] for lid in report['prior'].values() for e in lid.values())} of "
              f"{sum(len(lid) for lid in report['prior'].values())} profiles have the generating mean inside the "
              f"95 % bootstrap interval of the recovered mean at every control point.", ""]
    if report["misses"]:
        lines += ["| lid | profile | points outside | largest miss | stage that moves it most |",
                  "|---|---|---|---|---|"]
        for m in report["misses"]:
            ratio = "" if m["stage_ratio"] is None else f" (x{m['stage_ratio']:.2f})"
            share = f"{m['largest_miss_relative']:.0%} of the mean, " if m["largest_miss_relative"] is not None else ""
            lines.append(f"| {m['lid']} | {m['profile']} | {m['points_outside']} / {N_CONTROL} | "
                         f"{m['largest_miss']:.3g} ({share}{m['largest_miss_sd']:.2g} subject sd) | {m['stage']}{ratio} |")
    lines += ["", "## Cost per person (median)", "", "| stage | wall | CPU |", "|---|---|---|"]
    for stage, c in report["cost"].items():
        if stage != "person":
            lines.append(f"| {stage} | {_f(c['median_s'], '{:.0f} s')} | {_f(c['median_cpu_s'], '{:.0f} s')} |")
    lines.append(f"| every stage | {_f(report['cost']['person']['median_s'], '{:.0f} s')} | |")
    return "\n".join(lines) + "\n"


def write_report(out, report, settings):
    """report.json, report.md and (with matplotlib) profiles.png in the study folder."""
    out = Path(out)
    atomic_write_text(out / "report.json", pretty_json(report))
    atomic_write_text(out / "report.md", report_markdown(report))
    if "prior" in report:
        from lashgen.study.figure import profiles_figure

        profiles_figure(report["prior"], out / "profiles.png")
