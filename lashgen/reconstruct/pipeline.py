"""``lashgen reconstruct``: a multi-view capture -> 3D lash strands (seed 3.3-3.5).

Stages: probability maps (maps.py) -> orientation maps (orientation.py) -> 2D growing
(grow2d.py) -> 3D segment matching and confidence (match3d.py) -> 3D growing
(grow3d.py) -> filters (filters.py). Writes a strands file v1 (root -> tip, eyelid per
lash) and ``<out stem>.report.json`` (per-stage counts and timings, the mask source, and
the scores against the capture's truth when it has one)."""

import json
import sys
import time
from pathlib import Path

import numpy as np

from lashgen.capture.format import Capture
from lashgen.errors import LashgenError
from lashgen.fileio import atomic_write_text, check_output_path, output_lock
from lashgen.progress import Bar
from lashgen.reconstruct import filters, grow2d, grow3d, maps as maps_mod, match3d
from lashgen.reconstruct.settings import ReconstructSettings


class Progress:
    """A progress bar per stage (lashgen.progress.Bar), and each stage's wall and CPU seconds."""

    def __init__(self, quiet=False):
        self.quiet = quiet
        self.bar = None

    def start(self, stage):
        self.c0 = time.process_time()
        self.bar = Bar(f"{stage:<14}", 1, unit="it", quiet=self.quiet)
        self.bar.update(0, force=True)

    def __call__(self, i, n):
        self.bar.total = n
        self.bar.update(i)

    def done(self):
        """Wall seconds of the stage (its CPU seconds, both cores, in ``cpu``)."""
        self.bar.close()
        self.cpu = time.process_time() - self.c0
        return self.bar.elapsed()


def report_path(out):
    out = Path(out)
    return out.with_name(out.stem + ".report.json")


def load_eye_areas(cap, eye=None):
    """The implantation areas {"upper", "lower"} of the capture's registered eye (or of
    ``eye``, a --eye value)."""
    from lashgen.eye import load_eye

    spec = eye if eye is not None else (cap.path(cap.eye_registered) if cap.eye_registered else None)
    if spec is None:
        raise LashgenError(f"{cap.file}: eye_registered: missing (the reconstruction needs the registered eye's "
                           f"implantation areas; give --eye)")
    region = load_eye(spec)
    if not region.implantation or set(region.implantation) != {"upper", "lower"}:
        raise LashgenError(f"{spec}: the eye has no implantation areas for both lids")
    return region.implantation


def check_views(cap, names):
    views = cap.select(names)
    if len(views) < 2:
        raise LashgenError(f"{cap.file}: reconstruction needs at least two views (got {len(views)})")
    for v in views:
        has = (v.linear_file and cap.path(v.linear_file).exists()) or (v.image_file and cap.path(v.image_file).exists())
        if not has:
            raise LashgenError(f"{cap.file}: view {v.name}: image not found "
                               f"({v.linear_file or v.image_file or 'no image field'})")
    return views


def run_reconstruction(capture_dir, *, masks="builtin", views=None, settings=None, eye=None, progress=None,
                       need_photos=None):
    """The reconstruction of a capture. Returns (strands (model.Strands), report dict,
    intermediate results for debugging)."""
    from lashgen.model import Strand, Strands

    s = settings or ReconstructSettings()
    prog = progress or Progress(quiet=True)
    cap = Capture.read(capture_dir)
    selected = check_views(cap, views)
    areas = load_eye_areas(cap, eye)
    anchors = np.concatenate([areas[lid].vertices for lid in ("upper", "lower")])
    if masks not in maps_mod.MASK_SOURCES and not Path(masks).is_dir():
        raise LashgenError(f"{masks}: --masks must be builtin, truth or a folder of <view>.png maps")
    maps_mod.check_masks(cap, selected, masks)
    report = {"capture": str(capture_dir), "views": [v.name for v in selected], "settings": s.to_dict(),
              "stages": {}}
    t_all = time.time()

    # 1-2: probability and orientation maps
    prog.start("maps")
    need = masks == "builtin" if need_photos is None else need_photos
    loaded = [cap.load_view(v, repeats=False) if need else v for v in selected]
    vmaps, source = maps_mod.probability_maps(cap, loaded, masks, anchors=anchors, settings=s, progress=prog,
                                              checked=True)
    report["masks"] = source
    report["stages"]["maps"] = {"seconds": prog.done(), "cpu_seconds": prog.cpu,
                                "roi_pixels": int(sum(m.prob.size for m in vmaps)),
                                "image_pixels": int(sum(v.camera.width * v.camera.height for v in selected))}

    # 3: 2D growing
    prog.start("grow2d")
    lashes2d, c2 = [], []
    for i, m in enumerate(vmaps):
        l2, c = grow2d.grow_lashes_2d(m, s, index=i)
        lashes2d.append(l2)
        c2.append(c)
        prog(i + 1, len(vmaps))
    report["stages"]["grow2d"] = {"seconds": prog.done(), "cpu_seconds": prog.cpu,
                                  "lashes_2d": int(sum(c["kept"] for c in c2)),
                                  "per_view": c2}

    # 4: 3D segment matching, confidence
    prog.start("match3d")
    import cv2

    dil = [cv2.dilate(m.prob, np.ones((5, 5), np.uint8)) for m in vmaps]
    clouds, c4 = [], []
    for i in range(len(vmaps)):
        zr = match3d.depth_range(vmaps[i].camera, anchors, s.roi_margin_mm)
        cl, c = match3d.match_view(i, vmaps, lashes2d[i], zr, s, dilated=dil)
        clouds.append(cl)
        c4.append(c)
        prog(i + 1, len(vmaps))
    cloud = match3d.PointCloud.concat(clouds)
    del dil
    matched = len(cloud)
    if s.min_view_support > 0 and len(vmaps) > 1:
        # the tolerances in mm, and at least a few pixels where the views are coarse
        px = float(np.median([v.camera.mm_per_px(np.linalg.norm(anchors.mean(0) - v.camera.origin))
                              for v in vmaps]))
        support = match3d.cross_view_support(cloud, radius=max(s.support_radius_mm, s.support_radius_px * px),
                                             offset=max(s.support_offset_mm, s.support_offset_px * px))
        cloud = cloud.subset(support >= min(s.min_view_support, len(vmaps) - 1))
    cloud.confidence = match3d.confidence(cloud.points, cloud.directions, k=s.confidence_k)
    raw_cloud = cloud
    cloud = cloud.subset(cloud.confidence >= s.min_confidence)
    report["stages"]["match3d"] = {"seconds": prog.done(), "cpu_seconds": prog.cpu,
                                   "segments": int(sum(c["segments"] for c in c4)),
                                   "points_matched": matched, "points": len(raw_cloud),
                                   "points_confident": len(cloud)}

    # 5: 3D growing
    prog.start("grow3d")
    raw, c5 = grow3d.grow_lashes_3d(cloud, s, progress=prog)
    report["stages"]["grow3d"] = {"seconds": prog.done(), "cpu_seconds": prog.cpu, **c5}

    # 6: filters
    prog.start("filters")
    lines, lids, counts = filters.apply_filters(raw, areas, vmaps, s)
    strands = Strands([Strand(lid, filters.resample(ln, s.output_spacing_mm)) for ln, lid in zip(lines, lids)])
    counts["lashes"] = len(strands)
    counts["upper"] = len(strands.by_lid("upper"))
    counts["lower"] = len(strands.by_lid("lower"))
    prog(1, 1)
    report["stages"]["filters"] = {"seconds": prog.done(), "cpu_seconds": prog.cpu, **counts}
    report["seconds"] = time.time() - t_all
    report["cpu_seconds"] = sum(v["cpu_seconds"] for v in report["stages"].values())
    debug = {"maps": vmaps, "lashes2d": lashes2d, "cloud": raw_cloud, "raw": raw, "final": lines}
    return strands, report, debug


def reconstruct(capture_dir, out, *, masks="builtin", views=None, settings=None, eye=None, debug_dir=None,
                quiet=False):
    """Run the reconstruction and write ``out`` (strands) and its report, atomically."""
    out = Path(out)
    if out.suffix.lower() not in (".json", ".ply", ".obj"):
        raise LashgenError(f"{out}: --out must end in .json, .ply or .obj")
    with output_lock(check_output_path(out)):  # one run at a time writes these strands and their report
        return _reconstruct(capture_dir, out, masks=masks, views=views, settings=settings, eye=eye,
                            debug_dir=debug_dir, quiet=quiet)


def _reconstruct(capture_dir, out, *, masks, views, settings, eye, debug_dir, quiet):
    from lashgen.model import read_strands, write_strands
    from lashgen.reconstruct.score import score_strands, summary_line

    prog = Progress(quiet=quiet)
    strands, report, dbg = run_reconstruction(capture_dir, masks=masks, views=views, settings=settings, eye=eye,
                                              progress=prog, need_photos=masks == "builtin")
    cap = Capture.read(capture_dir)
    if cap.truth_path is not None:
        truth = read_strands(cap.truth_path)
        report["scores"] = score_strands(strands, truth)
        if not quiet:
            print(f"reconstruct: {summary_line(report['scores'])}", file=sys.stderr)
    if debug_dir:
        from lashgen.reconstruct.debug import write_debug

        write_debug(debug_dir, cap, dbg)
    write_strands(strands, out)
    atomic_write_text(report_path(out), json.dumps(report, indent=1) + "\n")
    if not quiet:
        print(f"reconstruct: {len(strands)} lashes -> {out} ({report['seconds']:.1f} s)", file=sys.stderr)
    return strands, report
