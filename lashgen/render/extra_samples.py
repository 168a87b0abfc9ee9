"""More path-traced samples where the image is noisiest: the lashes and the eye's refraction.

A path tracer spends the same samples on every pixel, but at synth's 640x480 the noise is
anything but even (docs/performance.md, "More samples where the noise is"): the pixels seen
through the cornea and the tear film (6 % of the pixels) carry over half of the squared
error, since light reaches the iris behind the cornea only by paths that a light sample
cannot connect through a refracting surface; the lash pixels (8 %), a pixel wide, carry
another tenth. ``extra_sample_counts`` gives those pixels more samples, ``add_samples``
traces them with the scene's own integrator and averages them with the render's. The film's
box filter keeps every sample inside its pixel, so a pixel's value is the mean of its
samples, and the combined mean is as unbiased as the render's.
"""

import numpy as np

from lashgen.errors import LashgenError
from lashgen.render.labels import aligned_floats, shape_id
from lashgen.seeds import render_seed, stream

CHUNK_RAYS = 2_000_000  # rays per launch: bounds the memory of a 2048x1536 view
# the eye's refracting shapes (render.scene): what is seen through them is lit by caustics
REFRACTIVE_SHAPES = ("eye_cornea", "eye_tear_upper", "eye_tear_lower")


def lash_pixels(alpha, threshold):
    """Flat indices of the pixels whose matte is above ``threshold`` (the label pass's alpha)."""
    return np.flatnonzero(np.asarray(alpha).ravel() > threshold)


def _camera_rays(mi, sensor, pixels, k, seed, name, index):
    """Rays through a jittered k x k grid in each flat pixel index (numpy), with the sampler
    that then draws the lens points and paths. The positions come in as arrays, not as a
    gather from a pixel list: a gather from, or a scatter into, an array of n pixels would
    compile n into the kernel (drjit's bounds checks), and every sample would compile its own
    path tracer (~1.5 s)."""
    import drjit as dr

    w, h = (int(v) for v in sensor.film().size())
    n, spp = len(pixels), k * k
    jitter = stream(seed, name, *index).random((2, n * spp))
    pix = np.repeat(pixels, spp)
    sub = np.tile(np.arange(spp), n)
    x = (pix % w + (sub % k + jitter[0]) / k) / w
    y = (pix // w + (sub // k + jitter[1]) / k) / h
    sampler = mi.load_dict({"type": "independent"})
    # the seed is read from memory, not compiled in, so every sample runs the same kernel
    sampler.seed(dr.opaque(mi.UInt32, render_seed(seed, name, *index)), n * spp)
    position = mi.Point2f(aligned_floats(mi, x), aligned_floats(mi, y))
    ray, weight = sensor.sample_ray_differential(0.0, 0.5, position, sampler.next_2d())
    return ray, weight, sampler


def pixels_through(mi, scene, shape_ids, seed, *, sensor_index=0, chunk_rays=CHUNK_RAYS):
    """Flat indices of the pixels where any of 4 camera rays (2 x 2 jittered, random lens
    points) first hits one of the shapes named ``shape_ids`` (those the scene lacks are
    skipped)."""
    import drjit as dr

    sensor = scene.sensors()[sensor_index]
    w, h = (int(v) for v in sensor.film().size())
    ids = [shape_id(mi, s) for s in scene.shapes() if s.id() in shape_ids]
    if not ids:
        return np.zeros(0, np.int64)
    per_chunk = max(1, chunk_rays // 4)
    found = []
    for c, c0 in enumerate(range(0, w * h, per_chunk)):
        px = np.arange(c0, min(w * h, c0 + per_chunk))
        ray, _, _ = _camera_rays(mi, sensor, px, 2, seed, "render.extra_pixels", (c,))
        pi = scene.ray_intersect_preliminary(ray)
        shape = dr.reinterpret_array(mi.UInt32, pi.shape)
        hit = mi.Bool(False)
        for i in ids:
            hit |= dr.isfinite(pi.t) & (shape == dr.opaque(mi.UInt32, i))
        found.append(px[np.asarray(hit).reshape(len(px), 4).any(axis=1)])
    return np.concatenate(found)


def extra_sample_counts(n_pixels, groups):
    """(pixels, spp) groups, one per distinct count: each pixel gets the most that any of the
    given (pixels, spp) pairs asks for (a lash over the iris gets the iris's count)."""
    want = np.zeros(n_pixels, np.int64)
    for px, spp in groups:
        if spp > 0 and len(px):
            want[px] = np.maximum(want[px], spp)
    return [(np.flatnonzero(want == s), int(s)) for s in np.unique(want) if s > 0]


def trace_pixels(mi, scene, pixels, spp, seed, *, group=0, sensor_index=0, integrator=None,
                 chunk_rays=CHUNK_RAYS):
    """Sum of ``spp`` finite path-traced samples in each flat pixel index of ``pixels`` and
    how many were finite: ((n, 3) float64, (n,) float64). The positions in a pixel lie on a
    jittered k x k grid (``spp`` = k * k), the lens points and paths are independent.
    ``integrator``: a loaded Mitsuba integrator (default: the scene's); ``group`` tells
    several calls with one seed apart."""
    import drjit as dr

    k = int(round(spp ** 0.5))
    if spp < 1 or k * k != spp:
        raise LashgenError(f"image.lash_spp / image.eye_spp: {spp} must be a square number (1, 4, 9, 16, 25, ...)")
    sensor = scene.sensors()[sensor_index]
    integrator = integrator if integrator is not None else scene.integrator()
    pixels = np.asarray(pixels, dtype=np.int64)
    sums, counts = np.zeros((len(pixels), 3)), np.zeros(len(pixels))
    per_chunk = max(1, chunk_rays // spp)
    for c, c0 in enumerate(range(0, len(pixels), per_chunk)):
        px = pixels[c0:c0 + per_chunk]
        n = len(px)
        ray, weight, sampler = _camera_rays(mi, sensor, px, k, seed, "render.extra_samples", (group, c))
        ray.scale_differential(dr.opaque(mi.Float, 1.0 / k))  # opaque: one kernel for every spp
        colour, _, _ = integrator.sample(scene, sampler, ray, None, True)
        colour = mi.Color3f(colour) * mi.Color3f(weight)
        dr.eval(colour)
        rgb = np.stack([np.asarray(colour.x), np.asarray(colour.y), np.asarray(colour.z)], 1).reshape(n, spp, 3)
        # a rare NaN sample (the skin's BSDFs at grazing angles) is left out of its pixel's mean
        finite = np.isfinite(rgb).all(axis=2)
        sums[c0:c0 + n] = np.where(finite[..., None], rgb, 0.0).sum(axis=1)
        counts[c0:c0 + n] = finite.sum(axis=1)
    return sums, counts


def add_samples(mi, scene, image, base_spp, groups, seed, *, sensor_index=0, integrator=None):
    """``image`` (h, w, 3, the render at ``base_spp``) with more samples averaged into the
    pixels of each (pixels, spp) group: (base_spp * value + sum) / (base_spp + finite samples)."""
    out = np.array(image, dtype=np.float32, copy=True)
    flat = out.reshape(-1, 3)
    for g, (pixels, spp) in enumerate(groups):
        if spp <= 0 or len(pixels) == 0:
            continue
        sums, counts = trace_pixels(mi, scene, pixels, spp, seed, group=g, sensor_index=sensor_index,
                                    integrator=integrator)
        flat[pixels] = ((flat[pixels] * base_spp + sums) / (base_spp + counts)[:, None]).astype(np.float32)
    return out
