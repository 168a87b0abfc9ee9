"""Lash thickness and colour from multi-view photos by differentiable rendering with depth
of field (paper section 3.6).

Per view: the lashes are removed from the photo by inpainting under a dilated mask of the
projected strands; the lashes are rendered (thin-lens camera, the capture's lights) over
that background; the L1 distance to the photo over the pixels near the lashes is the
loss. Per lash, 6 control points of radius and of colour along the lash are optimised
with Adam on their logarithms, from radius 0.02 mm and albedo 0.1 (the paper's start).

Colour models:
- ``diffuse``: an albedo per view, as the paper, so that highlights one view sees do not
  leak into the others; the final albedo is the mean of the darkest quarter of the views
  that see the lash (``darkest_views_albedo``).
- ``hair``: eumelanin and pheomelanin of Mitsuba's ``hair`` BSDF, shared by all views
  (its specular lobes are physical), needing the capture's lights; moved as a level per
  eyelid plus per-control-point deviations, with little momentum (``MelaninLevels``).
See ``lashgen.appearance.render_fit`` for the renderer and its gradients.
"""

from dataclasses import dataclass, field
from pathlib import Path
import sys
import time

import numpy as np

from lashgen.errors import LashgenError
from lashgen.model.lashset import LID_CODE
from lashgen.model.params import LASH_MODELS, LIDS
from lashgen.model.prior import melanin_sigma_a
from lashgen.model.profiles import N_CONTROL, hat_basis

POINTS = 16  # centre-line points per lash in the fit (15 curve segments)
EVAL_PIXELS = 200_000  # pixels per view for the final residual and noise floor
SHADOW_STRIDE = 2  # lash shadows are soft: their ratio is rendered on every 2nd pixel


@dataclass
class AppearanceSettings:
    """Options of the fit. lr and colour_lr are Adam's steps on log radius and log colour
    (0.1 = 10 % per step at first), decayed geometrically by lr_decay by the last iteration; pixel_fraction
    renders a random share of each view's lash pixels per iteration (unbiased, cheaper)."""

    model: str = "diffuse"
    iterations: int = 50
    spp: int = 16
    lr: float = 0.1
    # colours move further than radii: from the paper's 0.1 to a black lash's ~0.002 is 4 log
    # units, so a step of 0.1 decaying 10x (1.5 log units in 40 iterations) cannot get there
    colour_lr: float = 0.3
    # hair model: log melanin = a level per eyelid (Adam step colour_lr, moved by the gradient
    # of all its lashes) + each control point's deviation from it (this smaller step): see
    # MelaninLevels. False: every control point on its own, with step colour_lr
    melanin_levels: bool = True
    deviation_lr: float = 0.1
    lr_decay: float = 0.1
    pixel_fraction: float = 1.0
    views: list | None = None
    views_per_iteration: int = 0  # 0: every view every iteration
    resolution: tuple | None = None
    edge_samples: int = 300  # edge samples per lash segment per view and iteration
    background: str = "inpaint"  # or "true" (synthetic captures: truth/background_<view>.exr)
    init_radius: float = 0.02
    init_albedo: float = 0.1
    init_melanin: tuple = (1.0, 0.1)
    # hair model: pheomelanin held at this multiple of eumelanin (the prior's 0.25 / 2.5);
    # None fits it freely. In dark lashes it adds under 5 % of the absorption, less than
    # RGB photos resolve, so a free pheomelanin wanders and drags eumelanin with it.
    pheomelanin_ratio: float | None = 0.1
    radius_bounds: tuple = (0.004, 0.08)
    max_depth: int = 4
    seed: int = 0
    shadows: bool = True  # darken inpainted backgrounds by the lashes' shadows (needs the eye mesh)
    shadow_spp: int = 8
    shadow_updates: int = 3  # times the shadows are recomputed from the current radii
    # light from the eye onto the lashes read off each view's background where the view sees
    # the point (render_fit.SparseView._photo_radiance), or path traced off a grey eye.
    # None: on for the hair model, whose transmission lobes carry the light behind a lash;
    # off for the diffuse one, where it changed nothing measurable and cost 1.6x per iteration
    photo_indirect: bool | None = None
    # Adam's momentum (beta1) on the colours; None: 0.9 for diffuse, 0.5 for hair. A dark
    # lash's loss is steep on the light side and nearly flat on the dark side (it absorbs
    # almost everything either way), so with 0.9 the momentum gathered on the way down from
    # the light start carries melanin ~25 iterations past the truth, deep into the flat side
    # (4 views, true radii: 2.2x the truth with 0.9, 0.90x with 0.5)
    colour_beta1: float | None = None

    def __post_init__(self):
        if self.model not in LASH_MODELS:
            raise LashgenError(f"--model: {self.model!r} is not one of {', '.join(LASH_MODELS)}")
        if self.photo_indirect is None:
            self.photo_indirect = self.model == "hair"
        if self.colour_beta1 is None:
            self.colour_beta1 = 0.5 if self.model == "hair" else 0.9
        if not 0.0 <= self.colour_beta1 < 1.0:
            raise LashgenError(f"colour_beta1: {self.colour_beta1} must be in [0, 1)")
        if self.iterations < 0:
            raise LashgenError(f"--iterations: {self.iterations} must be >= 0")
        if self.spp < 2:
            raise LashgenError(f"--spp: {self.spp} must be >= 2")
        if not 0.0 < self.pixel_fraction <= 1.0:
            raise LashgenError(f"--pixel-fraction: {self.pixel_fraction} must be in (0, 1]")
        if self.shadow_updates < 0:
            raise LashgenError(f"--shadow-updates: {self.shadow_updates} must be >= 0")
        if self.shadow_spp < 1:
            raise LashgenError(f"shadow_spp: {self.shadow_spp} must be >= 1")
        if self.pheomelanin_ratio is not None and not 0.0 < self.pheomelanin_ratio <= 10.0:
            raise LashgenError(f"--pheomelanin-ratio: {self.pheomelanin_ratio} must be in (0, 10] (or free)")
        if self.background not in ("inpaint", "true"):
            raise LashgenError(f"--background: {self.background!r} is not inpaint or true")


@dataclass
class AppearanceResult:
    radius: np.ndarray  # (n, 6) mm
    albedo: np.ndarray | None  # (n, 6, 3) diffuse model
    melanin: np.ndarray | None  # (n, 6, 2) hair model
    view_albedo: np.ndarray | None  # (V, n, 6, 3) per-view albedos (diffuse)
    seen: np.ndarray  # (V, n) bool
    report: dict = field(default_factory=dict)


def fit_pixel_mask(camera, points, settings):
    """(h, w) bool: the pixels a view's fit renders and scores, those within the largest
    allowed lash radius of a centre line plus 2 px (edges, defocus)."""
    from lashgen.appearance.inpaint import lash_mask

    return lash_mask(camera, points, radius_mm=settings.radius_bounds[1], extra_px=2.0) > 0


def resample_polyline(points, m):
    """m points equally spaced in arc length along a polyline (k, 3)."""
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    t = np.linspace(0.0, s[-1], m)
    return np.stack([np.interp(t, s, points[:, i]) for i in range(3)], axis=1)


def strand_points(strands, source):
    pts = []
    for i, s in enumerate(strands.lashes):
        p = np.asarray(s.points, dtype=np.float64)
        if len(p) < 2 or np.linalg.norm(np.diff(p, axis=0), axis=1).sum() < 0.1:
            raise LashgenError(f"{source}: lashes[{i}]: needs at least 2 points spanning >= 0.1 mm")
        pts.append(resample_polyline(p, POINTS))
    if not pts:
        raise LashgenError(f"{source}: holds no lashes")
    return np.stack(pts)


def parse_pheomelanin_ratio(text):
    """--pheomelanin-ratio: a number, or 'free' (None: pheomelanin fitted on its own)."""
    if text == "free":
        return None
    try:
        return float(text)
    except ValueError:
        raise LashgenError(f"--pheomelanin-ratio: {text!r} is neither a number nor 'free'") from None


class Adam:
    """Adam on a list of arrays; beta1 is one value or one per array."""

    def __init__(self, shapes, beta1=0.9, beta2=0.99):
        self.m = [np.zeros(s) for s in shapes]
        self.v = [np.zeros(s) for s in shapes]
        self.t = 0
        self.beta1 = list(beta1) if np.ndim(beta1) else [beta1] * len(shapes)
        self.beta2 = beta2

    def step(self, params, grads, lrs):
        """One step; ``lrs`` holds one learning rate per parameter array."""
        self.t += 1
        b2 = self.beta2
        out = []
        for k, (p, g, lr) in enumerate(zip(params, grads, lrs)):
            b1 = self.beta1[k]
            self.m[k] = b1 * self.m[k] + (1 - b1) * g
            self.v[k] = b2 * self.v[k] + (1 - b2) * g * g
            mh = self.m[k] / (1 - b1 ** self.t)
            vh = self.v[k] / (1 - b2 ** self.t)
            out.append(p - lr * mh / (np.sqrt(vh) + 1e-12))
        return out


def _progress(it, total, loss, t_iter, quiet):
    if quiet:
        return
    eta = (total - it - 1) * t_iter
    print(f"\rfit-appearance: iteration {it + 1}/{total}  loss {loss:.5f}  {t_iter:.1f} s/it  "
          f"ETA {time.strftime('%H:%M:%S', time.gmtime(eta))}", end="", file=sys.stderr, flush=True)


def fit_appearance(capture_dir, *, strands_path=None, settings=None, quiet=False, initial=None):
    """Fit per-lash radius and colour profiles to a capture. Returns AppearanceResult.

    initial: optional (radius (n, 6), colour) starting state instead of the paper's
    constants, colour (n, 6, 3) albedo or (n, 6, 2) melanin; with 0 iterations the report
    then scores that state (e.g. the truth of a synthetic capture: the best residual a fit
    can reach with these backgrounds)."""
    from lashgen.appearance.inpaint import inpaint, lash_mask
    from lashgen.appearance.render_fit import (FitLashes, SparseView, sigma_grad_to_melanin,
                                        texture_tensor)
    from lashgen.capture import Capture, strands_in_views
    from lashgen.model import read_strands
    from lashgen.render.backend import mitsuba
    from lashgen.image import read_exr

    s = settings or AppearanceSettings()
    cap = Capture.read(capture_dir)
    cap_dir = cap.root
    views = cap.load_views(s.views)
    if s.resolution:
        views = [v.resized(*s.resolution) for v in views]
    strands_path = Path(strands_path) if strands_path else cap.path(cap.strands or "strands.json")
    strands = read_strands(strands_path)
    points = strand_points(strands, strands_path)
    seen = strands_in_views(points, views)
    if not seen.any():
        raise LashgenError(f"{strands_path}: no lash is inside any view (wrong strands file, units or cameras?)")
    lashes = FitLashes(points)
    n = lashes.n
    mi = mitsuba()
    import drjit as dr

    t0 = time.time()
    radius = np.full((n, N_CONTROL), float(s.init_radius))
    if s.model == "diffuse":
        colour = np.full((len(views), n, N_CONTROL, 3), float(s.init_albedo))
    else:
        colour = np.broadcast_to(np.asarray(s.init_melanin, float), (n, N_CONTROL, 2)).copy()
        if s.pheomelanin_ratio is not None:
            colour[..., 1] = s.pheomelanin_ratio * colour[..., 0]
    if initial is not None:
        radius = np.array(initial[0], float).reshape(n, N_CONTROL)
        c0 = np.asarray(initial[1], float)
        colour = np.broadcast_to(c0, colour.shape).copy()
    scene, info, tex_key = _build_fit_scene(mi, cap_dir, cap, views, lashes, radius, colour, s)
    params = mi.traverse(scene)
    exposure = cap.exposure_scale
    import cv2

    fit_views, view_info, holes, inpainted, shadow_px, repeats = [], [], [], [], [], []
    for k, v in enumerate(views):
        near = fit_pixel_mask(v.camera, points, s)
        ys, xs = np.nonzero(near)
        if s.background == "true":
            bg_path = cap_dir / "truth" / f"background_{v.name}.exr"
            if not bg_path.exists():
                raise LashgenError(f"{bg_path}: missing (capture with --backgrounds to fit on true backgrounds)")
            bg = read_exr(bg_path)["RGB"]
            if s.resolution:
                bg = cv2.resize(bg, (v.camera.width, v.camera.height), interpolation=cv2.INTER_AREA)
        else:
            hole = lash_mask(v.camera, points, radius_mm=0.05, extra_px=1.5)
            bg = inpaint(v.image, hole)
            holes.append(hole)
            inpainted.append(bg)
            # where the shadow ratio is needed: the hole and the rim inpainting reads from
            ring = cv2.dilate(hole, np.ones((15, 15), np.uint8))[::SHADOW_STRIDE, ::SHADOW_STRIDE]
            shadow_px.append(np.stack(np.nonzero(ring)[::-1], 1) * SHADOW_STRIDE)
        repeats.append(None if v.repeat is None else v.repeat[ys, xs].astype(np.float64))
        fit_views.append(SparseView(mi, scene, k, v.camera, np.stack([xs, ys], 1), v.image[ys, xs], bg,
                                    exposure=exposure, info=info, max_depth=s.max_depth,
                                    photo_indirect=s.photo_indirect))
        z = v.camera.project(points[seen[k]])[1] if seen[k].any() else np.array([1.0])
        view_info.append({"name": v.name, "pixels": int(len(xs)), "lashes_seen": int(seen[k].sum()),
                          "blur_px_median": float(np.median(v.camera.blur_radius_px(z))),
                          "lash_width_px_median": float(np.median(2 * 0.03 * v.camera.focal_px / z))})
    total_px = sum(len(fv.pixels) for fv in fit_views)
    setup = time.time() - t0

    def set_radius(r):
        params["lashes.control_points"] = mi.Float(np.ravel(_with_sentinel(lashes.control_points(r), info))
                                                   .astype(np.float32))

    def set_state(r, col, view=None):
        set_radius(r)
        params[tex_key] = texture_tensor(mi, _rows(lashes, col, s.model, view, info))
        params.update()

    def refresh():
        params.set_dirty(tex_key)
        params.update()

    # lash shadows on inpainted backgrounds: recomputed from the current radii a few times
    has_eye = bool(cap.eye_mesh) and cap.path(cap.eye_mesh).exists()
    shade = s.shadows and s.background == "inpaint" and has_eye and s.shadow_updates > 0
    shadow_at = set(np.linspace(0, max(s.iterations - 1, 0), s.shadow_updates).astype(int).tolist()) if shade else set()

    def update_shadows(r):
        t = time.time()
        set_radius(r)
        params.update()
        with_l = [fv.irradiance_behind(spp=s.shadow_spp, seed=k, pixels=shadow_px[k])
                  for k, fv in enumerate(fit_views)]
        set_radius(np.full_like(r, 1e-4))  # lashes shrunk to nothing: the unshadowed eye
        params.update()
        for k, fv in enumerate(fit_views):
            without = fv.irradiance_behind(spp=s.shadow_spp, seed=k, pixels=shadow_px[k])
            fv.set_background(lash_shadow_background(shadow_px[k], inpainted[k], holes[k], with_l[k], without,
                                                     stride=SHADOW_STRIDE))
        return time.time() - t

    shadow_seconds = 0.0

    log_r = np.log(radius)
    log_c = np.log(colour)
    tied = s.model == "hair" and s.pheomelanin_ratio is not None
    levels = MelaninLevels(np.array([LID_CODE[st.eyelid] for st in strands.lashes]), seen.any(axis=0),
                           log_c) if s.model == "hair" and s.melanin_levels else None
    shapes = [log_r.shape, log_c.shape] if levels is None else [log_r.shape, *levels.shapes]
    adam = Adam(shapes, beta1=[0.9] + [s.colour_beta1] * (len(shapes) - 1))
    history = []
    rng = np.random.default_rng([s.seed, 5])

    for it in range(s.iterations):
        t_it = time.time()
        r, col = np.exp(log_r), np.exp(log_c)
        if it in shadow_at:
            shadow_seconds += update_shadows(r)
        g_r, g_c = np.zeros_like(r), np.zeros_like(col)
        loss = 0.0
        order = range(len(views)) if not s.views_per_iteration else \
            rng.choice(len(views), min(s.views_per_iteration, len(views)), replace=False)
        scale = len(views) / len(order)  # unbiased when sampling views
        for k in order:
            fv = fit_views[k]
            set_state(r, col, k)
            dr.enable_grad(params[tex_key])
            params.update()
            adj_img = np.zeros((fv.camera.height, fv.camera.width, 3))

            def adjoint(values, idx, fv=fv, adj_img=adj_img):
                g = np.sign(values - fv.photo[idx]) * (scale / (3 * total_px * s.pixel_fraction))
                adj_img[fv.pixels[idx, 1], fv.pixels[idx, 0]] = g  # last call (odd half) is kept
                return g

            subset = _share(rng, len(fv.pixels), s.pixel_fraction)
            img = fv.render(spp=s.spp, seed=it * 131 + k, adjoint=adjoint, refresh=refresh, subset=subset)
            photo = fv.photo if subset is None else fv.photo[subset]
            loss += np.abs(img - photo).sum() / (3 * total_px) * scale / s.pixel_fraction
            g_tex = np.asarray(dr.grad(params[tex_key]))[:, :, :].sum(axis=1)
            dr.disable_grad(params[tex_key])
            params.update()
            g_rows = g_tex[: n * lashes.segments]
            if s.model == "diffuse":
                g_c[k] += lashes.rows_grad(g_rows)
            else:
                g_c += lashes.rows_grad(sigma_grad_to_melanin(g_rows))
            g_r += fv.radius_gradient(lashes, r, adj_img, samples_per_segment=s.edge_samples,
                                      seed=it * 131 + k + 7)
        decay = s.lr_decay ** (it / max(1, s.iterations - 1))
        g_log_c = g_c * col
        if tied:  # pheomelanin = ratio * eumelanin: both move with log eumelanin
            g_log_c = np.stack([g_log_c.sum(-1), np.zeros_like(g_log_c[..., 0])], -1)
        hi = np.log(0.95) if s.model == "diffuse" else np.log(20.0)
        if levels is None:
            log_r, log_c = adam.step([log_r, log_c], [g_r * r, g_log_c], [s.lr * decay, s.colour_lr * decay])
            log_c = np.clip(log_c, np.log(1e-3), hi)
        else:
            log_r, *state = adam.step([log_r, *levels.state], [g_r * r, *levels.gradients(g_log_c)],
                                      [s.lr * decay, s.colour_lr * decay, s.deviation_lr * decay])
            log_c = levels.set(state, np.log(1e-3), hi)
        log_r = np.clip(log_r, np.log(s.radius_bounds[0]), np.log(s.radius_bounds[1]))
        if tied:
            log_c[..., 1] = log_c[..., 0] + np.log(s.pheomelanin_ratio)
        dt = time.time() - t_it
        history.append({"iteration": it, "loss": float(loss), "seconds": dt})
        if levels is not None:
            history[-1]["melanin_level"] = np.exp(levels.level[:, 0]).tolist()
        _progress(it, s.iterations, loss, dt, quiet)
    if not quiet and s.iterations:
        print(file=sys.stderr)
    r, col = np.exp(log_r), np.exp(log_c)
    if shade and not s.iterations:
        shadow_seconds += update_shadows(r)
    # one plain forward render of what an iteration renders (its views, its share of their
    # pixels), for the iteration-cost ratio
    per_iteration = min(s.views_per_iteration or len(views), len(views))
    t_fwd = time.time()
    for k, fv in enumerate(fit_views[:per_iteration]):
        set_state(r, col, k)
        fv.render(spp=s.spp, seed=8001 + k, subset=_share(rng, len(fv.pixels), s.pixel_fraction))
    forward_seconds = time.time() - t_fwd
    # final residual per view and the Monte Carlo noise floors, on at most EVAL_PIXELS random
    # pixels of each view: the renderer's (two seeds of the final state) and, where the
    # capture has second shots, the photos' own (photo vs repeat); see residual_floor
    final, floor, photo_floor = [], [], []
    for k, fv in enumerate(fit_views):
        set_state(r, col, k)
        sub = _share(rng, len(fv.pixels), min(1.0, EVAL_PIXELS / len(fv.pixels)))
        a = fv.render(spp=s.spp, seed=9001 + k, subset=sub)
        b = fv.render(spp=s.spp, seed=9501 + k, subset=sub)
        photo = fv.photo if sub is None else fv.photo[sub]
        final.append(float(np.abs(a - photo).mean()))
        floor.append(float(np.abs(a - b).mean() / np.sqrt(2)))
        view_info[k].update(loss=final[-1], noise_floor=floor[-1])
        if repeats[k] is not None:
            again = repeats[k] if sub is None else repeats[k][sub]
            photo_floor.append(float(np.abs(photo - again).mean() / np.sqrt(2)))
            view_info[k].update(photo_noise_floor=photo_floor[-1],
                                floor=residual_floor(floor[-1], photo_floor[-1]))
    albedo = melanin = view_albedo = None
    if s.model == "diffuse":
        view_albedo = col
        albedo = darkest_views_albedo(col, seen, s.init_albedo)
    else:
        melanin = col
    weights = np.array([len(fv.pixels) for fv in fit_views], float)
    report = {"version": 1, "model": s.model, "iterations": s.iterations, "spp": s.spp,
              "resolution": [views[0].camera.width, views[0].camera.height], "lashes": n,
              "lashes_seen": int(seen.any(axis=0).sum()), "setup_seconds": setup,
              "seconds": time.time() - t0, "loss": float(np.average(final, weights=weights)),
              "noise_floor": float(np.average(floor, weights=weights)), "views": view_info,
              "forward_seconds": forward_seconds, "shadows": bool(shade), "shadow_seconds": shadow_seconds,
              "history": history}
    report["loss_over_renderer_floor"] = report["loss"] / max(report["noise_floor"], 1e-12)
    if len(photo_floor) == len(fit_views):  # every view has a second shot
        report["photo_noise_floor"] = float(np.average(photo_floor, weights=weights))
        report["floor"] = float(np.average([vi["floor"] for vi in view_info], weights=weights))
        report["floor_kind"] = "renderer and photo"
    else:
        report["floor"], report["floor_kind"] = report["noise_floor"], "renderer only (no second shots)"
    report["loss_over_floor"] = report["loss"] / max(report["floor"], 1e-12)
    return AppearanceResult(r, albedo, melanin, view_albedo, seen, report)


class MelaninLevels:
    """The hair fit's melanin as a level per eyelid plus per-control-point deviations:
    log c[i, j] = level[lid[i]] + deviation[i, j] (c (n, 6, 2)).

    Dark lashes absorb almost all light, so a lash's photo barely changes once it is dark
    enough: per control point the loss is nearly flat on the dark side, and independent
    steps from a light start overshoot into that flat region and stay (4 views: eumelanin
    1.5x the truth, 2x at the roots). The level sums the gradient of every lash of its lid
    (the lash-set model's shared look: a lash is a darker or lighter copy of its lid's
    profile), which is far less noisy, so with little momentum (colour_beta1 0.5) it finds
    the lid's melanin quickly and turns back when it overshoots; the deviations then only
    have to move the lashes' own spread, with a smaller step. Lashes no view sees keep the
    level. After each step the seen lashes' mean deviation is moved into the level, so the
    split stays unique."""

    def __init__(self, lid, seen, log_c):
        self.lid = np.asarray(lid, int)  # (n,) index into LIDS
        self.seen = np.asarray(seen, bool)
        self.level = np.stack([log_c[self.lid == k].mean(axis=(0, 1)) if (self.lid == k).any()
                               else np.zeros(log_c.shape[-1]) for k in range(len(LIDS))])  # (lids, channels)
        self.deviation = log_c - self.level[self.lid][:, None, :]

    @property
    def shapes(self):
        return [self.level.shape, self.deviation.shape]

    @property
    def state(self):
        return [self.level, self.deviation]

    def gradients(self, g_log_c):
        """Gradients of level and deviation from that of log c (n, 6, channels)."""
        g_level = np.stack([g_log_c[self.lid == k].sum(axis=(0, 1)) for k in range(len(LIDS))])
        return [g_level, g_log_c]

    def set(self, state, lo, hi):
        """Take Adam's new (level, deviation); returns log c clipped to [lo, hi]."""
        self.level, dev = (np.array(x, float) for x in state)
        for k in range(len(LIDS)):
            m = (self.lid == k) & self.seen
            if m.any():
                shift = dev[m].mean(axis=(0, 1))
                self.level[k] += shift
                dev[self.lid == k] -= shift
        log_c = np.clip(self.level[self.lid][:, None, :] + dev, lo, hi)
        self.deviation = log_c - self.level[self.lid][:, None, :]
        return log_c


def residual_floor(renderer_floor, photo_floor):
    """The L1 residual a perfect model would leave: the fitted render and the photo carry
    independent Monte Carlo (or sensor) noise, each measured as |a - b| / sqrt(2) from two
    renders or two shots, and independent noises add in quadrature. (Combining per-view
    means rather than per-pixel noise levels makes this a slight underestimate, so the
    residual / floor ratio errs high.)"""
    return float(np.hypot(renderer_floor, photo_floor))


def darkest_views_albedo(view_albedo, seen, default=0.1):
    """Each lash's albedo from its per-view fits (V, n, 6, 3): the mean profile of the
    darkest quarter (at least one) of the views that see it, ranked by the lash's mean
    fitted albedo in each view. What a highlight adds is never albedo, so bright views are
    dropped (the paper keeps the darkest view); averaging the darkest few instead of taking
    a per-control-point minimum keeps Monte Carlo noise from biasing the result dark."""
    n = view_albedo.shape[1]
    brightness = np.where(seen, view_albedo.mean(axis=(2, 3)), np.inf)  # (V, n)
    order = np.argsort(brightness, axis=0)
    out = np.full(view_albedo.shape[1:], float(default))
    for i in range(n):
        k = max(1, int(seen[:, i].sum()) // 4)
        if seen[:, i].any():
            out[i] = view_albedo[order[:k, i], i].mean(axis=0)
    return out


def _share(rng, n, fraction):
    """Sorted random indices of a share of n pixels (None: all of them)."""
    if fraction >= 1.0:
        return None
    return np.sort(rng.choice(n, max(1, int(fraction * n)), replace=False))


def lash_shadow_background(pixels, inpainted, hole, with_lashes, without_lashes, *, stride=1):
    """The inpainted background darkened by the lashes' shadows.

    Inpainting fills the hole from its rim, so the fill carries the rim's shadow level but
    none of the shadow the lashes cast inside the hole. With S the shadow ratio on the eye
    behind the lashes (the ratio of the direct irradiance there with and without lashes,
    ``with_lashes / without_lashes`` at ``pixels`` (Q, 2), 1 elsewhere; computed on every
    ``stride``-th pixel, since shadows are soft), the background is inpainted * S / inpaint(S):
    unchanged outside the hole, and inside it the shadow relative to the rim's."""
    import cv2

    from lashgen.appearance.inpaint import inpaint

    h, w = inpainted.shape[:2]
    ratio = np.where(without_lashes > 1e-6, with_lashes / np.maximum(without_lashes, 1e-6), 1.0)
    coarse = np.ones(((h + stride - 1) // stride, (w + stride - 1) // stride), np.float32)
    coarse[pixels[:, 1] // stride, pixels[:, 0] // stride] = np.clip(ratio, 0.0, 1.0)
    coarse = cv2.blur(coarse, (3, 3))  # Monte Carlo noise of the ratio
    shadow = cv2.resize(coarse, (coarse.shape[1] * stride, coarse.shape[0] * stride),
                        interpolation=cv2.INTER_LINEAR)[:h, :w, None]
    fill = inpaint(np.clip(shadow, 0.0, 1.0), hole)
    return inpainted * np.where(hole[..., None] > 0, shadow / np.maximum(fill, 1e-3), 1.0)


def _with_sentinel(ctrl, info):
    """Append the sentinel curve (see scene.write_lash_curves) to the control points."""
    return np.concatenate([ctrl, info.sentinel[None]]) if info.sentinel is not None else ctrl


def _rows(lashes, colour, model, view, info):
    if model == "diffuse":
        rows = lashes.rows(colour[view])
    else:
        melanin = lashes.rows(colour)
        rows = melanin_sigma_a(melanin[:, 0], melanin[:, 1])
    if info.sentinel is not None:
        rows = np.concatenate([rows, np.repeat(rows[-1:], lashes.segments, axis=0)])
    return rows


def _build_fit_scene(mi, cap_dir, cap, views, lashes, radius, colour, s):
    """Mitsuba scene: one thin-lens sensor per view, the lashes as one bsplinecurve shape,
    the eye region as a grey occluder, and the capture's lights (a uniform environment
    when the capture has none)."""
    import os
    import tempfile

    from lashgen.render.curves import curve_file_text
    from lashgen.render.scene import SceneInfo, light_dicts, sensor_dict, bitmap_texture

    work = tempfile.mkdtemp(prefix="lashgen-fit-")
    scene = {"type": "scene", "integrator": {"type": "path", "max_depth": int(s.max_depth)}}
    for k, v in enumerate(views):
        scene[f"sensor_{k:02d}"] = sensor_dict(mi, v.camera, spp=s.spp)
    lights = cap.lights or [{"name": "env", "type": "environment", "top": 1.0, "bottom": 1.0,
                                    "colour_temperature": 6500}]
    scene.update(light_dicts(mi, lights, np.asarray(cap.light_target or [0, 1.5, 11.0], float)))
    info = SceneInfo(lash_count=lashes.n, segments_per_lash=lashes.segments)
    eye_mesh = cap.eye_mesh
    # sentinel curve (see scene.write_lash_curves): a tiny lash 10 m behind the lashes, away
    # from the cameras, where no ray of the fit ever goes
    towards_cameras = np.mean([v.camera.origin for v in views], axis=0) - lashes.points[:, 0].mean(axis=0)
    centre = lashes.points[:, 0].mean(axis=0) - 1e4 * towards_cameras / np.linalg.norm(towards_cameras)
    if eye_mesh and (cap_dir / eye_mesh).exists():
        scene["eye"] = {"type": "obj", "filename": str(cap_dir / eye_mesh),
                        "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.3, 0.25, 0.22]}}}
    sentinel = np.concatenate([centre + np.arange(POINTS + 2)[:, None] * [0, 0, 1e-3],
                               np.full((POINTS + 2, 1), 1e-4)], axis=1)
    info.sentinel = sentinel
    ctrl = _with_sentinel(lashes.control_points(radius), info)
    path = os.path.join(work, "lashes.txt")
    with open(path, "w") as f:
        f.write(curve_file_text(ctrl))
    rows = _rows(lashes, colour, s.model, 0, info)
    tex = bitmap_texture(mi, np.repeat(rows[:, None, :], 2, axis=1), raw=True, nearest=True, wrap="clamp")
    if s.model == "hair":
        bsdf = {"type": "hair", "sigma_a": tex, "longitudinal_roughness": 0.25, "azimuthal_roughness": 0.3,
                "scale_tilt": 2.0}
        key = "lashes.bsdf.sigma_a.data"
    else:
        bsdf = {"type": "diffuse", "reflectance": tex}
        key = "lashes.bsdf.reflectance.data"
    scene["lashes"] = {"type": "bsplinecurve", "filename": path, "bsdf": bsdf}
    sc = mi.load_dict(scene)
    for shape in sc.shapes():
        if not shape.is_mesh():
            info.lash_shape = shape
    return sc, info, key


def write_result(result, strands_path, out_path, *, report_path=None):
    """The fitted strands (same lashes, same order) with radius and albedo / melanin per
    point from the profiles, and the per-view report beside it."""
    from lashgen.model import read_strands, write_strands
    from lashgen.model.strands import Strand, Strands

    src = read_strands(strands_path)
    out = []
    for i, s in enumerate(src.lashes):
        seg = np.linalg.norm(np.diff(s.points, axis=0), axis=1)
        t = np.concatenate([[0.0], np.cumsum(seg)]) / max(seg.sum(), 1e-12)
        w = hat_basis(t)
        radius = w @ result.radius[i]
        albedo = w @ result.albedo[i] if result.albedo is not None else None
        melanin = w @ result.melanin[i] if result.melanin is not None else None
        params = dict(s.params or {})
        params["thickness"] = [float(x) for x in result.radius[i]]
        if albedo is not None:
            params["albedo"] = [[float(c) for c in a] for a in result.albedo[i]]
        if melanin is not None:
            params["eumelanin"] = [float(x) for x in result.melanin[i, :, 0]]
            params["pheomelanin"] = [float(x) for x in result.melanin[i, :, 1]]
        out.append(Strand(s.eyelid, s.points, radius, None if albedo is None else np.clip(albedo, 0, 1), melanin,
                          params))
    write_strands(Strands(out), out_path)
    report_path = Path(report_path) if report_path else Path(out_path).with_suffix(".report.json")
    from lashgen.fileio import write_json

    write_json(report_path, result.report)
    return report_path
