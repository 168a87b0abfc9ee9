"""What a closed-loop study gives back: per person, each lid's lash count, mean length, curvature,
radius and eumelanin as the truth has them and as each stage leaves them; the recovered prior
against the generating population with bootstrap bands over the people; and the cost of each
stage. It reads the study folder's files (lashgen.study.closed_loop) and writes the report.
"""

from pathlib import Path

import numpy as np

from lashgen.fileio import atomic_write_text, pretty_json, read_json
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
QUANTITY_PROFILE = {"count": "density", "length": "length", "curvature": "curvature", "radius": "thickness",
                    "eumelanin": "eumelanin"}
# the profiles each lash model never fits (fit-model takes them from the prior)
UNMEASURED = {"hair": ("albedo_r", "albedo_g", "albedo_b"), "diffuse": ("eumelanin", "pheomelanin")}
U = np.linspace(0.0, 1.0, 101)
FEW_PEOPLE = 8  # below this the bootstrap over people says little
# profiles whose values are positive, so a miss reads as a share of the generating mean (angles
# and curvature are signed: their misses read in the population's sd instead)
POSITIVE = ("density", "length", "v", "thickness", "albedo_r", "albedo_g", "albedo_b", "eumelanin", "pheomelanin")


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
    from lashgen.model import load_params, read_strands

    pdir = Path(pdir)
    truth = read_strands(pdir / "capture" / "truth.json")
    recon = read_strands(pdir / "strands.json")
    appearance = read_strands(pdir / "appearance.json")
    fit = read_json(pdir / "params.report.json", what="fit-model report")["lashes"]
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


def person_errors(values, fallback=None):
    """{lid: {quantity: relative error of the model's value against the truth}} and whether the
    per-person targets hold. ``fallback``: {lid: profiles taken from the prior's average
    person}, whose values say nothing about the fit (their errors are None, targets unmet)."""
    fallback = fallback or {}
    errors, met = {}, {}
    for lid, v in values.items():
        errors[lid] = {q: None if QUANTITY_PROFILE[q] in fallback.get(lid, ()) else
                       relative_error(v["model"].get(q), v["truth"].get(q)) for q in QUANTITIES}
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


def simultaneous_band(rows, index, level=0.95):
    """(mean (p,), low (p,), high (p,)): the people's mean profile and a bootstrap band that
    holds the whole profile at ``level`` (the quantile of the largest standardised deviation
    over the control points, so that 6 points are not 6 chances to miss). rows (S, p)."""
    mean = rows.mean(axis=0)
    boot = bootstrap_means(rows, index)  # (B, p)
    sd = boot.std(axis=0)
    scale = np.where(sd > 0, sd, 1.0)
    q = float(np.quantile((np.abs(boot - mean) / scale).max(axis=1), level))
    return mean, mean - q * sd, mean + q * sd


def prior_comparison(generating, true_list, fitted_list, *, rng, resamples, fallbacks=None, unmeasured=()):
    """Per lid and profile: the people's true mean profile with its simultaneous 95 %
    bootstrap band over the people (the generating population as drawn), the recovered
    (fitted) mean with its band, and the paired difference fitted - true with its band.
    A profile is ``recovered`` when the recovered mean lies inside the true mean's band at
    every control point. The generating prior's own mean and population band (mean +- 2
    subject sd) are given for the figure: ``Prior.random_person`` does not centre people on
    that mean (skewed colour score, log-normal count, clamping), so it is no test.
    ``fallbacks``: per person {lid: profiles fit-model took from the prior's average person};
    such a profile would match by construction, so it counts neither way (``from_prior``), as
    do the ``unmeasured`` profiles (those the lash model does not fit: albedo for hair)."""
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
        lid_out = {}
        for k, name in enumerate(names):
            t_mean, t_lo, t_hi = simultaneous_band(t[:, k], index)
            f_mean, f_lo, f_hi = simultaneous_band(f[:, k], index)
            d_mean, d_lo, d_hi = simultaneous_band(f[:, k] - t[:, k], index)
            inside = (f_mean >= t_lo) & (f_mean <= t_hi)
            miss = np.where(f_mean < t_lo, t_lo - f_mean, np.where(f_mean > t_hi, f_mean - t_hi, 0.0))
            from_prior = sum(name in people.get(lid, ()) for people in fallbacks)
            status = "unmeasured" if name in unmeasured else "from prior" if from_prior else \
                "recovered" if inside.all() else "missed"
            lid_out[name] = {
                "status": status, "recovered": status == "recovered", "from_prior": from_prior,
                "generating": g[k].tolist(), "generating_band": [(g[k] - 2 * g_sd[k]).tolist(),
                                                                 (g[k] + 2 * g_sd[k]).tolist()],
                "truth": t_mean.tolist(), "truth_band": [t_lo.tolist(), t_hi.tolist()],
                "fitted": f_mean.tolist(), "fitted_band": [f_lo.tolist(), f_hi.tolist()],
                "difference": d_mean.tolist(), "difference_band": [d_lo.tolist(), d_hi.tolist()],
                "points_outside": int((~inside).sum()), "largest_miss": float(miss.max()),
                "largest_miss_relative": float((miss / np.maximum(np.abs(t_mean), 1e-9)).max())
                if name in POSITIVE else None,
                "largest_miss_sd": float((miss / np.maximum(g_sd[k], 1e-9)).max()),
            }
        out[lid] = lid_out
    return out


def prior_counts(prior):
    """(recovered, missed, not counted) profiles over both lids."""
    statuses = [e["status"] for lid in prior.values() for e in lid.values()]
    return statuses.count("recovered"), statuses.count("missed"), len(statuses) - statuses.count("recovered") \
        - statuses.count("missed")


def stage_losses(values_list, fallbacks=None):
    """{lid: {quantity: {stage: median over people of (stage's value / the truth)}}}: where
    each quantity is lost (a count ratio of 0.8 at reconstruct: a fifth of the lashes not
    reconstructed; 0.9 at fit after it: a further tenth dropped by the fit's filters). A
    model value taken from the prior (``fallbacks`` as prior_comparison's) is left out."""
    fallbacks = fallbacks or [{} for _ in values_list]
    out = {}
    for lid in LIDS:
        out[lid] = {}
        for q in QUANTITIES:
            row = {}
            for stage in STAGE_COLUMNS[1:]:
                ratios = [v[lid][stage][q] / v[lid]["truth"][q] for v, fb in zip(values_list, fallbacks)
                          if v[lid][stage].get(q) is not None and v[lid]["truth"].get(q)
                          and not (stage == "model" and QUANTITY_PROFILE[q] in fb.get(lid, ()))]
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
    """{stage: {'people', 'median_s', 'median_cpu_s', 'total_s'}} over the people that ran the
    stage, and 'person': the median over the people who ran every stage of their total."""
    from lashgen.study.closed_loop import STAGES, person_name, stage_state

    records = [[stage_state(out / "people" / person_name(i), stage) for stage in STAGES] for i in people]
    table = {}
    for k, stage in enumerate(STAGES):
        ran = [r[k] for r in records if r[k] and "seconds" in r[k]]
        secs, cpus = [r["seconds"] for r in ran], [r["cpu_seconds"] for r in ran]
        table[stage] = {"people": len(secs), "median_s": float(np.median(secs)) if secs else None,
                        "median_cpu_s": float(np.median(cpus)) if cpus else None, "total_s": float(np.sum(secs))}
    totals = [sum(r["seconds"] for r in recs) for recs in records if all(r and "seconds" in r for r in recs)]
    table["person"] = {"people": len(totals), "median_s": float(np.median(totals)) if totals else None}
    return table


def _person(pdir):
    """One finished person's entry of the report, and what the comparisons need."""
    from lashgen.model import load_params

    set_report = read_json(pdir / "params.report.json", what="fit-model report")["set_params"]
    fallback = {lid: set(r["fallback"]) for lid, r in set_report.items()}
    v = person_values(pdir)
    errors, met = person_errors(v, fallback)
    true_p, fit_p = load_params(pdir / "true_params.json"), load_params(pdir / "params.json")
    scores = read_json(pdir / "strands.report.json", what="reconstruct report").get("scores", {})
    entry = {"values": v, "errors": errors, "targets_met": met, "from_prior": {k: sorted(x) for k, x in fallback.items()},
             "profile_errors": profile_errors(true_p, fit_p),
             "reconstruction": scores.get("thresholds", {}).get("0.2mm_20deg", {}).get("overall")}
    return entry, v, true_p, fit_p, fallback


def study_report(out, people, settings):
    """The study's report dict from its folder: every person who finished every stage is
    scored, those stopped by an error are listed with it."""
    from lashgen.model import load_prior
    from lashgen.study.closed_loop import STAGES, person_name, stage_state

    out = Path(out)
    stopped, per_person, values, true_list, fitted_list, fallbacks = {}, {}, [], [], [], []
    for i in people:
        pdir = out / "people" / person_name(i)
        states = {st: stage_state(pdir, st) for st in STAGES}
        bad = next(((st, r) for st, r in states.items() if r is not None and "error" in r), None)
        if bad is not None:
            stopped[person_name(i)] = {"stage": bad[0], "error": bad[1]["error"]}
        if not all(r is not None and "seconds" in r for r in states.values()):
            continue
        entry, v, true_p, fit_p, fallback = _person(pdir)
        per_person[person_name(i)] = entry
        values.append(v)
        true_list.append(true_p)
        fitted_list.append(fit_p)
        fallbacks.append(fallback)
    report = {"settings": settings.to_dict(), "people": len(people), "finished": len(per_person),
              "stopped": stopped, "per_person": per_person, "cost": cost_table(out, people)}
    if per_person:
        rng = stream(settings.seed, "study.bootstrap")
        report["prior"] = prior_comparison(load_prior(out / "generating_prior.json"), true_list, fitted_list,
                                           rng=rng, resamples=settings.bootstrap, fallbacks=fallbacks,
                                           unmeasured=UNMEASURED[settings.lash_model])
        report["stage_losses"] = stage_losses(values, fallbacks)
        report["targets"] = _target_summary(per_person)
        report["misses"] = _misses(report["prior"], report["stage_losses"])
    return report, true_list, fitted_list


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
    """Every missed profile (the recovered mean outside the true mean's band), with the stage
    that moves its quantity most."""
    out = []
    for lid, entries in prior.items():
        for name, e in entries.items():
            if e["status"] != "missed":
                continue
            q = PROFILE_QUANTITY.get(name)
            cause = losing_stage(losses[lid][q]) if q else None
            out.append({"lid": lid, "profile": name, "points_outside": e["points_outside"],
                        "largest_miss": e["largest_miss"], "largest_miss_relative": e["largest_miss_relative"],
                        "largest_miss_sd": e["largest_miss_sd"],
                        "stage": cause[0] if cause else "reconstruct or fit (measured only after the model fit)",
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
                 f"{s['fit_scale']:g} of the width ({s.get('fit_views') or 'all'} views per iteration); seed {s['seed']}.")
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
    recovered, missed, other = prior_counts(report["prior"])
    if report["finished"] < FEW_PEOPLE:
        lines += ["", f"With {report['finished']} people the bootstrap bands are too narrow to test the prior "
                      f"(resampling so few people gives few distinct means); at least {FEW_PEOPLE} are needed. "
                      f"The comparison below is for the record."]
    not_counted = [f"{lid} {name} ({e['status']}{', ' + str(e['from_prior']) + ' people' if e['from_prior'] else ''})"
                   for lid, entries in report["prior"].items() for name, e in entries.items()
                   if e["status"] not in ("recovered", "missed")]
    lines += ["", "## The recovered prior against the generating population", "",
              f"{recovered} of {recovered + missed} profiles recovered: the mean of the fitted profiles lies inside the "
              f"simultaneous 95 % bootstrap band of the people's true mean at every control point. Not counted "
              f"({other}): " + ("; ".join(not_counted) or "none") + ".", ""]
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
    lines.append(f"| a person, every stage | {_f(report['cost']['person']['median_s'], '{:.0f} s')} | |")
    return "\n".join(lines) + "\n"


def write_report(out, report, true_list, fitted_list):
    """report.json, report.md, profiles.png and the priors calibrated over the fits and over
    the true parameters in the study folder."""
    from lashgen.estimate.calibrate import calibrate

    out = Path(out)
    atomic_write_text(out / "report.json", pretty_json(report))
    atomic_write_text(out / "report.md", report_markdown(report))
    if fitted_list:
        from lashgen.study.figure import profiles_figure

        for name, params, what in (("recovered_prior.json", fitted_list, "fits"),
                                   ("truth_prior.json", true_list, "true params")):
            prior = calibrate(params, source=f"lashgen study closed-loop: {what}")
            atomic_write_text(out / name, pretty_json(prior.to_dict()))
        profiles_figure(report["prior"], out / "profiles.png")
