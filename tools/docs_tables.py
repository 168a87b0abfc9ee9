"""The docs' measured tables, rendered from the result files the benchmarks write.

A doc holds a table between two markers, ``<!-- table: NAME -->`` and ``<!-- /table -->``;
NAME's renderer below turns its result file(s) under docs/results/ into the Markdown table.

    python tools/docs_tables.py            # rewrite every marked table from docs/results
    python tools/docs_tables.py --check    # exit 1 if a doc's table differs from its results
    python tools/docs_tables.py candidate --label NAME --data TEXT --crops TEXT \\
        --record MODEL.json --eval EVAL.json --out docs/results/segmenter_heldout_NAME.json

``candidate`` joins a trained model's record (train-segmenter's MODEL.json) and its held-out
scores (eval-segmenter --json) into one result file of the segmenter candidates' table.
"""

import argparse
import json
from pathlib import Path
import re
import sys

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results"
MARKER = re.compile(r"(<!-- table: (\w+) -->\n)(.*?)(<!-- /table -->)", re.S)


def _load(name):
    return json.loads((RESULTS / name).read_text())


def edit_session():
    d = _load("edit_session.json")
    k = d["kill"]
    rows = [("edits, previews", f"{d['edits']} edits ({d['refused_edits']} refused) and {d['previews'] + 1} previews "
                                f"({d['previews']} timed + the one after the kill) at {d['preview_size']}"),
            ("time", f"{d['seconds']:.0f} s in all"),
            ("time to the first preview image", f"{d['preview_seconds_median']:.2f} s median"),
            ("server memory after the warm-up", "{} -> {} MiB ({:.3f}x)".format(*d["server_mib_after_warmup"],
                                                                              d["server_ratio"])),
            ("preview worker memory", "{} -> {} MiB ({:.3f}x)".format(*d["worker_mib_after_warmup"], d["worker_ratio"])),
            ("restarted worker memory", "{} -> {} MiB ({:.3f}x)".format(*d["restarted_worker_mib"],
                                                                      d["restarted_worker_ratio"])),
            ("memory flat within 10 %", "yes" if d["flat_within_10_percent"] else "no"),
            (f"worker SIGKILLed mid-render at edit {k['edit']}",
             f"a new worker's preview of the newest version ({k['preview_version']}) arrived "
             f"{k['seconds_to_next_preview']:.1f} s later" if k["new_worker"] else "no new worker"),
            ("processes left after the editor stopped", str(d["processes_left_after_stop"]))]
    return ["| measure | result |", "|---|---|"] + [f"| {a} | {b} |" for a, b in rows]


def segmenter_candidates():
    """One row per docs/results/segmenter_heldout_*.json that names its training (candidate)."""
    rows = []
    for path in sorted(RESULTS.glob("segmenter_heldout_*.json")):
        d = json.loads(path.read_text())
        if "steps" not in d:
            continue
        sets = d["sets"]
        name = f"**{d['label']}**" if d.get("shipped") else d["label"]
        steps = f"{d['steps']:,}".replace(",", " ")
        rows.append((d.get("order", 99), f"| {name} | {d['data']} | {d['crops']} | {steps}"
                     f" | {d['best_held_out_loss']:.3f} | {sets['heldout_studio640_now']['iou']:.3f}"
                     f" | {sets['heldout_studio640_all']['iou']:.3f} |"))
    head = ["| model | data | crops | steps | best held-out loss | studio640 (now) | studio640, full defaults |",
            "|---|---|---|---:|---:|---:|---:|"]
    return head + [r for _, r in sorted(rows)]


def reconstruct_views():
    """docs/results/reconstruct_views_*.json (tools/bench_view_count.py): P / R / F1 by views,
    without and with the cross-view support check."""
    rows = ["| capture | masks | views | no check: P / R / F1 | cross-view check: P / R / F1 | lashes (truth) |",
            "|---|---|---|---|---|---|"]
    for path in sorted(RESULTS.glob("reconstruct_views_*.json")):
        d = json.loads(path.read_text())
        runs = {(r["masks"], r["views"], r["min_view_support"] > 0): r for r in d["runs"]}
        for (masks, views, check), r in sorted(runs.items(), key=lambda kv: (kv[0][0] != "truth", kv[0][1])):
            if check:
                continue
            c = runs.get((masks, views, True))
            prf = "{precision:.3f} / {recall:.3f} / {f1:.3f}"
            rows.append(f"| {d['name']} | {masks} | {views} | {prf.format(**r)} | "
                        f"{'—' if c is None else '**' + prf.format(**c) + '**'} | "
                        f"{r['lashes']} -> {'—' if c is None else c['lashes']} ({r['truth_lashes']}) |")
    return rows


def study():
    """docs/results/study_*.json (a closed-loop study's report.json): the per-person targets,
    the stage losses and the cost, one block of rows per study."""
    rows = ["| study | lid | count within 15 % | length within 10 % | curvature within 20 % | median count / length / "
            "curvature error | profiles recovered (of those counted) |", "|---|---|---|---|---|---|---|"]
    for path in sorted(RESULTS.glob("study_*.json")):
        d = json.loads(path.read_text())
        if "targets" not in d:
            continue
        s = d["settings"]
        name = (f"{d['finished']} people, {s['resolution'][0]}x{s['resolution'][1]}, {s['views']} views, "
                f"{s['masks']} masks, fit at {s['fit_scale']:g}")
        for lid, t in d["targets"].items():
            statuses = [e["status"] for e in d["prior"][lid].values()]
            counted = statuses.count("recovered") + statuses.count("missed")
            errs = " / ".join("—" if t[q]["median_error"] is None else f"{t[q]['median_error']:+.1%}"
                              for q in ("count", "length", "curvature"))
            rows.append(f"| {name} | {lid} | {t['count']['met']} / {t['count']['of']} | "
                        f"{t['length']['met']} / {t['length']['of']} | {t['curvature']['met']} / "
                        f"{t['curvature']['of']} | {errs} | {statuses.count('recovered')} / {counted} |")
    return rows


def study_cost():
    rows = ["| study | capture | reconstruct | appearance | model | a person |", "|---|---|---|---|---|---|"]
    for path in sorted(RESULTS.glob("study_*.json")):
        d = json.loads(path.read_text())
        c, s = d["cost"], d["settings"]
        cell = lambda k: "—" if c[k]["median_s"] is None else f"{c[k]['median_s'] / 60:.1f} min"  # noqa: E731
        rows.append(f"| {s['resolution'][0]}x{s['resolution'][1]}, {s['spp']} spp, fit at {s['fit_scale']:g} | "
                    f"{cell('capture')} | {cell('reconstruct')} | {cell('appearance')} | {cell('model')} | "
                    f"{cell('person')} |")
    return rows


TABLES = {"edit_session": edit_session, "segmenter_candidates": segmenter_candidates,
          "reconstruct_views": reconstruct_views, "study": study, "study_cost": study_cost}


def render(text):
    """A doc's text with every marked table rendered anew."""
    def one(m):
        if m.group(2) not in TABLES:
            raise SystemExit(f"no renderer for table {m.group(2)!r}")
        return m.group(1) + "\n".join(TABLES[m.group(2)]()) + "\n" + m.group(4)
    return MARKER.sub(one, text)


def docs():
    return sorted((ROOT / "docs").glob("*.md")) + [ROOT / "README.md"]


def candidate(a):
    record, scores = json.loads(Path(a.record).read_text()), json.loads(Path(a.eval).read_text())
    if "sets" not in scores:  # eval-segmenter's own --json: {folder: scores, ..., "all": scores}
        scores = {"sets": {Path(k).name: v.get("summary", v) for k, v in scores.items()}}
    out = {"label": a.label, "data": a.data, "crops": a.crops, "steps": len(record.get("step_losses", [])),
           "best_held_out_loss": record["best_held_out_loss"], "minutes": record["minutes"],
           "shipped": a.shipped, "order": a.order, "sets": scores["sets"]}
    Path(a.out).write_text(json.dumps(out, indent=1) + "\n")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="exit 1 where a doc's table differs from its results")
    sub = ap.add_subparsers(dest="command")
    c = sub.add_parser("candidate", help="a segmenter candidate's result file")
    for name in ("label", "data", "crops", "record", "eval", "out"):
        c.add_argument(f"--{name}", required=True)
    c.add_argument("--shipped", action="store_true")
    c.add_argument("--order", type=int, default=99, help="row of the table")
    a = ap.parse_args()
    if a.command == "candidate":
        return candidate(a)
    stale = []
    for path in docs():
        text = path.read_text()
        new = render(text)
        if new != text:
            stale.append(path.relative_to(ROOT))
            if not a.check:
                path.write_text(new)
    if a.check and stale:
        print("tables out of date (run python tools/docs_tables.py): " + ", ".join(map(str, stale)), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
