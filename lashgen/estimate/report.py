"""The per-lash fit report (what ``lashgen fit-model`` writes beside the parameter file)
and reading it back, so statistics and calibration can reuse fits without refitting.

JSON (version 1):

    {"version": 1, "kind": "lashgen-fit-report",
     "strands": "<file>", "eye": {...}, "params": "<file>",
     "summary": {"strands": n_input, "fitted": n, "skipped": k, "relabelled": r, "flipped": f,
                 "not_converged": c, "rms_mm": {"median": .., "p95": .., "max": ..}},
     "timing_s": {"fit": .., "set_params": ..},
     "set_params": {"upper": {...}, "lower": {...}},   # estimate_params' report
     "skipped": [{"index": i, "reason": "..."}],
     "relabelled": [i, ...],
     "lashes": {"index": [...], "eyelid": ["upper", ...], "u": [...], "v": [...],
                "length": [...], "curvature": [...], "yaw": [...], "pitch": [...],
                "roll": [...], "rms": [...], "root_gap": [...], "flipped": [...],
                "iterations": [...], "converged": [...],
                "sd": {"u": [...], ..., "roll": [...]},       # standard errors of the fit
                "thickness": [[p numbers] or null, ...]}}   # when the strands carry radii
"""

import numpy as np

from lashgen.errors import LashgenError
from lashgen.estimate.lashfit import THETA, LashFit
from lashgen.model.params import LIDS

KIND = "lashgen-fit-report"
_SCALARS = (*THETA, "rms", "root_gap")


def _num(x, digits=6):
    return float(f"{float(x):.{digits}g}")


def fit_summary(fit):
    """Counts and residual quantiles of a fit (JSON-ready)."""
    rms = fit.rms if len(fit) else np.zeros(1)
    return {"strands": int(fit.n_input), "fitted": len(fit), "skipped": len(fit.skipped),
            "relabelled": len(fit.relabelled), "flipped": int(np.sum(fit.flipped)),
            "not_converged": int(np.sum(~fit.converged)),
            "rms_mm": {"median": _num(np.median(rms), 4), "p95": _num(np.percentile(rms, 95), 4),
                       "max": _num(np.max(rms), 4)}}


def report_dict(fit, *, strands=None, eye=None, params=None, set_report=None, timing=None):
    """The report of a fit as a JSON-ready dict (see the module docstring)."""
    lashes = {"index": [int(i) for i in fit.index], "eyelid": [LIDS[int(e)] for e in fit.eyelid]}
    for name in _SCALARS:
        lashes[name] = [_num(x) for x in getattr(fit, name)]
    lashes["flipped"] = [bool(x) for x in fit.flipped]
    lashes["iterations"] = [int(x) for x in fit.iterations]
    lashes["converged"] = [bool(x) for x in fit.converged]
    if fit.theta_sd is not None:
        lashes["sd"] = {name: [_num(x, 4) for x in fit.theta_sd[:, j]] for j, name in enumerate(THETA)}
    if fit.thickness is not None:
        lashes["thickness"] = [None if not np.isfinite(row).all() else [_num(x, 5) for x in row]
                               for row in fit.thickness]
    return {"version": 1, "kind": KIND, "strands": None if strands is None else str(strands),
            "eye": eye, "params": None if params is None else str(params),
            "summary": fit_summary(fit), "timing_s": timing or {}, "set_params": set_report or {},
            "skipped": [{"index": int(i), "reason": r} for i, r in fit.skipped],
            "relabelled": [int(i) for i in fit.relabelled], "lashes": lashes}


def fit_from_report(data, *, source="fit report"):
    """LashFit (geometry, residuals and thickness; no colours) from a report dict."""
    if not isinstance(data, dict) or data.get("kind") != KIND:
        raise LashgenError(f"{source}: kind: not a lashgen fit report (expected \"{KIND}\")")
    if data.get("version") != 1:
        raise LashgenError(f"{source}: version: {data.get('version')!r} is not supported (expected 1)")
    lashes = data.get("lashes")
    if not isinstance(lashes, dict):
        raise LashgenError(f"{source}: lashes: missing or not an object")
    n = len(lashes.get("index", []))
    cols = {}
    for name in ("index", "eyelid", *_SCALARS, "flipped", "iterations", "converged"):
        col = lashes.get(name)
        if not isinstance(col, list) or len(col) != n:
            raise LashgenError(f"{source}: lashes.{name}: must be a list of {n} values (one per lash)")
        cols[name] = col
    bad = [e for e in cols["eyelid"] if e not in LIDS]
    if bad:
        raise LashgenError(f"{source}: lashes.eyelid: {bad[0]!r} is not one of upper, lower")
    try:
        num = {name: np.asarray(cols[name], dtype=np.float64) for name in _SCALARS}
    except (TypeError, ValueError):
        raise LashgenError(f"{source}: lashes: parameter columns must hold numbers") from None
    for name, a in num.items():
        if not np.isfinite(a).all():
            raise LashgenError(f"{source}: lashes.{name}: holds a non-finite number")
    thickness = None
    if isinstance(lashes.get("thickness"), list) and len(lashes["thickness"]) == n:
        from lashgen.model.profiles import N_CONTROL

        rows = [r if isinstance(r, list) and len(r) == N_CONTROL else [np.nan] * N_CONTROL
                for r in lashes["thickness"]]
        thickness = np.asarray(rows, dtype=np.float64).reshape(n, N_CONTROL)
    theta_sd = None
    sd = lashes.get("sd")
    if isinstance(sd, dict) and all(isinstance(sd.get(name), list) and len(sd[name]) == n for name in THETA):
        try:
            theta_sd = np.column_stack([np.asarray(sd[name], dtype=np.float64) for name in THETA])
        except (TypeError, ValueError):
            raise LashgenError(f"{source}: lashes.sd: must hold numbers") from None
    skipped = [(int(s.get("index", -1)), str(s.get("reason", ""))) for s in data.get("skipped", [])
               if isinstance(s, dict)]
    summary = data.get("summary", {}) if isinstance(data.get("summary"), dict) else {}
    return LashFit(eyelid=np.array([LIDS.index(e) for e in cols["eyelid"]], dtype=np.int8),
                   index=np.asarray(cols["index"], dtype=np.int64), **num,
                   flipped=np.asarray(cols["flipped"], dtype=bool),
                   iterations=np.asarray(cols["iterations"], dtype=np.int64),
                   converged=np.asarray(cols["converged"], dtype=bool), theta_sd=theta_sd, thickness=thickness,
                   skipped=skipped, relabelled=[int(i) for i in data.get("relabelled", [])],
                   n_input=int(summary.get("strands", n + len(skipped))))


def read_fit_report(path):
    from lashgen.fileio import read_json

    return fit_from_report(read_json(path, what="fit report"), source=str(path))
