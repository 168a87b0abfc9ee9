"""Labels rendered from the same scene as the RGB image.

A label pass casts the camera's own rays (same thin lens, ``subsamples`` jittered
positions per pixel on a stratified grid, random lens points) into the scene and records
the first hit of each:
- alpha matte = fraction of a pixel's rays whose first hit is a lash (fractional coverage,
  defocus included, matching the box-filtered RGB render);
- instance id = the lash hit most often in the pixel (16-bit, 0 = no lash, lash i -> i + 1);
- class = 1 upper / 2 lower lash of that instance, 0 none;
- depth = mean distance along the view axis of the pixel's first hits (mm, 0 = nothing).
Keypoints (roots, tips) and centre lines are projected with the camera model; a point is
visible when the straight line from the lens centre reaches it without hitting the eye
region first (lashes do not hide keypoints).
"""

from dataclasses import dataclass

import numpy as np


@dataclass
class Labels:
    alpha: np.ndarray      # (h, w) float32 in [0, 1]
    instances: np.ndarray  # (h, w) uint16
    classes: np.ndarray    # (h, w) uint8
    depth: np.ndarray      # (h, w) float32, mm


def _shape_id(mi, shape):
    import drjit as dr

    return int(np.asarray(dr.reinterpret_array(mi.UInt32, mi.ShapePtr(shape)))[0])


def label_pass(mi, scene, info, camera, *, sensor_index=0, subsamples=16, seed=0, rows_per_chunk=96):
    """Alpha matte, instance ids, classes and depth of one view (see module docstring).

    Rays are generated and reduced per pixel inside drjit; only per-pixel sums and the
    lash ids of lash hits come back to numpy."""
    import drjit as dr

    sensor = scene.sensors()[sensor_index]
    w, h = camera.width, camera.height
    k = int(np.ceil(np.sqrt(subsamples)))
    k2 = k * k
    lash_id = _shape_id(mi, info.lash_shape) if info.lash_shape is not None else 0xFFFFFFFF
    n_lash_segments = info.lash_count * info.segments_per_lash
    origin = mi.Point3f(*[float(x) for x in camera.origin])
    forward = mi.Vector3f(*[float(x) for x in camera.forward])
    alpha = np.zeros((h, w), np.float32)
    inst = np.zeros((h, w), np.uint16)
    depth = np.zeros((h, w), np.float32)
    for r0 in range(0, h, rows_per_chunk):
        r1 = min(h, r0 + rows_per_chunk)
        npx = (r1 - r0) * w
        idx = dr.arange(mi.UInt32, npx * k2)
        pix = idx // k2
        sub = idx % k2
        stream = ((int(seed) * 1000003 + r0) & 0xFFFFFFFF) << 32  # a distinct stream per (seed, chunk)
        sampler = mi.PCG32(size=npx * k2, initstate=mi.UInt64(idx) + mi.UInt64(stream))
        px = mi.Float(pix % w)
        py = mi.Float(pix // w + r0)
        x = (px + (mi.Float(sub % k) + sampler.next_float32()) / k) / w
        y = (py + (mi.Float(sub // k) + sampler.next_float32()) / k) / h
        lens = mi.Point2f(sampler.next_float32(), sampler.next_float32())
        ray, _ = sensor.sample_ray(0.0, 0.5, mi.Point2f(x, y), lens)
        pi = scene.ray_intersect_preliminary(ray)
        valid = dr.isfinite(pi.t)
        is_lash = valid & (dr.reinterpret_array(mi.UInt32, pi.shape) == lash_id) & (pi.prim_index < n_lash_segments)
        # view-axis distance of each hit, summed per pixel with the hit count
        d = dr.dot(ray.o - origin, forward) + dr.select(valid, pi.t, 0.0) * dr.dot(ray.d, forward)
        cover = dr.zeros(mi.Float, npx)
        dsum = dr.zeros(mi.Float, npx)
        dcnt = dr.zeros(mi.Float, npx)
        dr.scatter_reduce(dr.ReduceOp.Add, cover, dr.select(is_lash, 1.0, 0.0), pix)
        dr.scatter_reduce(dr.ReduceOp.Add, dsum, dr.select(valid, d, 0.0), pix)
        dr.scatter_reduce(dr.ReduceOp.Add, dcnt, dr.select(valid, 1.0, 0.0), pix)
        lash_of_ray = dr.select(is_lash, pi.prim_index // info.segments_per_lash + 1, 0)
        dr.eval(cover, dsum, dcnt, lash_of_ray)
        alpha[r0:r1] = (np.asarray(cover) / k2).reshape(r1 - r0, w)
        cnt = np.asarray(dcnt)
        depth[r0:r1] = np.where(cnt > 0, np.asarray(dsum) / np.maximum(cnt, 1), 0.0).reshape(r1 - r0, w)
        # majority lash per pixel over its lash hits
        lr = np.asarray(lash_of_ray)
        hit = np.nonzero(lr)[0]
        if len(hit):
            key = (hit // k2).astype(np.int64) * (info.lash_count + 1) + lr[hit]
            uk, cnt_k = np.unique(key, return_counts=True)
            kp = uk // (info.lash_count + 1)
            order = np.lexsort((-cnt_k, kp))
            first = np.ones(len(order), bool)
            first[1:] = kp[order][1:] != kp[order][:-1]
            best = order[first]
            tile = np.zeros(npx, np.uint16)
            tile[kp[best]] = (uk[best] % (info.lash_count + 1)).astype(np.uint16)
            inst[r0:r1] = tile.reshape(r1 - r0, w)
    classes = np.zeros((h, w), np.uint8)
    has = inst > 0
    classes[has] = info.eyelid[inst[has].astype(np.int64) - 1] + 1
    return Labels(alpha=alpha, instances=inst, classes=classes, depth=depth)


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
    lash_id = _shape_id(mi, info.lash_shape) if info.lash_shape is not None else -1
    blocked = np.zeros(len(pts), bool)
    start = np.broadcast_to(origin, pts.shape).astype(np.float64).copy()
    remaining = dist.copy()
    active = np.ones(len(pts), bool)
    import drjit as dr

    for _ in range(8):  # step through lashes in the way (they do not hide keypoints)
        if not active.any():
            break
        idx = np.nonzero(active)[0]
        ray = mi.Ray3f(mi.Point3f(start[idx].T.astype(np.float32)), mi.Vector3f(d[idx].T.astype(np.float32)))
        ray.maxt = mi.Float(np.maximum(remaining[idx] - tolerance, 1e-4).astype(np.float32))
        si = scene.ray_intersect(ray)
        valid = np.asarray(si.is_valid())
        ids = np.asarray(dr.reinterpret_array(mi.UInt32, si.shape))
        t = np.asarray(si.t)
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
