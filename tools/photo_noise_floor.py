"""Monte Carlo noise floor of a synthetic capture's photos: re-render every view of the
capture with another render seed and compare it with the stored photo over the pixels the
appearance fit uses (|a - b| / sqrt(2), per view). The fit's residual can never go below
this floor combined with the fit renderer's own (docs/fit-appearance.md).

    python tools/photo_noise_floor.py CAPTURE_DIR
"""

import json
import sys

import numpy as np


def main():
    from lashgen.capture import capture_individual, capture_look
    from lashgen.fit.appearance import _strand_points
    from lashgen.fit.inpaint import lash_mask
    from lashgen.model import read_strands
    from lashgen.render.backend import mitsuba
    from lashgen.render.image import read_exr
    from lashgen.render.rigs import load_rig
    from lashgen.render.scene import build_scene

    mi = mitsuba()
    cap = sys.argv[1]
    cj = json.load(open(f"{cap}/capture.json"))
    _, region, lashes = capture_individual(cj["seed"])
    rig = load_rig(cj["rig"])
    w, h = cj["views"][0]["width"], cj["views"][0]["height"]
    cams = rig.cameras_at(w, h, names=[v["name"] for v in cj["views"]])
    scene, _ = build_scene(mi, region, lashes, cams, rig.lights, capture_look(cj["seed"], cj["lash_model"]),
                           spp=cj["spp"], target=rig.target)
    points = _strand_points(read_strands(f"{cap}/strands.json"), "strands.json")
    floors = {}
    for i, cam in enumerate(cams):
        photo = read_exr(f"{cap}/views/{cam.name}.exr")["RGB"]
        again = np.asarray(mi.render(scene, sensor=i, spp=cj["spp"], seed=777 + i), np.float32) * cj["exposure_scale"]
        near = lash_mask(cam, points, radius_mm=0.08, extra_px=2) > 0
        floors[cam.name] = float(np.abs(photo - again)[near].mean() / np.sqrt(2))
        print(f"{cam.name}: photo noise floor {floors[cam.name]:.4f}", flush=True)
    print(json.dumps({"photo_noise_floor": floors, "mean": float(np.mean(list(floors.values())))}))


if __name__ == "__main__":
    main()
