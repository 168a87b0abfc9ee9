"""Synthetic inputs with known answers for the reconstruction tests: probability maps
drawn from known 3D polylines (no renderer: lines rasterised with a Gaussian profile)."""

import numpy as np

from lashgen.reconstruct.geometry import ViewMaps
from lashgen.reconstruct.orientation import orientation_map


def rig_cameras(width=512, height=384, names=None):
    from lashgen.render.rigs import load_rig

    return load_rig("capture12").cameras_at(width, height, names=names)


def draw_map(camera, lines, *, sigma=1.0):
    """(h, w) float32 map of polylines (list of (k, 3) mm) seen by camera: 1 on the
    projected centre lines, exp(-d^2 / 2 sigma^2) at d px from them (exact distances)."""
    img = np.zeros((camera.height, camera.width), np.float32)
    r = 4 * sigma
    for ln in lines:
        uv, z = camera.project(np.asarray(ln, dtype=np.float64))
        if (z <= 0).any():
            continue
        x0, y0 = np.floor(np.maximum(uv.min(0) - r, 0)).astype(int)
        x1, y1 = np.ceil(np.minimum(uv.max(0) + r, [camera.width, camera.height])).astype(int)
        if x1 <= x0 or y1 <= y0:
            continue
        gx, gy = np.meshgrid(np.arange(x0, x1) + 0.5, np.arange(y0, y1) + 0.5)
        p = np.stack([gx.ravel(), gy.ravel()], 1)
        a, b = uv[:-1], uv[1:]
        ab = b - a
        t = np.clip(((p[:, None, :] - a) * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-12), 0, 1)
        d2 = (((a + t[..., None] * ab) - p[:, None, :]) ** 2).sum(-1).min(axis=1)
        patch = np.exp(-d2 / (2 * sigma * sigma)).reshape(gx.shape).astype(np.float32)
        np.maximum(img[y0:y1, x0:x1], patch, out=img[y0:y1, x0:x1])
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
