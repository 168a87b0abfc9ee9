"""Training augmentations (numpy + OpenCV) that narrow the gap to real photos.

``augment(sample, rng, *, size)`` takes a dataset sample (``image`` (h, w, 3) float sRGB,
``alpha`` (h, w) float) and returns a (size, size) crop after: a random scale and
rotation about a random centre (geometry applied to image and alpha alike), a horizontal
flip, then on the image only: defocus or motion blur, colour and exposure jitter, sensor
noise and JPEG compression. All draws come from ``rng``.
"""

import cv2
import numpy as np


def disk_kernel(radius):
    r = int(np.ceil(radius))
    y, x = np.mgrid[-r:r + 1, -r:r + 1]
    k = (x * x + y * y <= radius * radius + 1e-9).astype(np.float32)
    return k / k.sum()


def motion_kernel(length, angle_deg):
    n = max(int(round(length)), 1) | 1
    k = np.zeros((n, n), np.float32)
    k[n // 2, :] = 1.0
    rot = cv2.getRotationMatrix2D(((n - 1) / 2, (n - 1) / 2), float(angle_deg), 1.0)
    k = cv2.warpAffine(k, rot, (n, n))
    return k / max(k.sum(), 1e-9)


def geometry(image, alpha, rng, *, size, scale=(0.6, 1.3), rotate=20.0):
    """A (size, size) window, scaled by a draw from ``scale`` (log-uniform) and rotated by
    up to ``rotate`` degrees, centred on a lash pixel half of the time."""
    h, w = alpha.shape
    s = float(np.exp(rng.uniform(np.log(scale[0]), np.log(scale[1]))))
    ang = float(rng.uniform(-rotate, rotate))
    ys, xs = np.nonzero(alpha > 0.3)
    if len(ys) and rng.random() < 0.5:
        k = int(rng.integers(len(ys)))
        cx, cy = float(xs[k]), float(ys[k])
    else:
        cx, cy = float(rng.uniform(0, w)), float(rng.uniform(0, h))
    m = cv2.getRotationMatrix2D((cx, cy), ang, s)
    m[:, 2] += np.array([size / 2 - cx, size / 2 - cy])
    flags = cv2.INTER_AREA if s < 1 else cv2.INTER_LINEAR
    if s < 0.8:  # prefilter so that downscaling averages coverage instead of aliasing it
        sig = 0.5 / s - 0.5
        image = cv2.GaussianBlur(image, (0, 0), sig)
        alpha = cv2.GaussianBlur(alpha, (0, 0), sig)
    img = cv2.warpAffine(image, m, (size, size), flags=flags, borderMode=cv2.BORDER_REFLECT)
    a = cv2.warpAffine(alpha, m, (size, size), flags=flags, borderMode=cv2.BORDER_REFLECT)
    if rng.random() < 0.5:
        img, a = img[:, ::-1], a[:, ::-1]
    return np.ascontiguousarray(img), np.ascontiguousarray(a)


def photometric(image, rng):
    """Blur, colour/exposure jitter, noise and JPEG on an (h, w, 3) float sRGB image."""
    img = image.astype(np.float32)
    u = rng.random()
    if u < 0.25:
        img = cv2.filter2D(img, -1, disk_kernel(rng.uniform(0.7, 2.0)), borderType=cv2.BORDER_REFLECT)
    elif u < 0.4:
        img = cv2.filter2D(img, -1, motion_kernel(rng.uniform(2, 6), rng.uniform(0, 180)),
                           borderType=cv2.BORDER_REFLECT)
    gain = rng.uniform(0.88, 1.12, 3).astype(np.float32) * np.float32(rng.uniform(0.7, 1.3))
    img = np.clip(img * gain, 0, 1) ** np.float32(rng.uniform(0.8, 1.25))
    sigma = rng.uniform(0, 0.03)
    if sigma > 0.002:
        img = img + rng.normal(0, sigma, img.shape).astype(np.float32)
    img = np.clip(img, 0, 1)
    if rng.random() < 0.3:
        q = int(rng.integers(35, 95))
        ok, buf = cv2.imencode(".jpg", np.round(img[..., ::-1] * 255).astype(np.uint8), [cv2.IMWRITE_JPEG_QUALITY, q])
        img = cv2.imdecode(buf, cv2.IMREAD_COLOR)[..., ::-1].astype(np.float32) / 255.0
    return np.ascontiguousarray(img, dtype=np.float32)


def augment(sample, rng, *, size):
    img, a = geometry(sample["image"], sample["alpha"], rng, size=size)
    out = dict(sample)
    out["image"], out["alpha"] = photometric(img, rng), np.clip(a, 0, 1).astype(np.float32)
    return out


def center_pad(sample, *, multiple):
    """Pad image and alpha (reflect / zero) at the bottom and right to multiples of ``multiple``
    (for held-out evaluation at full resolution)."""
    out = dict(sample)
    h, w = sample["alpha"].shape
    ph, pw = (-h) % multiple, (-w) % multiple
    out["image"] = np.pad(sample["image"], ((0, ph), (0, pw), (0, 0)), mode="reflect")
    out["alpha"] = np.pad(sample["alpha"], ((0, ph), (0, pw)))
    out["valid"] = np.pad(np.ones((h, w), np.float32), ((0, ph), (0, pw)))
    return out
