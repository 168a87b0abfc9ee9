"""Image handling: exposure, sensor noise, sRGB encoding (colour-science) and atomic
PNG / EXR writers. Renders are linear RGB; PNGs are sRGB-encoded 8-bit (16-bit for
mattes and ids); EXRs are linear float."""

import os
from pathlib import Path
import tempfile

import cv2
import numpy as np

from lashgen.fileio import atomic_write_bytes


def luminance(rgb):
    return rgb[..., 0] * 0.2126 + rgb[..., 1] * 0.7152 + rgb[..., 2] * 0.0722


def fill_nonfinite(image):
    """(image, count): a copy of an (h, w, c) render whose non-finite pixels (a NaN or inf
    sample poisons its pixel, and through the exposure every pixel) hold the mean of their
    finite 3x3 neighbours (0 where none is finite), and how many pixels were filled."""
    img = np.asarray(image, dtype=np.float32)
    bad = ~np.isfinite(img).all(axis=-1)
    count = int(bad.sum())
    if not count:
        return img, 0
    good = (~bad).astype(np.float32)
    values = np.where(bad[..., None], 0.0, img).astype(np.float32)
    box = lambda a: cv2.boxFilter(a, -1, (3, 3), normalize=False, borderType=cv2.BORDER_CONSTANT)
    total, weight = box(values), box(good)[..., None]
    fill = np.where(weight > 0, total / np.maximum(weight, 1.0), 0.0)
    return np.where(bad[..., None], fill, img).astype(np.float32), count


def auto_exposure(linear, *, percentile=99.0, target=0.85):
    """Scale so that the given luminance percentile lands at ``target`` (a camera's
    highlight-weighted auto exposure; specular highlights may still clip)."""
    ref = float(np.percentile(luminance(linear), percentile))
    return target / max(ref, 1e-8)


def add_sensor_noise(linear, rng, *, full_well=2000.0, read_noise=2.0):
    """Poisson-Gaussian sensor noise on an exposed linear image in [0, 1]: shot noise
    with ``full_well`` electrons at white, read noise in electrons."""
    e = np.clip(linear, 0, None) * full_well
    noisy = rng.poisson(e).astype(np.float32) + rng.normal(0.0, read_noise, e.shape).astype(np.float32)
    return np.clip(noisy / full_well, 0, None)


def srgb_encode(linear):
    """Linear [0, 1] -> sRGB-encoded [0, 1] (IEC 61966-2-1), via colour-science."""
    import colour

    return np.clip(colour.cctf_encoding(np.clip(linear, 0.0, 1.0), function="sRGB"), 0.0, 1.0)


def to_png8(linear_rgb):
    return np.round(srgb_encode(linear_rgb) * 255.0).astype(np.uint8)


PNG_LEVEL = 1  # zlib level of every PNG (chosen by measurement: docs/performance.md)


def encode_png(array, *, level=PNG_LEVEL):
    """PNG bytes of a uint8 or uint16 array (RGB given as RGB)."""
    a = np.asarray(array)
    if a.ndim == 3:
        a = a[..., ::-1]  # OpenCV writes BGR
    ok, buf = cv2.imencode(".png", np.ascontiguousarray(a), [cv2.IMWRITE_PNG_COMPRESSION, int(level)])
    if not ok:
        raise OSError("cannot encode PNG")
    return buf.tobytes()


def write_png(path, array, *, level=PNG_LEVEL):
    """PNG (uint8 or uint16; RGB given as RGB), written atomically."""
    atomic_write_bytes(path, encode_png(array, level=level))


def read_png(path):
    a = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if a is None:
        raise OSError(f"cannot read image {path}")
    return a[..., ::-1] if a.ndim == 3 else a


EXR_COMPRESSION = {"zip": "ZIP_COMPRESSION", "pxr24": "PXR24_COMPRESSION", "piz": "PIZ_COMPRESSION",
                   "zstd": "ZSTD_COMPRESSION", "none": "NO_COMPRESSION"}


def encode_exr(channels, *, compression="zip", half=False):
    """EXR bytes of channels {name: (h, w) or 'RGB': (h, w, 3)}: float32, or float16 when
    ``half``; compression one of EXR_COMPRESSION (pxr24 rounds float32 to 24 bits)."""
    import OpenEXR

    header = {"compression": getattr(OpenEXR, EXR_COMPRESSION[compression]), "type": OpenEXR.scanlineimage}
    dtype = np.float16 if half else np.float32
    chans = {k: np.ascontiguousarray(v, dtype=dtype) for k, v in channels.items()}
    fd, tmp = tempfile.mkstemp(prefix=".lashgen-", suffix=".exr.part")
    os.close(fd)
    try:
        with OpenEXR.File(header, chans) as f:
            f.write(tmp)
        return Path(tmp).read_bytes()
    finally:
        os.unlink(tmp)


def write_exr(path, channels, *, compression="zip", half=False):
    """EXR of float channels (see encode_exr), written atomically."""
    atomic_write_bytes(path, encode_exr(channels, compression=compression, half=half))


def read_exr(path):
    import OpenEXR

    with OpenEXR.File(str(path)) as f:
        return {k: np.array(v.pixels) for k, v in f.channels().items()}




def srgb_decode(encoded):
    """sRGB-encoded [0, 1] -> linear [0, 1], via colour-science."""
    import colour

    return np.clip(colour.cctf_decoding(np.clip(encoded, 0.0, 1.0), function="sRGB"), 0.0, 1.0)


MAX_PHOTO_PIXELS = 150_000_000  # 150 MP: above any camera's photo, below Pillow's own refusal (179 MP)


def read_photo(path, *, max_pixels=MAX_PHOTO_PIXELS):
    """(h, w, 3) uint8 sRGB of a photo file (see read_image); 16 bits are rounded to 8."""
    return _rgb8(read_image(path, what="photo", max_pixels=max_pixels))


def read_image(path, *, what="photo", max_pixels=MAX_PHOTO_PIXELS):
    """The pixels of an image file at their own depth: (h, w) grey or (h, w, 3) RGB, uint8 or
    uint16, turned upright by its EXIF orientation. JPEG, PNG, TIFF, WebP or BMP; grey, palette,
    RGBA and CMYK become grey or RGB (alpha dropped). A missing, empty, truncated, over-large or
    non-image file is a one-line LashgenError naming the file (as ``what``) and the problem.
    Pillow checks the file and decodes it; a PNG or TIFF of 16-bit colour is decoded by OpenCV,
    which keeps the 16 bits that Pillow reduces to 8."""
    import warnings

    from PIL import Image, ImageOps, UnidentifiedImageError

    from lashgen.errors import LashgenError

    path = Path(path)
    if path.is_dir():
        raise LashgenError(f"{path}: is a folder, not a {what}")
    try:
        size = path.stat().st_size
    except FileNotFoundError:
        raise LashgenError(f"{path}: {what} not found") from None
    if size == 0:
        raise LashgenError(f"{path}: empty file (0 bytes), not a {what}")
    try:
        with warnings.catch_warnings(), Image.open(path) as im:
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)  # the limit is ours
            w, h = im.size
            if w * h > max_pixels:
                raise LashgenError(f"{path}: {w}x{h} is {w * h / 1e6:.0f} MP, more than the {max_pixels / 1e6:.0f} MP "
                                   f"a {what} may have")
            if w == 0 or h == 0:
                raise LashgenError(f"{path}: a {w}x{h} image has no pixels")
            im.load()
            a = _opencv_pixels(path, im) if im.format in ("PNG", "TIFF") and im.mode in ("RGB", "RGBA") else None
            if a is None:
                a = _pillow_pixels(ImageOps.exif_transpose(im))
    except LashgenError:
        raise
    except Image.DecompressionBombError:
        raise LashgenError(f"{path}: more than the {max_pixels / 1e6:.0f} MP a {what} may have") from None
    except UnidentifiedImageError:
        raise LashgenError(f"{path}: not an image file (JPEG, PNG, TIFF, WebP or BMP)") from None
    except (OSError, SyntaxError, ValueError) as e:  # Pillow's truncated and damaged files
        raise LashgenError(f"{path}: damaged or truncated image ({str(e).splitlines()[0] if str(e) else 'unreadable'})") \
            from None
    return a


def _opencv_pixels(path, im):
    """RGB of a PNG or TIFF at full depth (8 or 16 bits) through OpenCV, upright by the EXIF
    orientation that Pillow read; None when OpenCV cannot decode it."""
    a = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if a is None or a.ndim != 3 or a.dtype not in (np.uint8, np.uint16):
        return None
    return np.ascontiguousarray(orient(a[..., 2::-1], im.getexif().get(0x0112, 1)))


def orient(a, orientation):
    """An image array turned upright by its EXIF orientation (1-8), as Pillow's exif_transpose."""
    turns = {2: lambda x: x[:, ::-1], 3: lambda x: x[::-1, ::-1], 4: lambda x: x[::-1],
             5: lambda x: x.swapaxes(0, 1), 6: lambda x: np.rot90(x, -1), 7: lambda x: np.rot90(x, 1)[::-1],
             8: lambda x: np.rot90(x, 1)}
    return turns.get(orientation, lambda x: x)(a)


def _pillow_pixels(im):
    """uint8 or uint16, grey or RGB, of an opened Pillow image of any mode."""
    if im.mode in ("I;16", "I;16B", "I;16L", "I"):
        a = np.asarray(im, np.int64)
        if im.mode == "I" and a.max() <= 255:
            return np.clip(a, 0, 255).astype(np.uint8)
        return np.clip(a, 0, 65535).astype(np.uint16)
    if im.mode == "F":
        return np.round(np.clip(np.asarray(im, np.float32), 0, 1) * 65535).astype(np.uint16)
    if im.mode in ("L", "1", "LA"):
        return np.ascontiguousarray(np.asarray(im.convert("L"), np.uint8))
    if im.mode in ("RGBA", "PA") or (im.mode == "P" and "transparency" in im.info):
        im = im.convert("RGBA")
    return np.ascontiguousarray(np.asarray(im.convert("RGB"), np.uint8))


def _rgb8(a):
    """(h, w, 3) uint8 of read_image's grey or RGB, 8 or 16 bits."""
    if a.dtype == np.uint16:
        a = np.round(a / 257.0).astype(np.uint8)
    return np.ascontiguousarray(np.repeat(a[..., None], 3, axis=2) if a.ndim == 2 else a)
