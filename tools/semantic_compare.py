"""Semantic parameters from reconstructed strands vs from the true strands.

    python tools/semantic_compare.py RECON.params.report.json TRUTH.params.report.json
    python tools/semantic_compare.py --strands RECON.json TRUTH.json --eye EYE --work DIR

Reads two ``lashgen fit-model`` reports (``X.params.report.json``: the per-lash fit of every
strand) or, with ``--strands``, first runs ``lashgen fit-model`` on both strands files
against the registered eye ``--eye``. Prints per lid the lash count, mean length (mm) and
mean curvature (deg/mm) of both, their relative difference and whether it is within the
reconstruction targets (count 15 %, length 10 %, curvature 20 %); ``--out`` writes them
as JSON. Exit status 0 either way (a comparison, not a test).
"""

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

LIDS = ("upper", "lower")
TARGETS = {"count": 0.15, "mean_length_mm": 0.10, "mean_curvature_deg_per_mm": 0.20}


def lid_stats(report):
    """Per lid {"count", "mean_length_mm", "mean_curvature_deg_per_mm"} of a fit-model
    report (a dict)."""
    import numpy as np

    lashes = report["lashes"]
    lid = np.asarray(lashes["eyelid"])
    length = np.asarray(lashes["length"], dtype=np.float64)
    curv = np.asarray(lashes["curvature"], dtype=np.float64)
    out = {}
    for name in LIDS:
        k = lid == name
        out[name] = {"count": int(k.sum()),
                     "mean_length_mm": float(length[k].mean()) if k.any() else float("nan"),
                     "mean_curvature_deg_per_mm": float(curv[k].mean()) if k.any() else float("nan")}
    return out


def compare(recon_report, truth_report):
    """Both lids' statistics, relative differences (recon - truth) / |truth| and
    whether each is within its target."""
    r, t = lid_stats(recon_report), lid_stats(truth_report)
    rel = {lid: {k: (r[lid][k] - t[lid][k]) / abs(t[lid][k]) if t[lid][k] else float("nan") for k in TARGETS}
           for lid in LIDS}
    ok = {lid: {k: bool(abs(rel[lid][k]) <= TARGETS[k]) for k in TARGETS} for lid in LIDS}
    return {"recon": r, "truth": t, "relative_difference": rel, "within_target": ok, "targets": TARGETS}


def fit_model(strands, eye, out):
    from lashgen.cli import main as cli
    from lashgen.fileio import read_json

    if cli(["fit-model", "--strands", str(strands), "--eye", str(eye), "--out", str(out)]) != 0:
        raise SystemExit(f"fit-model failed on {strands}")
    return read_json(Path(out).with_name(Path(out).stem + ".report.json"))


def table(result):
    lines = ["| lid | count recon / truth | mean length mm recon / truth | mean curvature deg/mm recon / truth |",
             "|---|---|---|---|"]
    for lid in LIDS:
        r, t, d, ok = (result[x][lid] for x in ("recon", "truth", "relative_difference", "within_target"))
        cell = [f"{r[k]:.{p}f} / {t[k]:.{p}f} ({100 * d[k]:+.1f} %, {'met' if ok[k] else 'missed'})"
                for k, p in (("count", 0), ("mean_length_mm", 2), ("mean_curvature_deg_per_mm", 2))]
        lines.append(f"| {lid} | " + " | ".join(cell) + " |")
    return "\n".join(lines)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("recon", help="fit-model report of the reconstruction (or, with --strands, its strands file)")
    ap.add_argument("truth", help="fit-model report of the true strands (or, with --strands, truth strands)")
    ap.add_argument("--strands", action="store_true", help="the arguments are strands files: fit-model them first")
    ap.add_argument("--eye", help="with --strands: the registered eye (the capture's eye_skin.obj)")
    ap.add_argument("--work", default="/tmp/semantic_compare", help="with --strands: folder of the fits")
    ap.add_argument("--out", help="write the comparison as JSON")
    a = ap.parse_args()
    from lashgen.fileio import read_json, write_json

    if a.strands:
        if not a.eye:
            ap.error("--strands needs --eye")
        work = Path(a.work)
        work.mkdir(parents=True, exist_ok=True)
        rep = [fit_model(s, a.eye, work / f"{name}.params.json") for s, name in ((a.recon, "recon"), (a.truth, "truth"))]
    else:
        rep = [read_json(a.recon), read_json(a.truth)]
    result = compare(*rep)
    print(table(result))
    if a.out:
        write_json(a.out, result)


if __name__ == "__main__":
    main()
