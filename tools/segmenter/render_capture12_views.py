"""Held-out segmenter data from the capture12 rig: one synthetic person seen by the rig's
cameras at the rig's resolution, written as a lashgen synth folder (images, mattes, labels,
manifest) so that ``lashgen eval-segmenter`` reads it like any other dataset.

Sample k is view ``--views[k]`` of the person drawn by ``lashgen synth``'s sampler from
(--seed, 0) with the capture12 lights (unrotated); only the camera is replaced by the rig's.

    python tools/segmenter/render_capture12_views.py --out DIR --views cam00 cam04 cam08 \
        --width 2048 --height 1536 --spp 8 --label-samples 8 --seed 7
"""

import argparse
import copy
from dataclasses import replace
from pathlib import Path
import sys
import time

from lashgen.render.rigs import load_rig
from lashgen.synth import manifest
from lashgen.synth.config import validate
from lashgen.synth.sample import draw_spec, render_spec


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--views", nargs="+", default=["cam00", "cam04", "cam08"])
    ap.add_argument("--width", type=int, default=2048)
    ap.add_argument("--height", type=int, default=1536)
    ap.add_argument("--spp", type=int, default=8)
    ap.add_argument("--label-samples", type=int, default=8)
    ap.add_argument("--seed", type=int, default=7)
    a = ap.parse_args(argv)
    cfg = validate({"image": {"width": a.width, "height": a.height, "spp": a.spp, "label_samples": a.label_samples},
                    "lighting": {"rig": "capture12", "yaw": [0.0, 0.0], "pitch": [0.0, 0.0]}})
    rig = load_rig("capture12")
    cams = {c.name: c for c in rig.cameras_at(a.width, a.height)}
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    done = {int(r["index"]) for r in manifest.read_rows(out)[0]}
    base = draw_spec(cfg, a.seed, 0)
    for k, name in enumerate(a.views):
        if k in done:
            continue
        if name not in cams:
            sys.exit(f"--views: {name} is not a capture12 camera ({', '.join(cams)})")
        spec = replace(copy.deepcopy(base), index=k, camera=cams[name].to_dict())
        t0 = time.time()
        row = render_spec(spec, cfg, out)
        manifest.append_row(out, row)
        print(f"{name}: {time.time() - t0:.0f} s", file=sys.stderr)


if __name__ == "__main__":
    main()
