"""Stage 1: a lash probability map per view, on the view's region of interest.

Sources (``--masks``):
- ``truth``: the capture's own label-pass mattes (truth/matte_<view>.png);
- a folder: external maps, one ``<view>.png`` (8 or 16 bit, grey or the first channel)
  per view, e.g. EyelashNet output;
- ``builtin``: the learned segmenter (``lashgen.segment.infer``) where it is installed
  and ships a model, else an orientation-filter hair map (Gabor bank on the photo's
  luminance, Beeler 2012's hair map), so the command always works.

The region of interest is where lashes can be: the bounding box of the registered eye's
implantation areas projected into the view, grown by ``roi_margin_mm`` (lashes are at most
~12 mm long)."""

from pathlib import Path

import cv2
import numpy as np

from lashgen.errors import LashgenError
from lashgen.reconstruct.geometry import ViewMaps
from lashgen.reconstruct.orientation import orientation_map

MASK_SOURCES = ("builtin", "truth")


def region_of_interest(camera, anchor_points, margin_mm):
    """(x0, y0, x1, y1) int pixel box of the view holding the anchor points (n, 3) mm
    grown by ``margin_mm`` (at their depth), clipped to the image; None if empty."""
    uv, z = camera.project(anchor_points)
    front = z > 0
    if not front.any():
        return None
    uv, z = uv[front], z[front]
    m = margin_mm / camera.mm_per_px(float(np.median(z)))
    x0 = int(np.floor(max(0, uv[:, 0].min() - m)))
    y0 = int(np.floor(max(0, uv[:, 1].min() - m)))
    x1 = int(np.ceil(min(camera.width, uv[:, 0].max() + m)))
    y1 = int(np.ceil(min(camera.height, uv[:, 1].max() + m)))
    if x1 - x0 < 2 or y1 - y0 < 2:
        return None
    return x0, y0, x1, y1


def segmenter():
    """(segment_image, model path) of the learned segmenter, or None when it is not
    installed or ships no model."""
    try:
        from lashgen.segment import infer  # noqa: F401  (built by the segmenter work)
    except Exception:
        return None
    try:
        path = infer.shipped_model_path()
    except Exception:
        return None
    if path is None:
        return None
    return infer.segment_image, path


def hair_map(linear_rgb, *, gain=1.5, orientations=24, sigma=2.5, lambd=8.0, gamma=0.5):
    """Orientation-filter hair map of a photo crop (Beeler 2012): the best Gabor
    response to thin dark lines on the sRGB luminance, rescaled so that the median
    response (background) maps to 0 and the 99.5th percentile (lashes) to ``gain``,
    clipped to [0, 1]. (h, w, 3) linear -> (h, w) float32."""
    from lashgen.image import luminance

    lum = np.clip(luminance(np.asarray(linear_rgb, np.float32)), 0, 1) ** (1 / 2.2)
    inv = (1.0 - lum).astype(np.float32)
    # remove the slowly varying shading (skin, iris) before the line filter
    inv = inv - cv2.GaussianBlur(inv, (0, 0), 3 * lambd)
    _, _, resp = orientation_map(inv, orientations=orientations, sigma=sigma, lambd=lambd, gamma=gamma)
    lo, hi = np.percentile(resp, [50.0, 99.5])
    return np.clip(gain * (resp - lo) / max(hi - lo, 1e-6), 0, 1).astype(np.float32)


def read_mask_png(path, camera):
    """An external map <view>.png as (h, w) float32 in [0, 1], checked against the view."""
    from lashgen.image import read_image

    path = Path(path)
    if not path.is_file():
        raise LashgenError(f"{path}: mask file not found (one <view>.png per view is needed)")
    a = read_image(path, what="mask")
    if a.ndim == 3:
        a = a[..., 0]
    if a.shape != (camera.height, camera.width):
        raise LashgenError(f"{path}: mask is {a.shape[1]}x{a.shape[0]} but the view is "
                           f"{camera.width}x{camera.height}")
    return a.astype(np.float32) / np.iinfo(a.dtype).max


def check_masks(capture, views, masks):
    """Fail early (before any work) when a view lacks its map or has one of another size."""
    for view in views:
        if masks == "truth":
            if not view.truth_matte_file or not capture.path(view.truth_matte_file).exists():
                raise LashgenError(f"{capture.file}: view {view.name}: has no truth matte (--masks truth needs "
                                   f"truth/matte_<view>.png; recapture or give --masks builtin)")
        elif masks != "builtin":
            read_mask_png(Path(masks) / f"{view.name}.png", view.camera)


def probability_maps(capture, views, masks, *, anchors, settings, progress=None, checked=False):
    """Per view a :class:`ViewMaps` with its probability map (stage 1) and orientation
    map (stage 2) on its region of interest. ``views`` are loaded Views (photos needed
    only for ``builtin``); ``checked``: the masks were already checked with ``check_masks``
    (each external map is then read once). Returns (maps, source used)."""
    s = settings
    if masks not in MASK_SOURCES:
        mdir = Path(masks)
        if not mdir.is_dir():
            raise LashgenError(f"{mdir}: --masks must be builtin, truth or a folder of <view>.png maps")
    if not checked:  # the pipeline checks them before loading any photo
        check_masks(capture, views, masks)
    seg = segmenter() if masks == "builtin" else None
    source = masks if masks in MASK_SOURCES else f"folder {masks}"
    if masks == "builtin":
        source = "builtin: learned segmenter" if seg is not None else "builtin: Gabor hair map (no segmenter model)"
    out = []
    for i, view in enumerate(views):
        cam = view.camera
        box = region_of_interest(cam, anchors, s.roi_margin_mm)
        if box is None:
            box = (0, 0, cam.width, cam.height)
        x0, y0, x1, y1 = box
        if masks == "truth":
            full = capture.truth_matte(view)
            if full is None:
                raise LashgenError(f"{capture.file}: view {view.name}: has no truth matte (--masks truth needs "
                                   f"truth/matte_<view>.png; recapture or give --masks builtin)")
            prob = full[y0:y1, x0:x1]
        elif masks == "builtin":
            crop = view.image[y0:y1, x0:x1]
            if seg is not None:
                from lashgen.image import srgb_encode

                fn, path = seg
                srgb = np.round(srgb_encode(crop) * 255).astype(np.uint8)
                prob = np.asarray(fn(srgb, model_path=path), np.float32)
            else:
                prob = hair_map(crop, gain=s.hair_map_gain, **s.gabor(cam.width))
        else:
            prob = read_mask_png(Path(masks) / f"{view.name}.png", cam)[y0:y1, x0:x1]
        prob = np.ascontiguousarray(np.clip(prob, 0, 1), np.float32)
        theta, conf, _ = orientation_map(prob, **s.gabor(cam.width))
        out.append(ViewMaps(view.name, cam, prob, x0, y0, theta, conf, source))
        if progress:
            progress(i + 1, len(views))
    return out, source
