"""Removing lashes from photos (section 3.6): a mask of the projected strands, dilated by
the lashes' possible width and defocus blur, then OpenCV inpainting under it."""

import cv2
import numpy as np


def lash_mask(camera, points, *, radius_mm=0.05, extra_px=2.0):
    """Binary mask (h, w) uint8 of lashes drawn as thick polylines: each lash's width is its
    projected radius bound plus its defocus blur at its depth plus ``extra_px``.

    points : (n, k, 3) mm
    """
    uv, z = camera.project(points)
    mask = np.zeros((camera.height, camera.width), np.uint8)
    px_per_mm = camera.focal_px / np.maximum(z, 1e-6)
    half = radius_mm * px_per_mm + camera.blur_radius_px(z) + extra_px  # (n, k) pixels
    for i in range(len(points)):  # one polyline per lash, OpenCV draws it
        for j in range(points.shape[1] - 1):
            t = int(np.ceil(2 * max(half[i, j], half[i, j + 1])))
            a = tuple(int(round(c * 4)) for c in uv[i, j])
            b = tuple(int(round(c * 4)) for c in uv[i, j + 1])
            cv2.line(mask, a, b, 255, thickness=max(t, 1), lineType=cv2.LINE_8, shift=2)
    return mask


def inpaint(image, mask, *, radius=6):
    """Inpaint a linear RGB float image under mask (Telea). Works in 16-bit to keep
    precision (OpenCV inpaints 8/16-bit images)."""
    scale = max(float(image.max()), 1e-6)
    img16 = np.round(np.clip(image / scale, 0, 1) * 65535).astype(np.uint16)
    out = np.stack([cv2.inpaint(np.ascontiguousarray(img16[..., c]), mask, radius, cv2.INPAINT_TELEA)
                    for c in range(image.shape[-1])], axis=-1)
    return out.astype(np.float32) / 65535.0 * scale
