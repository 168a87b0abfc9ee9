"""Segment a photo of any framing eye by eye, at the scale the segmenter was trained at.

Each eye ``lashgen.segment.eyes.find_eyes`` finds is cut out of the photo as a CROP_SIZE
window in which it is level and spans TRAINED_EYE_WIDTH pixels, as one eye does in lashgen's
640x480 renders; the window is segmented, and its alpha is mapped back into one full-size matte
(the maximum where crops overlap, 0 away from every eye: lashes grow only on lids).
"""

import cv2
import numpy as np

from lashgen.errors import LashgenError
from lashgen.segment.eyes import _back, find_eyes

CROP_SIZE = (640, 480)       # (w, h) px: synth's default frame
# an eye's corner-to-corner width in synth's default frame: 0.585 of the width at the studio
# camera's middle field of view (synth config camera.fov 11-15.5 deg; measured from the meta's
# lid-margin keypoints), so 375 px of 640
TRAINED_EYE_WIDTH = 375.0


def crop_transform(eye, *, size=CROP_SIZE, eye_width=TRAINED_EYE_WIDTH):
    """(2, 3) affine from photo pixels to the crop of ``eye``: level, ``eye_width`` px wide,
    its centre at the crop's centre."""
    k = eye_width / max(float(eye.width), 1e-6)
    m = cv2.getRotationMatrix2D(tuple(float(c) for c in eye.centre), float(eye.angle), k)
    m[:, 2] += [(size[0] - 1) / 2 - eye.centre[0], (size[1] - 1) / 2 - eye.centre[1]]
    return m


def window(m, *, size=CROP_SIZE):
    """(4, 2) photo pixels of the crop's corners under affine ``m`` (photo -> crop), clockwise
    from its top-left."""
    w, h = size
    return _back(m, [[0, 0], [w, 0], [w, h], [0, h]])


def cut(image, m, *, size=CROP_SIZE):
    """The crop of (h, w, 3) ``image`` under affine ``m`` (photo -> crop). Shrinking averages:
    the photo is prefiltered by the scale first, so fine lashes are not aliased away."""
    k = float(np.sqrt(abs(np.linalg.det(m[:, :2]))))
    src = image
    if k < 0.8:
        # blur only the part of the photo the crop sees
        corners = window(m, size=size)
        pad = int(np.ceil(3 / k))
        x0, y0 = np.maximum(np.floor(corners.min(0)).astype(int) - pad, 0)
        x1, y1 = np.minimum(np.ceil(corners.max(0)).astype(int) + pad, [image.shape[1], image.shape[0]])
        if x1 <= x0 or y1 <= y0:
            return np.zeros((size[1], size[0], image.shape[2]), image.dtype)
        src = cv2.GaussianBlur(image[y0:y1, x0:x1], (0, 0), 0.5 / k - 0.5)
        m = m.copy()
        m[:, 2] += m[:, :2] @ [x0, y0]
    return cv2.warpAffine(src, m, size, flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)


def paste(alpha_crop, m, shape):
    """(h, w) alpha of a crop mapped back to a photo of ``shape`` under affine ``m`` (photo ->
    crop); 0 outside the crop."""
    h, w = shape[:2]
    return cv2.warpAffine(alpha_crop.astype(np.float32), m, (w, h), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                          borderMode=cv2.BORDER_CONSTANT, borderValue=0.0)


def segment_photo(image, *, model_path=None, eyes=None, flip="auto"):
    """Lash alpha of a photo of any framing, eye by eye.

    Parameters
    ----------
    image : (h, w, 3) uint8 RGB
    model_path : ONNX file or None for the shipped photo model (infer.SHIPPED["photos"])
    eyes : list of Eye, or None to find them (``find_eyes``)
    flip : as ``segment_image``

    Returns
    -------
    alpha : (h, w) float32 in [0, 1]
    eyes : the list of Eye used
    crops : list of (crop (640x480x3 uint8), its alpha, affine photo -> crop) per eye
    """
    from lashgen.segment.infer import segment_image

    img = np.asarray(image)
    if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
        raise LashgenError(f"image: expected (h, w, 3) uint8 RGB, got {img.dtype} {img.shape}")
    eyes = find_eyes(img) if eyes is None else list(eyes)
    alpha = np.zeros(img.shape[:2], np.float32)
    crops = []
    for eye in eyes:
        m = crop_transform(eye)
        crop = cut(img, m)
        a = segment_image(crop, model_path=model_path, flip=flip, kind="photos")
        np.maximum(alpha, paste(a, m, img.shape), out=alpha)
        crops.append((crop, a, m))
    return alpha, eyes, crops


def debug_pictures(image, eyes, crops, *, side=1600):
    """Pictures for ``--debug``: the photo with each eye's crop window drawn (at most ``side``
    px), and per eye its crop beside its alpha. Returns {name: uint8 RGB array}."""
    h, w = image.shape[:2]
    k = min(1.0, side / max(h, w))
    boxes = cv2.resize(image, (max(int(w * k), 1), max(int(h * k), 1)), interpolation=cv2.INTER_AREA).copy()
    out = {}
    for i, (eye, (crop, a, m)) in enumerate(zip(eyes, crops)):
        corners = window(m)
        cv2.polylines(boxes, [np.round(corners * k).astype(np.int32)], True, (0, 255, 0), 2)
        cv2.putText(boxes, f"{i} {eye.source}", tuple(int(v) for v in corners[0] * k + [4, 18]),
                    cv2.FONT_HERSHEY_SIMPLEX, 0.6, (0, 255, 0), 2)
        shown = np.round(np.clip(a, 0, 1) * 255).astype(np.uint8)
        out[f"eye{i}"] = np.concatenate([crop, np.repeat(shown[..., None], 3, axis=2)], axis=1)
    out["boxes"] = boxes
    return out
