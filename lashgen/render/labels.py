"""Labels rendered from the same scene as the RGB image.

A label pass casts the camera's own rays (same thin lens, jittered positions on a
stratified grid in each pixel, random lens points) into the scene and records the first hit
of each:
- alpha matte = fraction of a pixel's rays whose first hit is a lash (fractional coverage,
  defocus included, matching the box-filtered RGB render);
- instance id = the lash hit most often in the pixel (16-bit, 0 = no lash, lash i -> i + 1);
- class = 1 upper / 2 lower lash of that instance, 0 none;
- depth = distance along the view axis of the nearest first hit in the pixel (mm, 0 = nothing).
Keypoints (roots, tips) and centre lines are projected with the camera model; a point is
visible when the straight line from the lens centre reaches it without hitting the eye
region first (lashes do not hide keypoints).
"""

from dataclasses import dataclass

import numpy as np

from lashgen.seeds import render_seed


@dataclass
class Labels:
    alpha: np.ndarray      # (h, w) float32 in [0, 1]
    instances: np.ndarray  # (h, w) uint16
    classes: np.ndarray    # (h, w) uint8
    depth: np.ndarray      # (h, w) float32, mm


def shape_id(mi, shape):
    import drjit as dr

    return int(np.asarray(dr.reinterpret_array(mi.UInt32, mi.ShapePtr(shape)))[0])


def _cast(mi, scene, sensor, camera, info, pixels, k, seed, pass_index, chunk_index):
    """Cast k*k stratified rays (random lens points) through each pixel of ``pixels``
    (flat indices, numpy). Returns per pixel: lash hits, the nearest view-axis depth (inf
    where nothing was hit) (numpy float arrays), and per ray (numpy): the lash id hit
    (0 = none)."""
    import drjit as dr

    w, h = camera.width, camera.height
    k2 = k * k
    n = len(pixels)
    # the per-sample values are read from memory (dr.opaque), not compiled in as constants, so
    # that every sample's label pass runs the same compiled kernels
    lash_id = dr.opaque(mi.UInt32, shape_id(mi, info.lash_shape) if info.lash_shape is not None else 0xFFFFFFFF)
    n_lash_segments = dr.opaque(mi.UInt32, info.lash_count * info.segments_per_lash)
    idx = dr.arange(mi.UInt32, n * k2)
    local = idx // k2
    sub = idx % k2
    pix = dr.gather(mi.UInt32, mi.UInt32(pixels.astype(np.uint32)), local)
    # a distinct PCG32 stream per (seed, pass, chunk): the named stream's 32-bit seed in the high word
    init = render_seed(seed, "render.label_chunk", pass_index, chunk_index) << 32
    rng = mi.PCG32(size=n * k2, initstate=mi.UInt64(idx) + dr.opaque(mi.UInt64, init))
    x = (mi.Float(pix % w) + (mi.Float(sub % k) + rng.next_float32()) / k) / w
    y = (mi.Float(pix // w) + (mi.Float(sub // k) + rng.next_float32()) / k) / h
    ray, _ = sensor.sample_ray(0.0, 0.5, mi.Point2f(x, y), mi.Point2f(rng.next_float32(), rng.next_float32()))
    pi = scene.ray_intersect_preliminary(ray)
    valid = dr.isfinite(pi.t)
    is_lash = valid & (dr.reinterpret_array(mi.UInt32, pi.shape) == lash_id) & (pi.prim_index < n_lash_segments)
    origin = mi.Point3f(*[dr.opaque(mi.Float, float(v)) for v in camera.origin])
    forward = mi.Vector3f(*[dr.opaque(mi.Float, float(v)) for v in camera.forward])
    d = dr.dot(ray.o - origin, forward) + dr.select(valid, pi.t, 0.0) * dr.dot(ray.d, forward)
    hits = dr.zeros(mi.Float, n)
    nearest = dr.full(mi.Float, np.inf, n)
    dr.scatter_reduce(dr.ReduceOp.Add, hits, dr.select(is_lash, 1.0, 0.0), local)
    dr.scatter_reduce(dr.ReduceOp.Min, nearest, dr.select(valid, d, np.inf), local)
    lash = dr.select(is_lash, pi.prim_index // info.segments_per_lash + 1, 0)
    dr.eval(hits, nearest, lash)
    return np.asarray(hits), np.asarray(nearest), np.asarray(lash)


def _majority(pixel_of_ray, lash_of_ray, n_lashes):
    """(pixels, lash id) with the most hits per pixel among rays that hit a lash."""
    hit = lash_of_ray > 0
    if not hit.any():
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    key = pixel_of_ray[hit].astype(np.int64) * (n_lashes + 1) + lash_of_ray[hit]
    uk, cnt = np.unique(key, return_counts=True)
    kp = uk // (n_lashes + 1)
    order = np.lexsort((-cnt, kp))
    first = np.ones(len(order), bool)
    first[1:] = kp[order][1:] != kp[order][:-1]
    best = order[first]
    return kp[best], uk[best] % (n_lashes + 1)


def label_pass(mi, scene, info, camera, *, sensor_index=0, subsamples=16, seed=0, chunk=400_000):
    """Alpha matte, instance ids, classes and depth of one view (see module docstring).

    Two passes keep it cheap: 4 rays per pixel everywhere (depth, and where lashes are),
    then ``subsamples`` rays in the pixels within 2 pixels of any lash hit, which give the
    matte and the instance ids there. A lash missed by all 4 rays of a pixel and of its
    neighbours would be lost: lashes narrower than ~0.1 px; the matte of such a lash would
    round to 0 anyway."""
    import cv2

    sensor = scene.sensors()[sensor_index]
    w, h = camera.width, camera.height
    n_px = w * h
    coarse_hits, nearest = np.zeros(n_px), np.full(n_px, np.inf)
    all_px = np.arange(n_px)
    for c0 in range(0, n_px, chunk):
        px = all_px[c0:c0 + chunk]
        coarse_hits[px], nearest[px], _ = _cast(mi, scene, sensor, camera, info, px, 2, seed, 0, c0)
    near = cv2.dilate((coarse_hits > 0).reshape(h, w).astype(np.uint8), np.ones((5, 5), np.uint8)).ravel() > 0
    fine_px = np.nonzero(near)[0]
    k = int(np.ceil(np.sqrt(subsamples)))
    alpha = np.zeros(n_px, np.float32)
    inst = np.zeros(n_px, np.uint16)
    per_chunk = max(1, chunk // (k * k))
    for c0 in range(0, len(fine_px), per_chunk):
        px = fine_px[c0:c0 + per_chunk]
        hits, near_d, lash = _cast(mi, scene, sensor, camera, info, px, k, seed, 1, c0)
        alpha[px] = hits / (k * k)
        nearest[px] = np.minimum(nearest[px], near_d)
        where, lid = _majority(np.repeat(px, k * k), lash, info.lash_count)
        inst[where] = lid.astype(np.uint16)
    depth = np.where(np.isfinite(nearest), nearest, 0.0).astype(np.float32)
    inst = inst.reshape(h, w)
    classes = np.zeros((h, w), np.uint8)
    has = inst > 0
    classes[has] = info.eyelid[inst[has].astype(np.int64) - 1] + 1
    return Labels(alpha=alpha.reshape(h, w), instances=inst, classes=classes, depth=depth.reshape(h, w))


def aligned_floats(mi, values):
    """A mi.Float of ``values`` read from a 64-byte aligned copy: drjit compiles the alignment
    of a buffer it reads into the kernel, and numpy's buffers are aligned only by chance."""
    values = np.asarray(values, dtype=np.float32).ravel()
    buf = np.empty(values.size + 16, np.float32)
    start = (-buf.ctypes.data % 64) // 4
    out = buf[start:start + values.size]
    out[:] = values
    return mi.Float(out)


def _vector3(mi, cls, rows):
    """A Mitsuba 3-vector of (n, 3) rows, one aligned buffer per component: one built from a
    (3, n) array would read its rows at offsets n and 2n compiled into the kernel, so every
    point count would compile a kernel of its own."""
    return cls(*(aligned_floats(mi, rows[:, k]) for k in range(3)))


def point_visibility(mi, scene, info, camera, points, *, tolerance=0.05):
    """Whether each world point (..., 3) is seen from the lens centre: inside the image and
    not hidden by the eye region (first non-lash hit farther than the point - tolerance)."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    uv, z = camera.project(pts)
    inside = (z > 0) & (uv[:, 0] >= 0) & (uv[:, 0] < camera.width) & (uv[:, 1] >= 0) & (uv[:, 1] < camera.height)
    origin = camera.origin
    d = pts - origin
    dist = np.linalg.norm(d, axis=1)
    d = d / np.maximum(dist[:, None], 1e-12)
    lash_id = shape_id(mi, info.lash_shape) if info.lash_shape is not None else -1
    blocked = np.zeros(len(pts), bool)
    start = np.broadcast_to(origin, pts.shape).astype(np.float64).copy()
    remaining = dist.copy()
    active = np.ones(len(pts), bool)
    import drjit as dr

    for _ in range(8):  # step through lashes in the way (they do not hide keypoints)
        if not active.any():
            break
        idx = np.nonzero(active)[0]
        ray = mi.Ray3f(_vector3(mi, mi.Point3f, start[idx]), _vector3(mi, mi.Vector3f, d[idx]))
        ray.maxt = aligned_floats(mi, np.maximum(remaining[idx] - tolerance, 1e-4))
        si = scene.ray_intersect(ray)
        valid, ids, t = si.is_valid(), dr.reinterpret_array(mi.UInt32, si.shape), si.t
        dr.eval(valid, ids, t)  # one kernel for the three
        valid, ids, t = np.asarray(valid), np.asarray(ids), np.asarray(t)
        hit_lash = valid & (ids == lash_id)
        blocked[idx[valid & ~hit_lash]] = True
        cont = idx[hit_lash]
        step = t[hit_lash] + 1e-3
        start[cont] += d[cont] * step[:, None]
        remaining[cont] -= step
        active[:] = False
        active[cont] = remaining[cont] > tolerance
    shape = np.asarray(points).shape[:-1]
    return (inside & ~blocked).reshape(shape), uv.reshape(shape + (2,)), z.reshape(shape)
