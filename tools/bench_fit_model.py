"""Benchmark of the semantic-model fit (lashgen.estimate): speed on one core and accuracy.

    PYTHONPATH=. python tools/bench_fit_model.py [--seeds 6] [--repeat 5]

Prints
- timings of the per-lash fit and the set-parameter estimation of the default person's
  sample (~215 strands), single-threaded BLAS, median of --repeat runs;
- per-lash accuracy on strands sampled from the default person and from random persons
  (seeds 0..--seeds-1): clean, 0.05 mm Gaussian noise, a 0.3 mm root gap (root part
  missing, or the strand shifted along its initial direction), tips cut 30 % short, and
  all defects at once; median and 95th percentile of |error| per parameter. Lashes in
  the outer 3 % of the lid (u < 0.03 or u > 0.97) are left out of the parameter errors
  (the model's base frames flip there, see docs/fit-model.md) but counted in the curve
  error (RMS distance of the true lash to the fitted one, frame independent);
- the set-parameter round trip (clean and noisy strands): errors of the estimated
  profiles in units of their sampling standard error, and two-sample KS tests of sets
  drawn from the estimate against sets drawn from the truth.
"""

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
from scipy import stats  # noqa: E402

from lashgen.eye import default_eye  # noqa: E402
from lashgen.estimate.lashfit import THETA, arc_offsets, fit_lashes, model_frames  # noqa: E402
from lashgen.estimate.prepare import prepare_strands  # noqa: E402
from lashgen.estimate.setparams import (density_standard_errors, estimate_params, profile_standard_errors,  # noqa: E402
                                   smoothed_density)
from lashgen.estimate.synthetic import arc_points, defective_strands  # noqa: E402
from lashgen.model import Strands, default_params, default_prior, sample_lashes  # noqa: E402
from lashgen.model.params import INDEX, LIDS  # noqa: E402
from lashgen.model.profiles import evaluate  # noqa: E402

CASES = {
    "clean": {},
    "noise 0.05 mm": {"noise": 0.05},
    "gap 0.3 mm (root cut)": {"gap": 0.3},
    "gap 0.3 mm (shifted)": {"gap": 0.3, "gap_mode": "shift"},
    "tip cut 30 %": {"cut": 0.3},
    "noise + gap + cut 20 % + reversed": {"noise": 0.05, "gap": 0.3, "cut": 0.2, "reverse": True},
}
UNIT = {"u": "mm along lid", "v": "mm", "length": "%", "curvature": "deg/mm", "yaw": "deg", "pitch": "deg",
        "roll": "deg", "roll*": "deg", "curve": "mm"}


def curve_error(fit, lashes, length):
    """RMS distance (mm) of each true lash (its visible part) to its fitted arc."""
    pts, _ = arc_points(lashes, np.zeros(len(lashes)), length, 24)
    roots, frames = default_eye().lookup(fit.eyelid, fit.u, fit.v)
    m = model_frames(frames, fit.yaw, fit.pitch, fit.roll)
    off, _ = arc_offsets(np.matmul(pts - roots[:, None], m), np.radians(fit.curvature), fit.length)
    d2 = off[..., 0] ** 2 + off[..., 1] ** 2 + off[..., 2] ** 2
    return np.sqrt(d2.mean(axis=1))


def errors(fit, lashes, length, gap_mode, gap):
    """Per-lash errors {name: (n,)} in the units of UNIT."""
    truth = lashes.subset(fit.index)
    out = {}
    for name in THETA:
        e = getattr(fit, name) - getattr(truth, name)
        if name == "u":
            e = e * 32.0  # ~mm per unit u on the default lids
        if name == "length":
            ref = length[fit.index] + (gap if gap_mode == "shift" else 0.0)
            e = 100.0 * (fit.length - ref) / ref
        if name in ("yaw", "pitch", "roll"):
            e = (e + 180.0) % 360.0 - 180.0
        out[name] = e
    turn = np.abs(truth.curvature * truth.length)
    out["roll*"] = np.where(turn >= 20.0, out["roll"], np.nan)  # roll of lashes that visibly curl
    out["curve"] = curve_error(fit, truth, length[fit.index])
    out["_interior"] = (truth.u > 0.03) & (truth.u < 0.97)
    return out


def accuracy(n_seeds):
    eye = default_eye()
    people = [default_params()] + [default_prior().random_person(100 + s) for s in range(n_seeds - 1)]
    rows = {}
    for case, kw in CASES.items():
        acc = {}
        for seed, params in enumerate(people):
            lashes = sample_lashes(params, eye, seed)
            strands, length = defective_strands(lashes, 1000 + seed, **kw)
            fit = fit_lashes(prepare_strands(strands, eye), eye)
            for k, v in errors(fit, lashes, length, kw.get("gap_mode", "cut"), kw.get("gap", 0.0)).items():
                acc.setdefault(k, []).append(v)
        acc = {k: np.concatenate(v) for k, v in acc.items()}
        inner = acc.pop("_interior")
        rows[case] = {k: (v if k == "curve" else v[inner]) for k, v in acc.items()}
        rows[case]["_n"] = (int(inner.sum()), len(inner))
    return rows


def print_accuracy(rows):
    names = (*THETA, "roll*", "curve")
    print("\nPer-lash accuracy: |error| median / 95th percentile "
          "(roll*: lashes turning >= 20 deg; curve: RMS distance true -> fitted lash, all lashes)")
    print("| case | lashes | " + " | ".join(f"{n} ({UNIT[n]})" for n in names) + " |")
    print("|---|---|" + "---|" * len(names))
    for case, acc in rows.items():
        cells = []
        for n in names:
            a = np.abs(acc[n][np.isfinite(acc[n])])
            cells.append(f"{np.median(a):.3g} / {np.percentile(a, 95):.3g}")
        print(f"| {case} | {acc['_n'][0]} of {acc['_n'][1]} | " + " | ".join(cells) + " |")


def timings(repeat):
    eye = default_eye()
    lashes = sample_lashes(default_params(), eye, 0)
    out = {}
    for case, kw in (("clean", {}), ("noisy", {"noise": 0.05})):
        strands = Strands.from_lashset(lashes) if not kw else defective_strands(lashes, 1, **kw)[0]
        t_prep, t_fit, t_set = [], [], []
        for _ in range(repeat):
            t0 = time.perf_counter()
            prepared = prepare_strands(strands, eye)
            t1 = time.perf_counter()
            fit = fit_lashes(prepared, eye)
            t2 = time.perf_counter()
            estimate_params(fit)
            t3 = time.perf_counter()
            t_prep.append(t1 - t0)
            t_fit.append(t2 - t1)
            t_set.append(t3 - t2)
        out[case] = (len(strands), np.median(t_prep), np.median(t_fit), np.median(t_set), int(fit.iterations.max()))
    print(f"Timings, one core (BLAS threads = {os.environ['OMP_NUM_THREADS']}), median of {repeat} runs:")
    print("| strands | lashes | prepare (s) | per-lash fit (s) | set parameters (s) | max iterations |")
    print("|---|---|---|---|---|---|")
    for case, (n, a, b, c, it) in out.items():
        print(f"| {case} | {n} | {a:.3f} | {b:.3f} | {c:.3f} | {it} |")


def round_trip(n_seeds):
    """Profiles of estimates against their truth, in units of their sampling SE (the
    density against its smoothed expectation, its smoothing bias shown apart), clean and
    noisy strands; KS tests of sets drawn from the estimate against sets from the truth."""
    eye = default_eye()
    print("\nSet-parameter round trip, one set per person (the default and random persons): |error| / sampling SE"
          " per control point (v: corner control points left out, the lid margin clamps v there);"
          " median and max over persons, control points and lids")
    zs, ks_p = {}, {}
    for case, kw in (("clean", {}), ("noise 0.05 mm", {"noise": 0.05})):
        for seed in range(n_seeds):
            truth = default_params() if seed == 0 else default_prior().random_person(200 + seed)
            lashes = sample_lashes(truth, eye, seed)
            strands = Strands.from_lashset(lashes) if not kw else defective_strands(lashes, seed, **kw)[0]
            est, _ = estimate_params(fit_lashes(prepare_strands(strands, eye), eye))
            for li, lid in enumerate(LIDS):
                a, b = truth.lid(lid), est.lid(lid)
                u = lashes.u[lashes.eyelid == li]
                expected = smoothed_density(a.density, len(u))
                se = density_standard_errors(a.density, len(u))
                zs.setdefault(("density", case), []).append(np.abs(b.density - expected) / se)
                zs.setdefault(("density smoothing bias", case), []).append(np.abs(expected - a.density) / se)
                for name in ("length", "curvature", "v", "yaw", "pitch", "roll"):
                    i = INDEX[name]
                    se_m, se_s = profile_standard_errors(u, evaluate(a.std[i], u))
                    knots = slice(1, 5) if name == "v" else slice(None)
                    dm = np.abs((b.mean[i] - a.mean[i] + 180) % 360 - 180)
                    zs.setdefault((f"{name} mean", case), []).append((dm / se_m)[knots])
                    zs.setdefault((f"{name} std", case), []).append((np.abs(b.std[i] - a.std[i]) / se_s)[knots])
            x, y = sample_lashes(truth, eye, 500 + seed), sample_lashes(est, eye, 600 + seed)
            for li in range(2):
                for name in ("u", "v", "length", "curvature", "yaw", "pitch", "roll"):
                    ks_p.setdefault(case, []).append(stats.ks_2samp(getattr(x, name)[x.eyelid == li],
                                                                    getattr(y, name)[y.eyelid == li]).pvalue)
    cases = ("clean", "noise 0.05 mm")
    print("| profile | " + " | ".join(f"{c}: median / max" for c in cases) + " |")
    print("|---|" + "---|" * len(cases))
    for name in dict.fromkeys(k for k, _ in zs):
        cells = []
        for c in cases:
            v = np.concatenate(zs[(name, c)])
            cells.append(f"{np.median(v):.2f} / {v.max():.2f}")
        print(f"| {name} | " + " | ".join(cells) + " |")
    for c in cases:
        p = np.array(ks_p[c])
        print(f"\nKS tests ({c}), a set drawn from the estimate vs one drawn from the truth, {len(p)} tests: "
              f"min p = {p.min():.3g}, fraction p < 0.05 = {np.mean(p < 0.05):.3f} (0.05 expected by chance)")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=6, help="lash sets per case (default 6)")
    ap.add_argument("--repeat", type=int, default=5, help="timing repeats (default 5)")
    args = ap.parse_args()
    timings(args.repeat)
    print_accuracy(accuracy(args.seeds))
    round_trip(args.seeds)


if __name__ == "__main__":
    main()
