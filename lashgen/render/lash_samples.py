"""More path-traced samples where the lashes are.

At 640x480 a lash is about a pixel wide and its pixels are the noisiest of the image: their
noise is the hair's reflected and transmitted light, which a stratified sampler reduces less
than the skin's. A path tracer spends the same samples on every pixel; ``add_lash_samples``
traces ``spp`` more camera paths through each given pixel (those the label pass found lashes
in) with the scene's own integrator and averages them with the render's. The film's box
filter keeps every sample inside its pixel, so a pixel's value is the mean of its samples and
the combined mean is as unbiased as the render's.

Measured in docs/performance.md ("More samples on the lash pixels"): the default 25 spp plus
16 on the lash pixels (matte > 0.05) against 30 spp everywhere.
"""

import numpy as np

from lashgen.errors import LashgenError
from lashgen.seeds import render_seed

CHUNK_RAYS = 2_000_000  # rays per launch: bounds the memory of a 2048x1536 view


def lash_pixels(alpha, threshold):
    """Flat indices of the pixels whose matte is above ``threshold`` (the label pass's alpha)."""
    return np.flatnonzero(np.asarray(alpha).ravel() > threshold)


def _floats(mi, values):
    """A mi.Float of ``values`` read from a 64-byte aligned copy (drjit compiles a buffer's
    alignment into the kernel; see lashgen.render.labels._floats)."""
    values = np.asarray(values, dtype=np.float32).ravel()
    buf = np.empty(values.size + 16, np.float32)
    start = (-buf.ctypes.data % 64) // 4
    out = buf[start:start + values.size]
    out[:] = values
    return mi.Float(out)


def trace_pixels(mi, scene, pixels, spp, seed, *, sensor_index=0, integrator=None, chunk_rays=CHUNK_RAYS):
    """Sum of ``spp`` finite path-traced samples in each flat pixel index of ``pixels`` and
    how many were finite: ((n, 3) float64, (n,) float64). The positions in a pixel lie on a
    jittered k x k grid (``spp`` = k * k), the lens points and paths are independent.
    ``integrator``: a loaded Mitsuba integrator (default: the scene's)."""
    import drjit as dr

    from lashgen.seeds import stream

    k = int(round(spp ** 0.5))
    if spp < 1 or k * k != spp:
        raise LashgenError(f"image.lash_spp: {spp} must be a square number (1, 4, 9, 16, 25, ...)")
    sensor = scene.sensors()[sensor_index]
    integrator = integrator if integrator is not None else scene.integrator()
    w, h = (int(v) for v in sensor.film().size())
    pixels = np.asarray(pixels, dtype=np.int64)
    sums, counts = np.zeros((len(pixels), 3)), np.zeros(len(pixels))
    per_chunk = max(1, chunk_rays // spp)
    for c, c0 in enumerate(range(0, len(pixels), per_chunk)):
        px = pixels[c0:c0 + per_chunk]
        n = len(px)
        # The pixel positions come in as arrays and the samples go back to numpy unsummed: a
        # gather from, or a scatter into, an array of n pixels would compile n into the kernel
        # (drjit's bounds checks), and every sample would compile its own path tracer (~1.5 s).
        rng = stream(seed, "render.lash_samples", c)
        pix = np.repeat(px, spp)
        sub = np.tile(np.arange(spp), n)
        jitter = rng.random((2, n * spp))
        x = (pix % w + (sub % k + jitter[0]) / k) / w
        y = (pix // w + (sub // k + jitter[1]) / k) / h
        sampler = mi.load_dict({"type": "independent", "sample_count": spp})
        # the seed is read from memory, not compiled in, so every sample runs the same kernel
        sampler.seed(dr.opaque(mi.UInt32, render_seed(seed, "render.lash_samples", c)), n * spp)
        ray, weight = sensor.sample_ray_differential(0.0, 0.5, mi.Point2f(_floats(mi, x), _floats(mi, y)),
                                                     sampler.next_2d())
        ray.scale_differential(dr.rsqrt(spp))
        colour, _, _ = integrator.sample(scene, sampler, ray, None, True)
        colour = mi.Color3f(colour) * mi.Color3f(weight)
        dr.eval(colour)
        rgb = np.stack([np.asarray(colour.x), np.asarray(colour.y), np.asarray(colour.z)], 1).reshape(n, spp, 3)
        # a rare NaN sample (the skin's BSDFs at grazing angles) is left out of its pixel's mean
        finite = np.isfinite(rgb).all(axis=2)
        sums[c0:c0 + n] = np.where(finite[..., None], rgb, 0.0).sum(axis=1)
        counts[c0:c0 + n] = finite.sum(axis=1)
    return sums, counts


def add_lash_samples(mi, scene, image, base_spp, pixels, spp, seed, *, sensor_index=0, integrator=None):
    """``image`` (h, w, 3, the render at ``base_spp``) with ``spp`` more samples averaged into
    each pixel of ``pixels``: (base_spp * value + sum) / (base_spp + finite samples)."""
    out = np.array(image, dtype=np.float32, copy=True)
    if spp <= 0 or len(pixels) == 0:
        return out
    sums, counts = trace_pixels(mi, scene, pixels, spp, seed, sensor_index=sensor_index, integrator=integrator)
    flat = out.reshape(-1, 3)
    flat[pixels] = ((flat[pixels] * base_spp + sums) / (base_spp + counts)[:, None]).astype(np.float32)
    return out
