"""Latency of ``lashgen edit``: profile edit -> new geometry drawn, and edit -> first preview.

Starts ``python -m lashgen edit --no-browser --port 0`` (its own process, preview on, at
320x240 by default), opens the page in headless Chromium (Playwright on the system
Chromium, WebGL on SwiftShader) and, from inside the page:

- geometry: N profile edits of the default person, one after the other, each timed from
  the moment the page sends it until the new lashes are drawn (response parsed, buffers
  updated, three.js render and gl.finish()); alternately a length-mean point (same lash
  count) and a density point (the count changes, buffers are re-made). The server's own
  time (validate, sample, encode) is reported beside it.
- preview: K edits, each timed from sending until the first preview image of that edit
  is shown in the page (low spp), after the renderer has warmed up; the server start to
  first image (cold: Mitsuba import, textures, kernel compilation) is reported apart.

- preview cost: the first preview's two steps (scene build; 1-spp render and PNG) run in
  this process, timed in CPU seconds of all threads as well as wall seconds, which tells
  what they cost apart from the machine's load.

Prints medians and 90th percentiles with the machine's load average, and writes JSON.

    python tools/bench_edit.py [--edits 40] [--previews 5] [--out bench_edit.json]
"""

import argparse
import json
import os
from pathlib import Path
import re
import subprocess
import sys
import time

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

GEOMETRY_JS = """
async ({n}) => {
  const ed = window.lashEditor;
  ed.bench = true;
  const lo = ed.schema.profiles.upper.length.mean.range[0][2], hi = ed.schema.profiles.upper.length.mean.range[1][2];
  const dlo = ed.schema.profiles.upper.density.range[0][3], dhi = ed.schema.profiles.upper.density.range[1][3];
  const out = [];
  for (let i = 0; i < n; i++) {
    const before = ed.timings.length;
    const density = i % 2 === 1;
    const f = 0.3 + 0.4 * ((i >> 1) % 2);
    const body = density ? {lid: 'upper', name: 'density', index: 3, value: dlo + f * (dhi - dlo)}
                         : {lid: 'upper', name: 'length', kind: 'mean', index: 2, value: lo + f * (hi - lo)};
    ed.send('/api/edit', body);
    while (ed.timings.length === before) await new Promise((r) => setTimeout(r, 1));
    out.push({...ed.timings[ed.timings.length - 1], density});
    await new Promise((r) => setTimeout(r, 20));
  }
  return out;
}
"""

PREVIEW_JS = """
async ({k, timeout}) => {
  const ed = window.lashEditor;
  const out = [];
  const lo = ed.schema.profiles.upper.curvature.mean.range[0][1], hi = ed.schema.profiles.upper.curvature.mean.range[1][1];
  for (let i = 0; i < k; i++) {
    const before = ed.timings.length;
    const t0 = performance.now();
    ed.send('/api/edit', {lid: 'upper', name: 'curvature', kind: 'mean', index: 1, value: lo + (i % 2 ? 0.7 : 0.3) * (hi - lo)});
    while (ed.timings.length === before) await new Promise((r) => setTimeout(r, 2));
    const v = ed.state.version;
    while (!(ed.preview && ed.preview.version >= v)) {
      if (performance.now() - t0 > timeout) break;
      await new Promise((r) => setTimeout(r, 5));
    }
    out.push({ms: ed.preview && ed.preview.version >= v ? ed.preview.t - t0 : null,
              spp: ed.preview ? ed.preview.spp : null, server_s: ed.preview ? ed.preview.seconds : null});
    // let the refinement of this edit finish its first passes before the next one
    await new Promise((r) => setTimeout(r, 1500));
  }
  return out;
}
"""


def preview_cpu(size, repeats):
    """CPU seconds (all threads, ``time.process_time``) and wall seconds of the first preview
    image's two steps as the worker does them: build the scene of a new lash set, then
    render 1 spp and encode the PNG. Medians of ``repeats`` after a warm-up."""
    from lashgen.edit.preview import PASSES, _Scenes, _encode_png
    from lashgen.eye import default_eye
    from lashgen.model import default_params, sample_lashes
    from lashgen.render.backend import mitsuba

    mi = mitsuba()
    scenes = _Scenes(mi, "studio", size)
    eye = default_eye()
    scenes.add_eye(0, eye)
    params = default_params()
    mi.render(scenes.scene(0, sample_lashes(params, eye, 0)), spp=PASSES[0])
    rows = []
    for i in range(repeats):
        w0, c0 = time.perf_counter(), time.process_time()
        scene = scenes.scene(0, sample_lashes(params, eye, i + 1))
        w1, c1 = time.perf_counter(), time.process_time()
        _encode_png(np.asarray(mi.render(scene, spp=PASSES[0], seed=i)) * 3.0)
        w2, c2 = time.perf_counter(), time.process_time()
        rows.append((c1 - c0, c2 - c1, w1 - w0, w2 - w1))
    m = np.median(np.asarray(rows), axis=0)
    return {"build_cpu_s": round(float(m[0]), 3), "render_png_cpu_s": round(float(m[1]), 3),
            "build_wall_s": round(float(m[2]), 3), "render_png_wall_s": round(float(m[3]), 3),
            "spp": PASSES[0], "n": repeats}


def stats(values):
    a = np.asarray([v for v in values if v is not None], dtype=float)
    if not len(a):
        return None
    return {"median": round(float(np.median(a)), 1), "p90": round(float(np.percentile(a, 90)), 1),
            "min": round(float(a.min()), 1), "n": int(len(a))}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--edits", type=int, default=40)
    ap.add_argument("--previews", type=int, default=5)
    ap.add_argument("--preview-size", default="320x240")
    ap.add_argument("--cpu-repeats", type=int, default=6,
                    help="also time the first preview's scene build and 1-spp render in this process, "
                         "CPU and wall seconds (0: skip)")
    ap.add_argument("--out", help="write the results as JSON here")
    args = ap.parse_args(argv)
    from playwright.sync_api import sync_playwright

    from lashgen.edit.browser import launch

    load_before = os.getloadavg()
    t_start = time.time()
    proc = subprocess.Popen([sys.executable, "-m", "lashgen", "edit", "--no-browser", "--port", "0",
                             "--preview-size", args.preview_size], cwd=ROOT, stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stderr.readline()
        m = re.search(r"serving (http://\S+)", line)
        if not m:
            raise SystemExit(f"editor did not start: {line}")
        url = m.group(1)
        with sync_playwright() as p:
            browser = launch(p)
            page = browser.new_page(viewport={"width": 1400, "height": 900})
            errors = []
            page.on("console", lambda msg: errors.append(msg.text) if msg.type == "error" else None)
            page.goto(url)
            page.wait_for_function("window.lashEditor && window.lashEditor.ready", timeout=60000)
            page_ready = time.time() - t_start
            print(f"page ready after {page_ready:.1f} s; waiting for the first preview", file=sys.stderr, flush=True)
            page.wait_for_function("window.lashEditor.preview && window.lashEditor.preview.version === 0",
                                   timeout=1200000, polling=100)
            cold = time.time() - t_start
            print(f"first preview after {cold:.1f} s; timing {args.edits} edits", file=sys.stderr, flush=True)
            page.evaluate("window.lashEditor.bench = true")
            geo = page.evaluate(GEOMETRY_JS.replace("({n})", "({n})"), {"n": args.edits})
            print(f"timing {args.previews} previews", file=sys.stderr, flush=True)
            prev = page.evaluate(PREVIEW_JS, {"k": args.previews, "timeout": 60000})
            browser.close()
    finally:
        proc.terminate()
        proc.wait(timeout=10)
    size = tuple(int(x) for x in args.preview_size.split("x"))
    cpu = preview_cpu(size, args.cpu_repeats) if args.cpu_repeats else None
    load_after = os.getloadavg()
    result = {
        "machine": {"cpus": os.cpu_count(), "load_before": [round(x, 2) for x in load_before],
                    "load_after": [round(x, 2) for x in load_after]},
        "page_ready_s": round(page_ready, 2), "preview_cold_start_s": round(cold, 2),
        "geometry_ms": {"all": {k: stats([g[k] for g in geo]) for k in ("total_ms", "server_ms", "fetch_ms", "draw_ms")},
                        "length_edits": stats([g["total_ms"] for g in geo if not g["density"]]),
                        "density_edits": stats([g["total_ms"] for g in geo if g["density"]])},
        "first_preview_ms": stats([p["ms"] for p in prev]),
        "first_preview_server_s": stats([p["server_s"] for p in prev]),
        "first_preview_spp": sorted({p["spp"] for p in prev if p["spp"] is not None}),
        "first_preview_cost": cpu,
        "preview_size": args.preview_size, "console_errors": errors,
    }
    text = json.dumps(result, indent=1)
    print(text)
    if args.out:
        Path(args.out).write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
