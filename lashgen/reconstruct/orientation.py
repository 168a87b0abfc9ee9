"""Orientation maps by a Gabor filter bank (seed 3.3), with confidence.

Per pixel the orientation is the circular mean (on doubled angles) of the filter
orientations weighted by their squared positive responses: the largest-response filter
of public hair code, interpolated between the bank's orientations; the confidence is the
length of that mean resultant (1: one orientation dominates, 0: isotropic), i.e. one
minus the response-weighted circular variance (see reconstruction-notes.md). Angles are
image directions of the strand, in [0, pi), with (cos, sin) = (du, dv), v pointing down."""

import cv2
import numpy as np


def gabor_bank(*, orientations=24, sigma=2.5, lambd=8.0, gamma=0.5):
    """Even (cosine) Gabor kernels tuned to lines of each orientation, zero mean.

    Returns angles (n,) rad (strand directions) and kernels (n, k, k) float32."""
    half = int(np.ceil(3 * sigma / min(gamma, 1.0)))
    half = max(half, 3)
    angles = np.arange(orientations) * np.pi / orientations
    kernels = []
    for a in angles:
        # cv2's theta is the direction of the carrier wave: across the strand
        k = cv2.getGaborKernel((2 * half + 1, 2 * half + 1), sigma, a + np.pi / 2, lambd, gamma, 0.0, ktype=cv2.CV_32F)
        k -= k.mean()
        k /= np.abs(k).sum()
        kernels.append(k)
    return angles, np.array(kernels, np.float32)


def orientation_map(image, *, orientations=24, sigma=2.5, lambd=8.0, gamma=0.5):
    """Strand orientation, confidence and largest response of a map of thin bright lines.

    image : (h, w) float32 (a probability map or an inverted luminance)
    Returns theta (h, w) float32 rad in [0, pi), confidence (h, w) float32 in [0, 1],
    response (h, w) float32 (the best filter's response, >= 0).
    """
    img = np.ascontiguousarray(image, dtype=np.float32)
    angles, kernels = gabor_bank(orientations=orientations, sigma=sigma, lambd=lambd, gamma=gamma)
    best = np.full(img.shape, -np.inf, np.float32)
    sw = np.zeros(img.shape, np.float32)
    sc = np.zeros(img.shape, np.float32)
    ss = np.zeros(img.shape, np.float32)
    for a, k in zip(angles, kernels):
        r = cv2.filter2D(img, cv2.CV_32F, k, borderType=cv2.BORDER_REFLECT)
        np.maximum(best, r, out=best)
        w = np.maximum(r, 0)
        w *= w
        sw += w
        sc += w * np.float32(np.cos(2 * a))
        ss += w * np.float32(np.sin(2 * a))
    conf = np.sqrt(sc * sc + ss * ss) / np.maximum(sw, 1e-12)
    conf[sw <= 1e-12] = 0
    theta = (0.5 * np.arctan2(ss, sc)) % np.pi
    return theta.astype(np.float32), np.clip(conf, 0, 1).astype(np.float32), np.maximum(best, 0).astype(np.float32)


def angle_difference(a, b):
    """Unsigned difference of line orientations (rad, mod pi), in [0, pi/2]."""
    d = np.abs(np.asarray(a) - np.asarray(b)) % np.pi
    return np.minimum(d, np.pi - d)
