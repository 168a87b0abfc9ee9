"""Reconstruction against the number of views (the seed's Fig. 13), with and without the
cross-view support check, and the figure of it.

    python tools/bench_view_count.py CAPTURE_DIR --json docs/results/reconstruct_views_NAME.json
    python tools/bench_view_count.py --figure docs/figures/reconstruct_views.png RESULT.json ...

The views are capture12's subsets of the benchmarks before (2: cam05 cam06; 4: cam01 cam02
cam09 cam10; 12: all), with the capture's truth mattes and, at 12 views, the built-in
segmenter too. Scores at (0.2 mm, 20 deg) against the capture's true strands.
"""

import argparse
import json
from pathlib import Path
import sys
import time

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

SUBSETS = {2: ["cam05", "cam06"], 4: ["cam01", "cam02", "cam09", "cam10"], 12: None}


def measure(capture, runs):
    from lashgen.capture.format import Capture
    from lashgen.model import read_strands
    from lashgen.reconstruct.pipeline import run_reconstruction
    from lashgen.reconstruct.score import score_strands
    from lashgen.reconstruct.settings import ReconstructSettings

    truth = read_strands(Capture.read(capture).truth_path)
    rows = []
    for masks, n in runs:
        for support in (0, ReconstructSettings().min_view_support):
            t = time.time()
            strands, _, _ = run_reconstruction(capture, masks=masks, views=SUBSETS[n],
                                               settings=ReconstructSettings(min_view_support=support))
            sc = score_strands(strands, truth)
            o = sc["thresholds"]["0.2mm_20deg"]["overall"]
            rows.append({"masks": masks, "views": n, "min_view_support": support, "precision": round(o["precision"], 3),
                         "recall": round(o["recall"], 3), "f1": round(o["f1"], 3), "lashes": len(strands),
                         "truth_lashes": len(truth), "recovery": round(sc["lash_recovery"], 3),
                         "seconds": round(time.time() - t, 1)})
            print(json.dumps(rows[-1]), flush=True)
    return rows


def figure(results, path):
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9, 3.4), layout="constrained")
    axes = fig.subplots(1, 2)
    for res, colour in zip(results, ("tab:blue", "tab:orange", "tab:green", "tab:purple")):
        for support, style, marker in ((0, "--", "s"), (1, "-", "o")):
            rows = sorted((r for r in res["runs"] if r["masks"] == "truth" and r["min_view_support"] == support),
                          key=lambda r: r["views"])
            label = f"{res['name']}, {'cross-view check' if support else 'no check'}"
            for ax, key in zip(axes, ("precision", "f1")):
                ax.plot([r["views"] for r in rows], [r[key] for r in rows], style, marker=marker, color=colour,
                        mfc="white" if support == 0 else colour, label=label)
    for ax, key in zip(axes, ("precision", "F1")):
        ax.set_xlabel("views")
        ax.set_ylabel(f"{key} at (0.2 mm, 20 deg)")
        ax.set_xticks([2, 4, 12])
        ax.set_ylim(0, 1)
        ax.grid(alpha=0.3)
    axes[1].legend(fontsize=7)
    fig.savefig(path, dpi=110)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("inputs", nargs="+", help="a capture folder, or with --figure the result files")
    ap.add_argument("--json", help="result file to write")
    ap.add_argument("--name", help="what the capture is, for the figure's legend")
    ap.add_argument("--figure", help="write the figure of the given result files here")
    ap.add_argument("--no-builtin", action="store_true", help="skip the built-in segmenter's 12-view run")
    a = ap.parse_args()
    if a.figure:
        figure([json.loads(Path(p).read_text()) for p in a.inputs], a.figure)
        return
    capture = a.inputs[0]
    runs = [("truth", n) for n in SUBSETS] + ([] if a.no_builtin else [("builtin", 12)])
    result = {"name": a.name or Path(capture).name, "capture": capture,
              "command": "python tools/bench_view_count.py " + " ".join(sys.argv[1:]), "runs": measure(capture, runs)}
    if a.json:
        from lashgen.fileio import write_json

        write_json(a.json, result)


if __name__ == "__main__":
    main()
