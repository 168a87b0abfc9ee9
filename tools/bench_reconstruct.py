"""Stage timings, peak memory and scores of ``lashgen reconstruct`` on a capture.

    python tools/bench_reconstruct.py CAPTURE_DIR [--masks truth|builtin|DIR] [--views-curve] [--out R.json]
    python tools/bench_reconstruct.py --synthetic 2048x1536 --work /tmp/synth [--views-curve]

``--synthetic WxH`` first writes a renderer-free capture of the default eye's whole lash
set (every lash of ``sample_lashes(default_params(), default_eye(), --seed)``) seen by
the capture12 rig at WxH (maps and photos drawn from the true strands: exact Gaussian
line profiles, no occlusion, no defocus), for timing the native resolution when no
rendered native capture is at hand. Wall time per stage (seconds), the process's CPU time
(user + system, both cores) and its peak resident memory (ru_maxrss) are reported;
``--regrow cloud.npz --set '{"cone_3d_deg": 27}' ...`` reruns 3D growing and filters on
a saved cloud with changed settings. ``--views-curve`` repeats the run on 2 and 4 of the views (seed Fig. 13). ``--semantic``
fits the semantic model (``lashgen fit-model``) to the reconstructed and to the true strands
and compares lash count, mean length and mean curvature per lid.
"""

import argparse
import json
import resource
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

SUBSETS = {2: ["cam05", "cam06"], 4: ["cam01", "cam02", "cam09", "cam10"]}


def run(capture, masks, views, settings, keep=False):
    from lashgen.capture.format import Capture
    from lashgen.model import read_strands
    from lashgen.reconstruct.pipeline import run_reconstruction
    from lashgen.reconstruct.score import score_strands, summary_line

    r0 = resource.getrusage(resource.RUSAGE_SELF)
    t0 = time.time()
    strands, report, _ = run_reconstruction(capture, masks=masks, views=views, settings=settings)
    r1 = resource.getrusage(resource.RUSAGE_SELF)
    row = {"views": len(report["views"]), "masks": report["masks"], "wall_s": round(time.time() - t0, 2),
           "cpu_s": round(r1.ru_utime + r1.ru_stime - r0.ru_utime - r0.ru_stime, 2),
           "peak_rss_gib": round(r1.ru_maxrss / 2 ** 20, 3),
           "stages_wall_s": {k: round(v["seconds"], 2) for k, v in report["stages"].items()},
           "stages_cpu_s": {k: round(v["cpu_seconds"], 2) for k, v in report["stages"].items()},
           "counts": {k: {a: b for a, b in v.items() if a not in ("seconds", "cpu_seconds", "per_view")}
                      for k, v in report["stages"].items()}}
    cap = Capture.read(capture)
    if cap.truth_path is not None:
        row["scores"] = score_strands(strands, read_strands(cap.truth_path))
        row["summary"] = summary_line(row["scores"])
    if keep:
        row["strands"] = strands
    return row


def probe(capture, masks, view, settings):
    """CPU seconds of the per-view stages on one view (maps and orientation of every view,
    2D growing and matching of ``view`` against all others) and the peak memory: the
    per-view cost of a capture too slow to run whole here."""
    import cv2
    import numpy as np

    from lashgen.capture.format import Capture
    from lashgen.reconstruct import grow2d, maps as maps_mod, match3d
    from lashgen.reconstruct.pipeline import load_eye_areas

    cap = Capture.read(capture)
    areas = load_eye_areas(cap)
    anchors = np.concatenate([areas[lid].vertices for lid in ("upper", "lower")])
    views = cap.views if masks != "builtin" else cap.load_views(repeats=False)
    c = time.process_time()
    vm, _ = maps_mod.probability_maps(cap, views, masks, anchors=anchors, settings=settings)
    row = {"views": len(vm), "maps_all_views_cpu_s": round(time.process_time() - c, 2)}
    i = [m.name for m in vm].index(view)
    c = time.process_time()
    l2, counts = grow2d.grow_lashes_2d(vm[i], settings, index=i)
    row["grow2d_one_view_cpu_s"] = round(time.process_time() - c, 2)
    c = time.process_time()
    dil = [cv2.dilate(m.prob, np.ones((5, 5), np.uint8)) for m in vm]
    cloud, mc = match3d.match_view(i, vm, l2, match3d.depth_range(vm[i].camera, anchors, settings.roi_margin_mm),
                                   settings, dilated=dil)
    row["match_one_view_cpu_s"] = round(time.process_time() - c, 2)
    row.update(lashes_2d=counts["kept"], segments=mc["segments"], points=mc["matched"],
               peak_rss_gib=round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2 ** 20, 3))
    return row


def regrow(capture, cloud_file, spec):
    """3D growing and filters rerun on a saved cloud (``--debug`` writes cloud.npz) with
    the settings changed by ``spec`` (a JSON object of fields); truth masks for the end
    growing. Returns the scores' summary line."""
    from dataclasses import replace

    import numpy as np

    from lashgen.capture.format import Capture
    from lashgen.model import Strand, Strands, read_strands
    from lashgen.reconstruct import filters, grow3d, maps as maps_mod
    from lashgen.reconstruct.match3d import PointCloud
    from lashgen.reconstruct.pipeline import load_eye_areas
    from lashgen.reconstruct.settings import ReconstructSettings
    from lashgen.reconstruct.score import score_strands, summary_line

    cap = Capture.read(capture)
    z = np.load(cloud_file)
    cloud = PointCloud(z["points"], z["directions"], z["score"], z["view"], z["confidence"])
    s = replace(ReconstructSettings(), **json.loads(spec))
    areas = load_eye_areas(cap)
    anchors = np.concatenate([areas[lid].vertices for lid in ("upper", "lower")])
    vm, _ = maps_mod.probability_maps(cap, cap.views, "truth", anchors=anchors, settings=s)
    raw, _ = grow3d.grow_lashes_3d(cloud.subset(cloud.confidence >= s.min_confidence), s)
    ln, lids, _ = filters.apply_filters(raw, areas, vm, s)
    strands = Strands([Strand(lid, filters.resample(x, s.output_spacing_mm)) for x, lid in zip(ln, lids)])
    return summary_line(score_strands(strands, read_strands(cap.truth_path)))


def semantic(capture, strands, work):
    """fit-model on the reconstructed and the true strands: per lid count, mean length and
    mean curvature of the fitted lashes, and the relative differences
    (tools/semantic_compare.py)."""
    from lashgen.capture.format import Capture
    from lashgen.model import write_strands

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import semantic_compare

    cap = Capture.read(capture)
    work = Path(work)
    work.mkdir(parents=True, exist_ok=True)
    write_strands(strands, work / "recon.json")
    eye = cap.path(cap.eye_registered)
    reports = [semantic_compare.fit_model(src, eye, work / f"{name}.params.json")
               for name, src in (("recon", work / "recon.json"), ("truth", cap.path(cap.strands)))]
    return semantic_compare.compare(*reports)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("capture", nargs="?")
    ap.add_argument("--masks", default="truth")
    ap.add_argument("--synthetic", help="WIDTHxHEIGHT: write a renderer-free capture first (see the docstring)")
    ap.add_argument("--work", default="/tmp/bench_reconstruct", help="folder of the synthetic capture")
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--settings")
    ap.add_argument("--views-curve", action="store_true")
    ap.add_argument("--semantic", action="store_true")
    ap.add_argument("--probe-view", help="only time the per-view stages on this view (see probe())")
    ap.add_argument("--regrow", help="cloud.npz of a --debug run: rerun 3D growing and filters on it (see regrow())")
    ap.add_argument("--set", nargs="*", default=["{}"], help="with --regrow: JSON objects of changed settings")
    ap.add_argument("--out")
    a = ap.parse_args()
    from lashgen.reconstruct.settings import ReconstructSettings

    settings = ReconstructSettings.load(a.settings)
    capture = a.capture
    if a.synthetic:
        from lashgen.reconstruct.synthetic import write_capture
        from lashgen.render.rigs import load_rig

        w, h = (int(x) for x in a.synthetic.lower().split("x"))
        t = time.time()
        write_capture(a.work, load_rig("capture12").cameras_at(w, h), n_lashes=None, seed=a.seed)
        print(f"synthetic capture {w}x{h} -> {a.work} ({time.time() - t:.0f} s)", file=sys.stderr)
        capture = a.work
    if capture is None:
        ap.error("give a capture folder or --synthetic")
    if a.regrow:
        for spec in a.set:
            print(f"{spec}: {regrow(capture, a.regrow, spec)}", flush=True)
        return
    if a.probe_view:
        row = probe(capture, a.masks, a.probe_view, settings)
        print(json.dumps(row), flush=True)
        if a.out:
            from lashgen.fileio import write_json

            write_json(a.out, {"capture": str(capture), "synthetic": a.synthetic, "probe": row})
        return
    rows = [run(capture, a.masks, None, settings, keep=a.semantic)]
    sem = None
    if a.semantic:
        sem = semantic(capture, rows[0].pop("strands"), Path(a.out or "/tmp/bench_reconstruct.json").with_suffix(""))
        rows[0]["semantic"] = sem
    print(json.dumps(rows[-1]), flush=True)
    if a.views_curve:
        for n, names in SUBSETS.items():
            rows.append(run(capture, a.masks, names, settings))
            print(json.dumps(rows[-1]), flush=True)
    if a.out:
        from lashgen.fileio import write_json

        write_json(a.out, {"capture": str(capture), "synthetic": a.synthetic, "runs": rows})
    for r in rows:
        print(f"{r['views']:>2} views, {r['masks']}: wall {r['wall_s']} s, cpu {r['cpu_s']} s, "
              f"peak {r['peak_rss_gib']} GiB; {r.get('summary', '')}", file=sys.stderr)


if __name__ == "__main__":
    main()
