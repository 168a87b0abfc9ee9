"""``--debug DIR`` pictures of a reconstruction (PNG): per view the 2D lashes over the
photo (views_<view>.png), the directional point cloud coloured by confidence projected
on the first view (cloud.png, seed Fig. 5: all points | points >= the threshold; the cloud
itself in cloud.npz), the raw
and the filtered 3D lashes projected on the first view (lashes.png, seed Fig. 6)."""

from pathlib import Path

import cv2
import numpy as np


def _photo(cap, view):
    from lashgen.image import to_png8

    v = cap.load_view(view, repeats=False)
    return cv2.cvtColor(to_png8(v.image), cv2.COLOR_RGB2BGR)


def _draw_lines(img, lines, camera, colour, scale):
    for ln in lines:
        uv, _ = camera.project(np.asarray(ln))
        cv2.polylines(img, [np.round(uv * scale).astype(np.int32)], False, colour, 1, cv2.LINE_AA)


def write_debug(out_dir, cap, dbg, *, scale=None, min_confidence=0.2):
    """The pictures (see the module docstring), at ``scale`` (default: at most 1024 px wide)."""
    from lashgen.image import write_png

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    maps = dbg["maps"]
    if scale is None:
        scale = min(1.0, 1024.0 / maps[0].camera.width)
    names = {m.name for m in maps}
    views = [v for v in cap.views if v.name in names]
    for v, m, l2 in zip(views, maps, dbg["lashes2d"]):
        img = cv2.resize(_photo(cap, v), None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
        for ln in l2.polylines():
            cv2.polylines(img, [np.round(ln * scale).astype(np.int32)], False, (0, 255, 0), 1, cv2.LINE_AA)
        write_png(out / f"views_{v.name}.png", img[..., ::-1].copy())
    cam = maps[0].camera
    base = cv2.resize(_photo(cap, views[0]), None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA) // 3
    cloud = dbg["cloud"]
    panels = []
    for keep in (np.ones(len(cloud), bool), cloud.confidence >= min_confidence):
        img = base.copy()
        uv, _ = cam.project(cloud.points[keep])
        c = np.clip(cloud.confidence[keep], 0, 1)
        col = cv2.applyColorMap(np.round(c * 255).astype(np.uint8).reshape(-1, 1), cv2.COLORMAP_JET).reshape(-1, 3)
        pix = np.round(uv * scale).astype(int)
        ok = (pix[:, 0] >= 0) & (pix[:, 1] >= 0) & (pix[:, 0] < img.shape[1]) & (pix[:, 1] < img.shape[0])
        img[pix[ok, 1], pix[ok, 0]] = col[ok]
        panels.append(img)
    write_png(out / "cloud.png", np.concatenate(panels, axis=1)[..., ::-1].copy())
    np.savez_compressed(out / "cloud.npz", points=cloud.points, directions=cloud.directions,
                        confidence=cloud.confidence, score=cloud.score, view=cloud.view)
    panels = []
    for lines in (dbg["raw"], dbg["final"]):
        img = base.copy()
        _draw_lines(img, lines, cam, (0, 255, 255), scale)
        panels.append(img)
    write_png(out / "lashes.png", np.concatenate(panels, axis=1)[..., ::-1].copy())
