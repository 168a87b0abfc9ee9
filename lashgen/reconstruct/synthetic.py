"""Synthetic inputs with known answers, without a renderer: probability maps and whole
capture folders drawn from known 3D strands (exact Gaussian line profiles, no
occlusion, no defocus). Used by the tests and by ``tools/bench_reconstruct.py``."""

import numpy as np

from lashgen.reconstruct.geometry import ViewMaps
from lashgen.reconstruct.orientation import orientation_map


def draw_map(camera, lines, *, sigma=1.0):
    """(h, w) float32 map of polylines (list of (k, 3) mm) seen by camera: 1 on the
    projected centre lines, exp(-d^2 / 2 sigma^2) at d px from them (exact distances,
    each segment over its own bounding box)."""
    img = np.zeros((camera.height, camera.width), np.float32)
    r = 4 * sigma
    for ln in lines:
        uv, z = camera.project(np.asarray(ln, dtype=np.float64))
        if (z <= 0).any():
            continue
        for a, b in zip(uv[:-1], uv[1:]):
            x0, y0 = np.floor(np.maximum(np.minimum(a, b) - r, 0)).astype(int)
            x1, y1 = np.ceil(np.minimum(np.maximum(a, b) + r, [camera.width, camera.height])).astype(int)
            if x1 <= x0 or y1 <= y0:
                continue
            gx, gy = np.meshgrid(np.arange(x0, x1) + 0.5, np.arange(y0, y1) + 0.5)
            ab = b - a
            t = np.clip(((gx - a[0]) * ab[0] + (gy - a[1]) * ab[1]) / max(ab @ ab, 1e-12), 0, 1)
            d2 = (a[0] + t * ab[0] - gx) ** 2 + (a[1] + t * ab[1] - gy) ** 2
            np.maximum(img[y0:y1, x0:x1], np.exp(-d2 / (2 * sigma * sigma)).astype(np.float32),
                       out=img[y0:y1, x0:x1])
    return img


def synthetic_maps(cameras, lines, *, settings=None, sigma=1.0):
    from lashgen.reconstruct.settings import ReconstructSettings

    s = settings or ReconstructSettings()
    out = []
    for cam in cameras:
        prob = draw_map(cam, lines, sigma=sigma)
        theta, conf, _ = orientation_map(prob, **s.gabor(cam.width))
        out.append(ViewMaps(cam.name, cam, prob, 0, 0, theta, conf, "synthetic"))
    return out


def write_capture(root, cameras, *, n_lashes=12, seed=5, sigma=2.0):
    """A synthetic capture folder without a renderer: photos (grey skin, dark lashes
    drawn from true strands of the default eye, ``n_lashes`` of them, all when None),
    16-bit truth mattes, the registered default eye, strands.json and truth.json.
    Returns the Capture and the true Strands."""
    from pathlib import Path

    from lashgen.capture.format import Capture, View
    from lashgen.eye import default_eye
    from lashgen.eye.loading import export_registered
    from lashgen.image import write_png
    from lashgen.model import Strands, default_params, sample_lashes, write_strands

    root = Path(root)
    (root / "views").mkdir(parents=True, exist_ok=True)
    (root / "truth").mkdir(exist_ok=True)
    region = default_eye()
    lashes = sample_lashes(default_params(), region, seed)
    truth = Strands.from_lashset(lashes, samples=16, appearance=False, params=False)
    pick = np.arange(len(truth)) if n_lashes is None else np.linspace(0, len(truth) - 1, n_lashes).astype(int)
    truth = Strands([truth.lashes[i] for i in pick])
    lines = [s.points for s in truth.lashes]
    views = []
    for cam in cameras:
        matte = draw_map(cam, lines, sigma=max(0.7, sigma * cam.width / 2048))  # sigma: px at 2048 wide
        photo = (0.75 - 0.6 * matte)[..., None] * np.array([1.0, 0.85, 0.75])
        write_png(root / "views" / f"{cam.name}.png", np.round(photo * 255).astype(np.uint8))
        write_png(root / "truth" / f"matte_{cam.name}.png", np.round(matte * 65535).astype(np.uint16))
        views.append(View(cam.name, cam, image_file=f"views/{cam.name}.png",
                          truth_matte_file=f"truth/matte_{cam.name}.png"))
    export_registered(region, root / "eye_skin.obj")
    write_strands(truth, root / "strands.json")
    write_strands(truth, root / "truth.json")
    cap = Capture(root=root, views=views, eye_registered="eye_skin.obj")
    cap.write()
    return cap, truth
