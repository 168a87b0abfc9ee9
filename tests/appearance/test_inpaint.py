"""Lash removal from photos (lashgen/appearance/inpaint.py): the mask covers the projected
strands with their width and defocus blur; inpainting restores a smooth image under it."""

import cv2
import numpy as np

from lashgen.appearance.inpaint import inpaint, lash_mask
from lashgen.camera import Camera, look_at


def smooth_image(h=96, w=128):
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    return np.stack([0.2 + 0.3 * xx / w, 0.1 + 0.2 * yy / h + 0.05 * np.sin(xx / 20),
                     0.3 + 0.1 * np.cos(yy / 15)], -1).astype(np.float32) * 4.0  # linear, above 1


def test_a_smooth_image_is_restored_under_a_mask_of_thin_lines():
    img = smooth_image()
    mask = np.zeros(img.shape[:2], np.uint8)
    for x0 in range(10, 120, 17):  # lash-like strokes, 3 px wide
        cv2.line(mask, (x0, 5), (x0 + 15, 90), 255, 3)
    damaged = img.copy()
    damaged[mask > 0] = 0.02  # dark lashes over the skin
    out = inpaint(damaged, mask)
    hole = mask > 0
    err = np.abs(out - img) / img  # relative to the image
    # measured: 0.52 % mean, 1.4 % p95, 4.8 % max under the mask (the damage was ~99 %)
    assert err[hole].mean() < 0.01 and np.percentile(err[hole], 95) < 0.03 and err[hole].max() < 0.1
    assert np.abs(out - img)[~hole].max() < 4.0 * 4.0 / 65535  # outside: the image, to 16-bit precision
    assert out.dtype == np.float32 and out.shape == img.shape


def test_mask_covers_the_projected_strands_with_width_and_blur():
    cam = Camera(160, 120, 14.0, look_at([0, 0, 170], [0, 0, 10], [0, 1, 0]), 0.0, 160.0)
    lash = np.stack([np.linspace(-4, 4, 12), np.full(12, 0.5), np.full(12, 10.0)], axis=1)[None]  # in focus
    sharp = lash_mask(cam, lash, radius_mm=0.05, extra_px=1.0)
    uv, _ = cam.project(lash[0])
    assert (sharp[np.floor(uv[:, 1]).astype(int), np.floor(uv[:, 0]).astype(int)] == 255).all()
    width = (sharp > 0).sum(axis=0)[int(uv[5, 0])]  # column through the middle of the stroke
    half = 0.05 * cam.focal_px / 160.0 + 1.0
    assert 2 * half <= width <= np.ceil(2 * half) + 2  # as wide as asked, up to a pixel per side
    # a defocused camera (same view) widens the mask by the blur disc at the lash's depth
    blurred_cam = Camera(160, 120, 14.0, cam.to_world, 2.0, 120.0)
    blurred = lash_mask(blurred_cam, lash, radius_mm=0.05, extra_px=1.0)
    blur = blurred_cam.blur_radius_px(np.array([160.0]))[0]
    assert blur > 1.5
    assert ((blurred > 0) >= (sharp > 0)).all()
    assert (blurred > 0).sum(axis=0)[int(uv[5, 0])] >= width + 2 * blur - 2
