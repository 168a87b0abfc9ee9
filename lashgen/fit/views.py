"""Reading a capture for the appearance fit: views (camera + photo) and lash strands.

A capture is a folder with ``capture.json`` as ``lashgen capture`` writes it (real
captures in the same format work the same way): every view needs width, height, fov,
to_world (or K and world_to_camera), focus_distance, aperture_radius and an image
(``image_linear`` EXR preferred, else the sRGB ``image``). Optionally ``image_repeat``: a
second shot of the same view (same pose and light, independent noise), from which the fit
measures the photos' own noise floor. ``truth.json`` is never read.
"""

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lashgen.errors import LashgenError
from lashgen.fileio import read_json
from lashgen.render.camera import Camera


@dataclass
class View:
    name: str
    camera: Camera
    image: np.ndarray  # (h, w, 3) linear RGB float32
    path: str
    repeat: np.ndarray | None = None  # a second shot of the view (h, w, 3), for its noise floor


def _camera_from_view(v, where):
    if "to_world" not in v and {"K", "world_to_camera"} <= set(v):
        # rebuild Mitsuba's to_world from OpenCV extrinsics; fov from K
        k = np.asarray(v["K"], dtype=float)
        rt = np.asarray(v["world_to_camera"], dtype=float)
        if k.shape != (3, 3) or rt.shape != (3, 4):
            raise LashgenError(f"{where}: K must be 3x3 and world_to_camera 3x4")
        flip = np.diag([-1.0, -1.0, 1.0])
        inv = np.eye(4)
        inv[:3, :3] = flip @ rt[:, :3]
        inv[:3, 3] = flip @ rt[:, 3]
        v = dict(v, to_world=np.linalg.inv(inv).tolist(),
                 fov=float(np.degrees(2 * np.arctan(v["width"] / (2 * k[0, 0])))))
    for key in ("width", "height", "fov", "to_world"):
        if key not in v:
            raise LashgenError(f"{where}: {key}: missing (a view needs width, height, fov and to_world, "
                               f"or K and world_to_camera)")
    return Camera.from_dict(v, source=where)


def load_views(capture_dir, *, names=None):
    """The capture's views (all, or those named), photos as linear RGB."""
    from lashgen.render.image import read_exr, read_png

    cap_dir = Path(capture_dir)
    cap = read_json(cap_dir / "capture.json", what="capture file")
    views = cap.get("views")
    if not isinstance(views, list) or not views:
        raise LashgenError(f"{cap_dir / 'capture.json'}: views: must be a non-empty list")
    out = []
    for i, v in enumerate(views):
        where = f"{cap_dir / 'capture.json'}: views[{i}]"
        if not isinstance(v, dict):
            raise LashgenError(f"{where}: must be an object")
        name = str(v.get("name", f"view{i}"))
        if names is not None and name not in names:
            continue
        cam = _camera_from_view(v, where)
        cam.name = name
        if "image_linear" in v and (cap_dir / v["image_linear"]).exists():
            path = cap_dir / v["image_linear"]
            img = read_exr(path)
            img = img.get("RGB")
            if img is None:
                raise LashgenError(f"{path}: EXR has no RGB channels")
        elif "image" in v:
            path = cap_dir / v["image"]
            if not path.exists():
                raise LashgenError(f"{where}: image: {path} not found")
            from lashgen.render.image import srgb_decode

            img = srgb_decode(read_png(path).astype(np.float32) / 255.0)
        else:
            raise LashgenError(f"{where}: no image (give image or image_linear)")
        img = _checked_size(np.asarray(img, dtype=np.float32), cam, path)
        repeat = None
        if "image_repeat" in v:
            rpath = cap_dir / v["image_repeat"]
            if not rpath.exists():
                raise LashgenError(f"{where}: image_repeat: {rpath} not found")
            repeat = read_exr(rpath).get("RGB")
            if repeat is None:
                raise LashgenError(f"{rpath}: EXR has no RGB channels")
            repeat = _checked_size(np.asarray(repeat, dtype=np.float32), cam, rpath)[..., :3]
        out.append(View(name, cam, img[..., :3], str(path), repeat))
    if names is not None:
        missing = sorted(set(names) - {v.name for v in out})
        if missing:
            raise LashgenError(f"{cap_dir / 'capture.json'}: no view named {missing[0]!r}")
    return out, cap


def _checked_size(img, cam, path):
    if img.shape[:2] != (cam.height, cam.width):
        raise LashgenError(f"{path}: image is {img.shape[1]}x{img.shape[0]} but the view says "
                           f"{cam.width}x{cam.height}")
    return img


def strands_in_views(points, views, *, min_fraction=0.5):
    """Per view, which lashes are seen (at least ``min_fraction`` of their points inside the
    image, in front of the camera). points (n, k, 3) -> (n_views, n) bool."""
    seen = []
    for v in views:
        uv, z = v.camera.project(points)
        inside = (z > 0) & (uv[..., 0] >= 0) & (uv[..., 0] < v.camera.width) & (uv[..., 1] >= 0) \
            & (uv[..., 1] < v.camera.height)
        seen.append(inside.mean(axis=1) >= min_fraction)
    return np.array(seen)
