"""The differentiable lash renderer of the appearance fit (Mitsuba / drjit).

Forward model of a photo, per camera sample (thin lens, box pixel filter): if the ray's
first hit is a lash, the lash's radiance under the capture's lights (first vertex: light
sampling with MIS plus one BSDF-sampled continuation traced by Mitsuba's ``path``
integrator); otherwise the lash-free background at that pixel (the inpainted photo).
A pixel is the mean of its samples: alpha-compositing of path-traced lashes over the
background, with depth of field from the lens samples.

Gradients:
- colour (albedo, or absorption sigma_a from melanin): automatic differentiation of the
  first-vertex BSDF evaluations (the sampled directions and the continuation are
  detached), through the bitmap texture that holds one row per lash segment;
- radius: thin-lens silhouette (edge) sampling on the true geometry. For a lens point a
  the lash (B-spline tube c(t), radius r(t)) covers {x(c + s m) : |s| < r}, m the unit
  vector across the lash as seen from a; by Reynolds transport
      dI(p)/dr_k = E_a sum_side int dt |det(dx/dt, dx/ds)| [pix(x_edge) = p]
                   (L_in - L_out) B_k(t)
  with L_in the composite value across the lash (averaged over its width, which folds
  the interior term of a shaded cylinder into the edge term) and L_out just outside the
  silhouette, both traced like the forward model, so occlusion, lens blur and lighting
  are those of the render itself.

Only the pixels near the lashes are rendered (``SparseView``).
"""

import numpy as np

from lashgen.render.behind import step_past_lashes
from lashgen.render.curves import bspline_basis, bspline_interpolation_matrix
from lashgen.model.profiles import hat_basis
from lashgen.model.prior import EUMELANIN_SIGMA_A, PHEOMELANIN_SIGMA_A
from lashgen.render.scene import MIN_CURVE_RADIUS_MM
from lashgen.seeds import render_seed, stream


# Lashes a point of the eye may be seen through for its light to be read off the photo: a
# lash in front of another in front of the skin is rare; 2 covers it, deeper stacks are traced
_PHOTO_SKIPS = 2
# Camera-space depth (mm) below which a point counts as at the camera: guards the division
# of the projection; every scene point is >= NEAR_CLIP_MM (1 mm) away
_MIN_DEPTH_MM = 1e-6
# Edge sampling: L_out is traced at 1.03 r from the centre line, 3 % outside the silhouette:
# off the lash for every radius, yet well inside the pixel the edge falls in (lashes are 1-8 px
# wide at native resolution, so 3 % of a radius is < 0.15 px)
_OUTSIDE_EDGE = 1.03
# Central-difference step (mm) of the edge's pixel Jacobian: 0.1 um, 1/100 of the thinnest lash
# radius allowed (0.004 mm), where the projection is linear to float64 precision
_JACOBIAN_STEP_MM = 1e-4
# Rays per drjit launch: chunks of this many pixels x spp (forward), samples (edges) or rays
# (irradiance) keep one launch's memory around 1-2 GB on the LLVM backend at the fit's spp
_RENDER_CHUNK_PIXELS = 60_000
_EDGE_CHUNK = 300_000
_IRRADIANCE_CHUNK_RAYS = 1 << 21


class FitLashes:
    """Lash centre lines and the linear maps from per-lash profiles (6 control points along
    the lash) to what Mitsuba renders.

    points : (n, M, 3) mm, M points per lash equally spaced in arc length, root first
    """

    def __init__(self, points):
        self.points = np.asarray(points, dtype=np.float64)
        self.n, self.m = self.points.shape[:2]
        self.to_ctrl = bspline_interpolation_matrix(self.m)  # (M + 2, M): points -> B-spline control points
        self.ctrl_xyz = np.einsum("km,nmd->nkd", self.to_ctrl, self.points)
        self.ctrl_w = self.to_ctrl @ hat_basis(np.linspace(0, 1, self.m))  # (M + 2, 6)
        self.seg_w = hat_basis((np.arange(self.m - 1) + 0.5) / (self.m - 1))  # (M - 1, 6)
        self.segments = self.m - 1

    def control_points(self, radius):
        """(n, M + 2, 4) control points of radius profiles (n, 6), mm."""
        r = np.einsum("kp,np->nk", self.ctrl_w, radius)
        return np.concatenate([self.ctrl_xyz, np.maximum(r, MIN_CURVE_RADIUS_MM)[..., None]], axis=-1)

    def rows(self, profile):
        """Texture rows (n * (M - 1), C) of per-lash profiles (n, 6, C) at segment middles."""
        return np.einsum("sp,npc->nsc", self.seg_w, profile).reshape(-1, profile.shape[-1])

    def rows_grad(self, g_rows):
        """Gradient w.r.t. profiles (n, 6, C) of a gradient w.r.t. texture rows."""
        g = g_rows[: self.n * self.segments].reshape(self.n, self.segments, -1)
        return np.einsum("sp,nsc->npc", self.seg_w, g)

    def ctrl_grad(self, g_ctrl):
        """Gradient w.r.t. radius profiles (n, 6) of one w.r.t. control-point radii (n, M+2)."""
        return np.einsum("kp,nk->np", self.ctrl_w, g_ctrl)


def sigma_grad_to_melanin(g):
    """Gradient (S, 2) w.r.t. eumelanin, pheomelanin of one (S, 3) w.r.t. the absorption
    ``lashgen.model.prior.melanin_sigma_a`` makes of them (its adjoint)."""
    return np.stack([g @ EUMELANIN_SIGMA_A, g @ PHEOMELANIN_SIGMA_A], axis=-1)


def texture_tensor(mi, rows):
    a = np.asarray(rows, dtype=np.float32)
    return mi.TensorXf(np.ascontiguousarray(np.repeat(a[:, None, :], 2, axis=1)))


class SparseView:
    """One view of the fit: the pixels near the lashes, their photo and background values,
    and the renderer of those pixels (forward and colour gradients) and of the radius
    gradient (edge sampling)."""

    def __init__(self, mi, scene, sensor_index, camera, pixels, photo, background, *, exposure, info,
                 max_depth=4, photo_indirect=True):
        import drjit as dr

        self.mi, self.dr = mi, dr
        self.scene = scene
        self.sensor = scene.sensors()[sensor_index]
        self.camera = camera
        self.pixels = np.asarray(pixels, dtype=np.int64)  # (P, 2) x, y
        self.photo = np.asarray(photo, dtype=np.float64)  # (P, 3)
        self.background_full = np.asarray(background, dtype=np.float32)  # (h, w, 3)
        self.exposure = float(exposure)
        self.info = info
        # the continuation after the first (lash) vertex, which _lash_radiance shades itself:
        # one bounce less, so a path is at most max_depth long as in Mitsuba's own path tracer
        self.cont = mi.load_dict({"type": "path", "max_depth": max(1, max_depth - 1)})
        self.ctx = mi.BSDFContext()
        h, w = self.background_full.shape[:2]
        self._bg = [mi.Float(np.ascontiguousarray(self.background_full[..., c].ravel())) for c in range(3)]
        from lashgen.render.labels import shape_id

        self.lash_id = shape_id(mi, info.lash_shape)  # the lash shape's id in ray hits
        self._real_segments = info.lash_count * info.segments_per_lash
        self.photo_indirect = bool(photo_indirect)
        self._w2c = [[float(x) for x in row] for row in camera.world_to_camera()]
        self._eye_point = mi.Point3f(*[float(x) for x in camera.origin])

    # -- the composite value of a camera ray ----------------------------------------------
    def _lash_radiance(self, si, sampler, active):
        mi, dr = self.mi, self.dr
        scene, ctx = self.scene, self.ctx
        bsdf = si.bsdf()
        with dr.suspend_grad():
            ds, em_w = scene.sample_emitter_direction(si, sampler.next_2d(), True, active)
        wo = si.to_local(ds.d)
        a_nee = active & (ds.pdf > 0)
        f_nee, pdf_b = bsdf.eval_pdf(ctx, si, wo, a_nee)
        mis_nee = dr.detach(dr.select(ds.delta, 1.0, ds.pdf / (ds.pdf + pdf_b)))
        L = dr.select(a_nee, f_nee * em_w * mis_nee, 0.0)
        with dr.suspend_grad():
            bs, _ = bsdf.sample(ctx, si, sampler.next_1d(), sampler.next_2d(), active)
        f_bs, pdf_bs = bsdf.eval_pdf(ctx, si, bs.wo, active)
        ok = active & (pdf_bs > 0)
        w_bs = dr.select(ok, f_bs / dr.detach(pdf_bs), 0.0)
        with dr.suspend_grad():
            ray2 = si.spawn_ray(si.to_world(bs.wo))
            si2 = scene.ray_intersect(ray2, ok)
            from_photo, l_photo = self._photo_radiance(si2, ok) if self.photo_indirect else (mi.Bool(False), 0.0)
            traced = ok & ~from_photo
            lp, _, _ = self.cont.sample(scene, sampler, mi.RayDifferential3f(ray2), None, traced)
            le2 = si2.emitter(scene).eval(si2, traced)
            ds2 = mi.DirectionSample3f(scene, si2, si)
            p_em2 = scene.pdf_emitter_direction(si, ds2, traced)
            mis_bs = dr.select(traced, pdf_bs / (pdf_bs + p_em2), 0.0)
            # the continuation counts the emission it hits first with weight 1: re-weight it
            lind = dr.select(traced, lp - le2 + le2 * mis_bs, 0.0)
            lind = dr.select(from_photo, l_photo, lind)
        return L + w_bs * lind

    def _photo_radiance(self, si2, active):
        """Light reaching a lash from the eye region, read off the photo: where the lash's
        continuation ray hits a point of the eye that this view sees (nothing but lashes
        between it and the camera), the lash-free background there, in scene units, is the
        radiance leaving it (skin taken as diffuse, so its radiance towards the lash is that
        towards the camera). Above all it is the light behind a lash that its
        transmission lobes carry to the camera, which a grey stand-in eye gets wrong.
        Returns (used, radiance); elsewhere the continuation is path traced."""
        mi, dr = self.mi, self.dr
        rt = self._w2c
        p = si2.p
        cx, cy, cz = [rt[i][0] * p.x + rt[i][1] * p.y + rt[i][2] * p.z + rt[i][3] for i in range(3)]
        w, h = int(self.camera.width), int(self.camera.height)
        f = float(self.camera.focal_px)  # a numpy scalar here would pull the rays to the host
        z = dr.maximum(cz, _MIN_DEPTH_MM)
        u, v = f * cx / z + w / 2, f * cy / z + h / 2
        u, v = dr.select(dr.isfinite(u), u, -1.0), dr.select(dr.isfinite(v), v, -1.0)
        is_eye = si2.is_valid() & (dr.reinterpret_array(mi.UInt32, si2.shape) != self.lash_id)
        use = active & is_eye & (cz > 0) & (u >= 0) & (u < w) & (v >= 0) & (v < h)
        back = step_past_lashes(mi, self.scene, si2.spawn_ray_to(self._eye_point), self.lash_id,
                                max_skips=_PHOTO_SKIPS, active=use)
        use &= ~self.scene.ray_test(back, use)
        flat = mi.UInt32(dr.clip(mi.Int32(v), 0, h - 1)) * w + mi.UInt32(dr.clip(mi.Int32(u), 0, w - 1))
        radiance = mi.Color3f(*[dr.gather(mi.Float, self._bg[c], flat, use) for c in range(3)]) / self.exposure
        return use, radiance

    def _composite(self, ray, pixel, sampler):
        """Lash radiance where the ray's first hit is a lash, else the background at the
        (flat) pixel index."""
        mi, dr = self.mi, self.dr
        si = self.scene.ray_intersect(ray)
        is_lash = si.is_valid() & (dr.reinterpret_array(mi.UInt32, si.shape) == self.lash_id) \
            & (si.prim_index < self._real_segments)
        lash = self._lash_radiance(si, sampler, is_lash) * self.exposure
        lash = dr.select(dr.isfinite(lash), lash, 0.0)  # rare NaNs from degenerate continuations
        bg = mi.Color3f(*[dr.gather(mi.Float, self._bg[c], pixel) for c in range(3)])
        return dr.select(is_lash, lash, bg)

    def _camera_rays(self, px, spp, seed):
        """(sampler, pixel index of each sample, thin-lens camera rays): spp rays per pixel
        of px (m, 2), each jittered uniformly inside its pixel (box filter)."""
        mi, dr = self.mi, self.dr
        w, h = self.camera.width, self.camera.height
        n = len(px) * spp
        sampler = mi.load_dict({"type": "independent"})
        sampler.seed(int(seed), n)
        pid = dr.arange(mi.UInt32, n) // spp
        fx = dr.gather(mi.Float, mi.Float(px[:, 0].astype(np.float32)), pid)
        fy = dr.gather(mi.Float, mi.Float(px[:, 1].astype(np.float32)), pid)
        jit = sampler.next_2d()
        pos = mi.Point2f((fx + jit.x) / w, (fy + jit.y) / h)
        with dr.suspend_grad():
            ray, _ = self.sensor.sample_ray(0.0, sampler.next_1d(), pos, sampler.next_2d())
        return sampler, pid, ray

    # -- forward render of the view's pixels (and colour gradients) -------------------------
    def render(self, *, spp, seed, adjoint=None, refresh=None, decorrelate=True, subset=None, 
               chunk=_RENDER_CHUNK_PIXELS):
        """Rendered values (P, 3) of the view's pixels. With ``adjoint(values, slice) ->
        (m, 3)``, back-propagates sum(adjoint * values) into grad-enabled scene parameters.
        decorrelate: the adjoint of even samples is computed from the odd samples' image and
        vice versa, so that the L1 gradient carries no incentive to shrink Monte Carlo
        noise (the fit's default); False gives the exact derivative of this render's own
        L1 (what a finite-difference check measures). subset: indices of the pixels to
        render (default all); the adjoint then receives those indices."""
        mi, dr = self.mi, self.dr
        w, h = self.camera.width, self.camera.height
        which = np.arange(len(self.pixels)) if subset is None else np.asarray(subset)
        out = np.zeros((len(which), 3))
        halves = [np.zeros((len(which), 3)) for _ in range(2)]
        for c0 in range(0, len(which), chunk):
            sl = slice(c0, min(len(which), c0 + chunk))
            px = self.pixels[which[sl]]
            m = len(px)
            n = m * spp
            sampler, pid, ray = self._camera_rays(px, spp, render_seed(seed, "appearance.chunk", c0 // chunk))
            flat = dr.gather(mi.UInt32, mi.UInt32((px[:, 1] * w + px[:, 0]).astype(np.uint32)), pid)
            if refresh is not None and adjoint is not None:
                refresh()  # re-attach grad-enabled textures for this chunk's kernels
            value = self._composite(ray, flat, sampler)
            dr.eval(value)
            mean = [dr.block_reduce(dr.ReduceOp.Add, value[k], spp) / spp for k in range(3)]
            parity = dr.arange(mi.UInt32, n) % 2
            half = [[dr.block_reduce(dr.ReduceOp.Add, dr.select(parity == q, value[k], 0.0), spp) * (2.0 / spp)
                     for k in range(3)] for q in range(2)]
            dr.eval(mean, half)
            out[sl] = np.stack([np.asarray(x) for x in mean], axis=1)
            for q in range(2):
                halves[q][sl] = np.stack([np.asarray(x) for x in half[q]], axis=1)
            if adjoint is not None:
                idx = which[sl]
                if decorrelate:
                    g_even = adjoint(halves[1][sl], idx).astype(np.float32)  # from the odd samples
                    g_odd = adjoint(halves[0][sl], idx).astype(np.float32)
                else:
                    g_even = g_odd = adjoint(out[sl], idx).astype(np.float32)
                obj = 0.0
                for k in range(3):
                    ge = dr.gather(mi.Float, mi.Float(g_even[:, k]), pid)
                    go = dr.gather(mi.Float, mi.Float(g_odd[:, k]), pid)
                    obj += dr.sum(dr.select(parity == 0, ge, go) * value[k] / spp)
                dr.backward(obj, flags=dr.ADFlag.Default | dr.ADFlag.AllowNoGrad)
        return out

    def set_background(self, background):
        """Replace the view's background image (h, w, 3)."""
        self.background_full = np.asarray(background, dtype=np.float32)
        self._bg = [self.mi.Float(np.ascontiguousarray(self.background_full[..., c].ravel())) for c in range(3)]

    def irradiance_behind(self, *, spp, seed, pixels=None, chunk=_IRRADIANCE_CHUNK_RAYS):
        """(Q,) direct irradiance at the surface each pixel sees through the lashes: camera
        rays step past lash hits, then one light sample with its shadow ray (lashes cast
        shadows). With the same seed and the lashes shrunk to nothing it gives the unshadowed
        value, so the ratio of the two is the lashes' shadow on the background.
        pixels: (Q, 2) x, y (default the view's own)."""
        mi, dr = self.mi, self.dr
        pixels = self.pixels if pixels is None else np.asarray(pixels, dtype=np.int64)
        out = np.zeros(len(pixels))
        per = max(1, chunk // spp)
        for c0 in range(0, len(pixels), per):
            px = pixels[c0:c0 + per]
            sampler, _, ray = self._camera_rays(px, spp, render_seed(seed, "appearance.shadow_chunk", c0 // per))
            with dr.suspend_grad():
                ray = step_past_lashes(mi, self.scene, ray, self.lash_id)
                si = self.scene.ray_intersect(ray)
                ok = si.is_valid()
                ds, em_w = self.scene.sample_emitter_direction(si, sampler.next_2d(), True, ok)
                cos = dr.abs(dr.dot(si.n, ds.d))
                e = dr.select(ok, (em_w.x + em_w.y + em_w.z) * cos, 0.0)
                mean = dr.block_reduce(dr.ReduceOp.Add, e, spp) / spp
                dr.eval(mean)
            out[c0:c0 + len(px)] = np.asarray(mean)
        return out

    # -- radius gradient by thin-lens edge sampling ------------------------------------------
    def radius_gradient(self, lashes, radius, adjoint_image, *, samples_per_segment=300, seed=0, chunk=_EDGE_CHUNK):
        """d(sum(adjoint_image * image)) / d(radius profiles), (n, 6).

        adjoint_image : (h, w, 3) float, zero outside the view's pixels
        """
        mi, dr = self.mi, self.dr
        cam = self.camera
        rng = stream(seed, "appearance.edge")
        ctrl = lashes.control_points(radius)  # (n, M+2, 4)
        n, k = ctrl.shape[:2]
        segs = k - 3
        total = n * segs * int(samples_per_segment)
        w2c = cam.world_to_camera()
        to_world = np.linalg.inv(np.vstack([w2c, [0, 0, 0, 1]]))
        g_ctrl = np.zeros((n, k))
        h, w = adjoint_image.shape[:2]
        f = cam.focal_px
        focus = cam.focus_distance
        for c0 in range(0, total, chunk):
            m = min(chunk, total - c0)
            seg = rng.integers(0, n * segs, m)
            lash, j = seg // segs, seg % segs
            v = rng.random(m)
            side = np.where(rng.random(m) < 0.5, -1.0, 1.0)
            across = rng.uniform(-1.0, 1.0, m)
            rho = cam.aperture_radius * np.sqrt(rng.random(m))
            phi = 2 * np.pi * rng.random(m)
            # lens point in OpenCV camera coordinates (x right, y down); the disc is symmetric
            lens = np.stack([rho * np.cos(phi), rho * np.sin(phi), np.zeros(m)], axis=1)
            p4 = ctrl[lash[:, None], j[:, None] + np.arange(4)[None]]  # (m, 4, 4)
            pc = np.einsum("ij,mkj->mki", w2c[:, :3], p4[..., :3]) + w2c[:, 3]  # camera coords
            basis, dbasis = bspline_basis(v)
            c = np.einsum("mk,mkd->md", basis, pc)
            r = np.einsum("mk,mk->m", basis, p4[..., 3])
            dc = np.einsum("mk,mkd->md", dbasis, pc)
            view_dir = c - lens
            view_dir /= np.linalg.norm(view_dir, axis=1, keepdims=True)
            across_dir = np.cross(dc, view_dir)
            across_dir /= np.maximum(np.linalg.norm(across_dir, axis=1, keepdims=True), 1e-12)
            across_dir *= side[:, None]
            edge = c + r[:, None] * across_dir

            def project(p):  # through the lens point onto the focus plane, then to pixels
                s = focus / p[:, 2]
                fx = lens[:, 0] + (p[:, 0] - lens[:, 0]) * s
                fy = lens[:, 1] + (p[:, 1] - lens[:, 1]) * s
                return np.stack([f * fx / focus + cam.width / 2, f * fy / focus + cam.height / 2], axis=1)

            x = project(edge)
            d = _JACOBIAN_STEP_MM
            jt = (project(edge + d * dc) - project(edge - d * dc)) / (2 * d)
            jm = (project(edge + d * across_dir) - project(edge - d * across_dir)) / (2 * d)
            det = np.abs(jt[:, 0] * jm[:, 1] - jt[:, 1] * jm[:, 0])
            weight = det * 2.0 * n * segs / total  # 1 / pdf(segment, v, side); mean over lens points
            px = np.floor(x).astype(np.int64)
            ok = (px[:, 0] >= 0) & (px[:, 0] < w) & (px[:, 1] >= 0) & (px[:, 1] < h)
            g_px = np.zeros((m, 3))
            g_px[ok] = adjoint_image[px[ok, 1], px[ok, 0]]
            ok &= np.abs(g_px).sum(axis=1) > 0
            sel = np.nonzero(ok)[0]
            if not len(sel):
                continue
            inside = c[sel] + (across[sel] * r[sel])[:, None] * across_dir[sel]
            outside = c[sel] + (_OUTSIDE_EDGE * r[sel])[:, None] * across_dir[sel]
            flat = np.concatenate([px[sel, 1] * w + px[sel, 0]] * 2)
            origins = np.concatenate([lens[sel]] * 2)
            targets = np.concatenate([inside, outside])
            values = self._trace_camera_space(origins, targets, flat, to_world,
                                              render_seed(seed, "appearance.edge_chunk", c0 // chunk))
            diff = values[: len(sel)] - values[len(sel):]
            contrib = np.sum(g_px[sel] * diff, axis=1) * weight[sel]
            np.add.at(g_ctrl, (lash[sel, None], j[sel, None] + np.arange(4)[None]), contrib[:, None] * basis[sel])
        return lashes.ctrl_grad(g_ctrl)

    def _trace_camera_space(self, origins, targets, flat, to_world, seed):
        """Composite values of rays from ``origins`` towards ``targets`` (OpenCV camera
        coordinates), without gradients."""
        mi, dr = self.mi, self.dr
        o = origins @ to_world[:3, :3].T + to_world[:3, 3]
        t = targets @ to_world[:3, :3].T + to_world[:3, 3]
        d = t - o
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        n = len(o)
        ray = mi.Ray3f(mi.Point3f(*[mi.Float(o[:, i].astype(np.float32)) for i in range(3)]),
                       mi.Vector3f(*[mi.Float(d[:, i].astype(np.float32)) for i in range(3)]))
        sampler = mi.load_dict({"type": "independent"})
        sampler.seed(int(seed), n)
        with dr.suspend_grad():
            value = self._composite(ray, mi.UInt32(flat.astype(np.uint32)), sampler)
            dr.eval(value)
        return np.stack([np.asarray(value[i]) for i in range(3)], axis=1).astype(np.float64)
