"""Second shots for an existing synthetic capture, and its photos' Monte Carlo noise floor.

Re-renders every view of a capture made by ``lashgen capture`` (default person and eye of
its seed) with another render seed, writes views/<cam>.repeat.exr and records them in
capture.json as ``image_repeat`` (what ``lashgen capture --repeats`` does at capture time),
then prints per view the photos' noise floor |photo - repeat| / sqrt(2) over the pixels the
appearance fit uses. fit-appearance combines it with its renderer's floor
(docs/fit-appearance.md).

    python tools/photo_noise_floor.py CAPTURE_DIR
"""

import json
import sys
from pathlib import Path

import numpy as np


def main():
    from lashgen.capture.run import capture_hairs, capture_individual, capture_look, write_repeats
    from lashgen.fileio import write_json
    from lashgen.appearance.fit import AppearanceSettings, strand_points, fit_pixel_mask
    from lashgen.model import read_strands
    from lashgen.render.backend import mitsuba
    from lashgen.image import read_exr
    from lashgen.render.rigs import load_rig
    from lashgen.render.scene import build_scene

    mi = mitsuba()
    cap = Path(sys.argv[1])
    cj = json.loads((cap / "capture.json").read_text())
    _, region, lashes = capture_individual(cj["seed"])
    rig = load_rig(cj["rig"])
    w, h = cj["views"][0]["width"], cj["views"][0]["height"]
    cams = rig.cameras_at(w, h, names=[v["name"] for v in cj["views"]])
    # the capture's brows and vellus hair, when it has them (the same views cull them the same)
    has_hair = "skin_hair" in json.loads((cap / "truth.json").read_text())
    hairs = capture_hairs(cj["seed"], region, lashes, cams)[1] if has_hair else None
    scene, _ = build_scene(mi, region, lashes, cams, rig.lights, capture_look(cj["seed"], cj["lash_model"]),
                           spp=cj["spp"], target=rig.target, skin_hairs=hairs)
    write_repeats(mi, scene, cj["views"], spp=cj["spp"], seed=cj["seed"], scale=cj["exposure_scale"], out=cap,
                  quiet=False)
    write_json(cap / "capture.json", cj)
    points = strand_points(read_strands(cap / "strands.json"), "strands.json")
    floors = {}
    for cam, row in zip(cams, cj["views"]):
        photo = read_exr(cap / row["image_linear"])["RGB"]
        again = read_exr(cap / row["image_repeat"])["RGB"]
        near = fit_pixel_mask(cam, points, AppearanceSettings())
        floors[cam.name] = float(np.abs(photo - again)[near].mean() / np.sqrt(2))
        print(f"{cam.name}: photo noise floor {floors[cam.name]:.4f}", flush=True)
    print(json.dumps({"photo_noise_floor": floors, "mean": float(np.mean(list(floors.values())))}))


if __name__ == "__main__":
    main()
