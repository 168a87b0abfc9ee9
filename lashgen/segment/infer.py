"""Run a segmenter ONNX model with OpenCV's DNN module (no torch), tiled for large views.

``segment_image(image)`` -> (h, w) float32 alpha in [0, 1]. The image is first scaled so
that its longer side is at most ``max_side`` pixels (the scale the shipped model was trained
for: 2048x1536 views are processed at 1024x768), cut into overlapping tiles of at most
``tile`` pixels a side (one tile for a 1024x768 working image), each tile's prediction
kept away from its borders, and the alpha scaled back to the input size.
"""

from importlib import resources
from pathlib import Path

import cv2
import numpy as np

from lashgen.errors import LashgenError

# the shipped models: one for renders and rig views (whole images, reconstruct's built-in masks),
# one for photos segmented eye by eye (segment.crops); docs/segmenter.md says why two
SHIPPED = {"views": "lashseg.onnx", "photos": "lashseg_photo.onnx"}
STRIDE = 16
MAX_SIDE = 1024
TILE = 1024
OVERLAP = 32
# flip="auto" mirrors working images whose longer side is below this: on the held-out sets the
# mirrored second opinion raised IoU on studio renders of 256-640 px (+0.005 to +0.016) and
# lowered it a little on the rig's views at 1024 px (-0.006 to -0.007; docs/segmenter.md)
AUTO_FLIP_BELOW = 1024


def shipped_model_path(kind="views"):
    """pathlib.Path of the model shipped inside the package for ``kind`` ('views': renders and
    rig views; 'photos': photos eye by eye), or None if it is absent."""
    try:
        p = Path(str(resources.files("lashgen.segment") / "models" / SHIPPED[kind]))
    except (ModuleNotFoundError, TypeError):
        return None
    return p if p.is_file() else None


_NETS = {}


def load_model(model_path=None, kind="views"):
    """An OpenCV DNN net for an ONNX file (default: the shipped model for ``kind``); cached per
    path. A file that is not an ONNX model is a one-line LashgenError."""
    if model_path is None:
        model_path = shipped_model_path(kind)
        if model_path is None:
            raise LashgenError("no segmenter model shipped in this install: give --model FILE "
                               "(lashgen train-segmenter makes one)")
    path = Path(model_path)
    key = str(path.resolve())
    if key in _NETS:
        return _NETS[key]
    if not path.is_file():
        raise LashgenError(f"{path}: model file not found")
    try:
        net = cv2.dnn.readNetFromONNX(str(path))
    except cv2.error:
        raise LashgenError(f"{path}: not an ONNX model OpenCV can load") from None
    if net.empty():
        raise LashgenError(f"{path}: not an ONNX model OpenCV can load")
    _NETS[key] = net
    return net


def run_net(net, image, *, where="model"):
    """One forward pass: image (h, w, 3) float32 sRGB [0, 1], h and w multiples of 16 ->
    (h, w) float32 alpha."""
    blob = np.ascontiguousarray(image.transpose(2, 0, 1)[None], dtype=np.float32)
    net.setInput(blob)
    try:
        out = net.forward()
    except cv2.error as e:
        msg = str(e).strip().splitlines()[-1] if str(e).strip() else "forward pass failed"
        raise LashgenError(f"{where}: cannot run on a {image.shape[1]}x{image.shape[0]} input ({msg})") from None
    out = np.asarray(out, np.float32)
    if out.ndim != 4 or out.shape[1] != 1 or out.shape[2:] != image.shape[:2]:
        raise LashgenError(f"{where}: output shape {out.shape} is not (1, 1, {image.shape[0]}, {image.shape[1]}): "
                           "not a lashgen segmenter")
    return out[0, 0]


def _starts(n, tile, overlap):
    if n <= tile:
        return [0]
    step = tile - 2 * overlap
    s = list(range(0, n - tile, step)) + [n - tile]
    return sorted(set(s))


def predict_tiled(net, image, *, tile=TILE, overlap=OVERLAP, where="model"):
    """Alpha of an (h, w, 3) float32 image of any size: reflect-padded to multiples of 16,
    then tiles of at most ``tile`` px a side overlapping by 2 * ``overlap``; each pixel is
    taken from the tile in which it lies farthest from a (non-image) border."""
    if tile % STRIDE or tile < 2 * overlap + STRIDE:
        raise LashgenError(f"tile: {tile} must be a multiple of {STRIDE} and > 2 * overlap + {STRIDE}")
    h, w = image.shape[:2]
    ph, pw = h + (-h) % STRIDE, w + (-w) % STRIDE
    th, tw = min(tile, ph), min(tile, pw)
    mode = "reflect" if min(h, w) > 1 else "edge"
    pad = np.pad(image, ((0, ph - h), (0, pw - w), (0, 0)), mode=mode)
    out = np.zeros((ph, pw), np.float32)
    ys, xs = _starts(ph, th, overlap), _starts(pw, tw, overlap)
    for iy, y0 in enumerate(ys):
        for ix, x0 in enumerate(xs):
            a = run_net(net, pad[y0:y0 + th, x0:x0 + tw], where=where)
            # keep the centre part; the outer overlap only at the image border
            top = 0 if iy == 0 else (ys[iy - 1] + th + y0) // 2 - y0
            left = 0 if ix == 0 else (xs[ix - 1] + tw + x0) // 2 - x0
            out[y0 + top:y0 + th, x0 + left:x0 + tw] = a[top:, left:]
    return out[:h, :w]


def segment_image(image_srgb_uint8, *, model_path=None, max_side=MAX_SIDE, tile=TILE, flip="auto", kind="views"):
    """Lash alpha of one photo.

    Parameters
    ----------
    image_srgb_uint8 : (h, w, 3) uint8 RGB (sRGB encoded)
    model_path : ONNX file or None for the shipped model of ``kind`` ('views' or 'photos')
    max_side : int, the image is processed scaled so that its longer side is at most this
    tile : int, tile side in pixels at the processing scale (multiple of 16)
    flip : True: also run the mirrored image and average the two alphas (twice the time;
        docs/segmenter.md measures the gain); False: one pass; "auto" (default): True where
        the working image's longer side is below AUTO_FLIP_BELOW (studio-sized images, where
        it helps and costs little), else False (rig views)

    Returns
    -------
    (h, w) float32 alpha in [0, 1]
    """
    img = np.asarray(image_srgb_uint8)
    if not (isinstance(flip, (bool, np.bool_)) or flip == "auto"):
        raise LashgenError(f"flip: expected True, False or 'auto', got {flip!r}")
    if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
        raise LashgenError(f"image: expected (h, w, 3) uint8 RGB, got {img.dtype} {img.shape}")
    net = load_model(model_path, kind)
    where = str(model_path) if model_path is not None else "shipped model"
    h, w = img.shape[:2]
    scale = min(1.0, float(max_side) / max(h, w))
    x = img.astype(np.float32) / 255.0
    if scale < 1.0:
        sw, sh = max(int(round(w * scale)), 1), max(int(round(h * scale)), 1)
        x = cv2.resize(x, (sw, sh), interpolation=cv2.INTER_AREA)
    a = predict_tiled(net, x, tile=tile, where=where)
    if flip == "auto":
        flip = max(x.shape[:2]) < AUTO_FLIP_BELOW
    if flip:  # the network saw mirrored crops in training: a second, mirrored opinion
        a = 0.5 * (a + predict_tiled(net, np.ascontiguousarray(x[:, ::-1]), tile=tile, where=where)[:, ::-1])
    if scale < 1.0:
        a = cv2.resize(a, (w, h), interpolation=cv2.INTER_LINEAR)
    return np.clip(a, 0.0, 1.0).astype(np.float32)
