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
import time

import numpy as np

from lashgen.errors import LashgenError
from lashgen.model.lashset import LID_CODE
from lashgen.model.params import LASH_MODELS, LIDS
from lashgen.model.prior import melanin_sigma_a
from lashgen.model.profiles import N_CONTROL, hat_basis
from lashgen.polyline import arc_length, resample
from lashgen.progress import Bar
from lashgen.settings import check, setting
from lashgen.seeds import render_seed, stream

POINTS = 16  # centre-line points per lash in the fit (15 curve segments)
EVAL_PIXELS = 200_000  # pixels per view for the final residual and noise floor
SHADOW_STRIDE = 2  # lash shadows are soft: their ratio is rendered on every 2nd pixel
SHADOW_RIM_PX = 15  # the shadow ratio is rendered over the inpainting hole dilated by 7 px: the rim it reads
# The inpainting hole: every lash drawn with a radius of 0.05 mm (above nearly all lashes: the
# prior's base radius is 0.034 mm, from Na 2006) plus its defocus blur plus 1.5 px of anti-aliasing
INPAINT_RADIUS_MM, INPAINT_EXTRA_PX = 0.05, 1.5
TYPICAL_RADIUS_MM = 0.03  # the report's per-view lash width in px: a lash of the prior's ~0.03 mm radius
# Colour bounds of the optimiser: albedo / melanin never below 1e-3 (a black lash's albedo is
# ~0.002, so the bound never binds on a real one); albedo below 0.95 (a physical reflectance);
# melanin below 20 (8x the prior's default eumelanin 2.5: absorption saturates long before)
MIN_COLOUR, MAX_ALBEDO, MAX_MELANIN = 1e-3, 0.95, 20.0
RADIUS_BETA1 = 0.9  # Adam's momentum on log radius: Kingma & Ba's default
# The light of a capture that records none: a white uniform environment of radiance 1
UNIFORM_ENVIRONMENT = {"name": "env", "type": "environment", "top": 1.0, "bottom": 1.0, "colour_temperature": 6500}
# The fit's sentinel curve (see render.scene.write_lash_curves) sits 10 m behind the lashes, on
# the side away from the cameras, where no ray of the fit goes (the rigs span < 0.5 m)
SENTINEL_DISTANCE_MM = 1e4


@dataclass
class AppearanceSettings:
    """Options of the fit. lr and colour_lr are Adam's steps on log radius and log colour
    (0.1 = 10 % per step at first), decayed geometrically by lr_decay by the last iteration; pixel_fraction
    renders a random share of each view's lash pixels per iteration (unbiased, cheaper).

    The defaults are the settings whose accuracy and time docs/fit-appearance.md reports for
    a native 12-view capture (30 iterations, 8 spp, 10 % of the lash pixels per iteration,
    150 edge samples, 2 shadow updates at 4 spp: diffuse 10 min, hair 16.6 min on 2 cores).
    What trades accuracy for time: iterations (hair melanin 14.7 % at 30, 12.1 % at 40),
    spp and pixel_fraction (noisier gradients), edge_samples (noisier radius gradients)."""

    model: str = setting("diffuse", choices=LASH_MODELS,
                         help="diffuse: albedo per view, darkest views kept; hair: melanin of Mitsuba's hair BSDF")
    iterations: int = setting(30, 0, 100000, help="Adam iterations (more: better melanin, slower)")
    spp: int = setting(8, 2, 4096, help="samples per pixel per iteration")
    lr: float = setting(0.1, 1e-6, 10.0, option=False, help="Adam's step on log radius")
    # colours move further than radii: from the paper's 0.1 to a black lash's ~0.002 is 4 log
    # units, so a step of 0.1 decaying 10x (1.5 log units in 40 iterations) cannot get there
    colour_lr: float = setting(0.3, 1e-6, 10.0, option=False, help="Adam's step on log colour")
    # hair model: log melanin = a level per eyelid (Adam step colour_lr, moved by the gradient
    # of all its lashes) + each control point's deviation from it (this smaller step): see
    # MelaninLevels. False: every control point on its own, with step colour_lr
    melanin_levels: bool = setting(True, option=False, help="hair model: melanin as a level per lid and deviations")
    deviation_lr: float = setting(0.1, 1e-6, 10.0, option=False, help="Adam's step on the deviations from the level")
    lr_decay: float = setting(0.1, 1e-4, 1.0, option=False, help="the steps' geometric decay by the last iteration")
    pixel_fraction: float = setting(0.1, 0.0, 1.0, allowed=(lambda v: v > 0, "above 0"),
                                    help="share of each view's lash pixels rendered per iteration (1: all, slower)")
    views: list | None = setting(None, option=False, help="view names to use (None: all)")
    views_per_iteration: int = setting(0, 0, 10000, help="views sampled per iteration (0: every view)")
    resolution: tuple | None = setting(None, option=False, help="(width, height) to fit at (None: the photos' own)")
    edge_samples: int = setting(150, 1, 100000, help="radius-gradient samples per lash segment")
    background: str = setting("inpaint", choices=("inpaint", "true"),
                              help="inpaint the lashes out, or use truth/background_<view>.exr")
    init_radius: float = setting(0.02, 0.001, 1.0, unit="mm", option=False, help="starting radius")
    init_albedo: float = setting(0.1, 0.001, 1.0, option=False, help="starting albedo (diffuse)")
    init_melanin: tuple = setting((1.0, 0.1), option=False, help="starting (eumelanin, pheomelanin) (hair)")
    # hair model: pheomelanin held at this multiple of eumelanin (the prior's 0.25 / 2.5);
    # None fits it freely. In dark lashes it adds under 5 % of the absorption, less than
    # RGB photos resolve, so a free pheomelanin wanders and drags eumelanin with it.
    pheomelanin_ratio: float | None = setting(0.1, 0.0, 10.0, option=False, allowed=(lambda v: v > 0, "above 0"),
                                              help="hair model: pheomelanin held at this multiple of eumelanin")
    radius_bounds: tuple = setting((0.004, 0.08), option=False, unit="mm", help="radii the fit may reach")
    max_depth: int = setting(4, 1, 64, option=False, help="path depth of the fit's renders")
    seed: int = setting(0, 0, 2**31 - 1, help="seed of the fit's pixel and view draws")
    shadows: bool = setting(True, option=False, help="darken inpainted backgrounds by the lashes' shadows")
    shadow_spp: int = setting(4, 1, 4096, option=False, help="samples per pixel of the shadow renders")
    shadow_updates: int = setting(2, 0, 1000, help="times the lash shadows are re-rendered from the current radii")
    # light from the eye onto the lashes read off each view's background where the view sees
    # the point (render_fit.SparseView._photo_radiance), or path traced off a grey eye.
    # None: on for the hair model, whose transmission lobes carry the light behind a lash;
    # off for the diffuse one, where it changed nothing measurable and cost 1.6x per iteration
    photo_indirect: bool | None = setting(None, option=False, help="light off the photos onto the lashes")
    # Adam's momentum (beta1) on the colours; None: 0.9 for diffuse, 0.5 for hair. A dark
    # lash's loss is steep on the light side and nearly flat on the dark side (it absorbs
    # almost everything either way), so with 0.9 the momentum gathered on the way down from
    # the light start carries melanin ~25 iterations past the truth, deep into the flat side
    # (4 views, true radii: 2.2x the truth with 0.9, 0.90x with 0.5)
    colour_beta1: float | None = setting(None, 0.0, 1.0, option=False, allowed=(lambda v: v < 1, "below 1"),
                                         help="Adam's momentum on the colours")

    def __post_init__(self):
        if self.photo_indirect is None:
            self.photo_indirect = self.model == "hair"
        if self.colour_beta1 is None:
            self.colour_beta1 = 0.5 if self.model == "hair" else 0.9
        check(self)
        lo, hi = self.radius_bounds
        if not 0 < lo < hi:
            raise LashgenError(f"radius_bounds: {self.radius_bounds} must be (low, high) with 0 < low < high")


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


def strand_points(strands, source):
    pts = []
    for i, s in enumerate(strands.lashes):
        p = np.asarray(s.points, dtype=np.float64)
        if len(p) < 2 or np.linalg.norm(np.diff(p, axis=0), axis=1).sum() < 0.1:
            raise LashgenError(f"{source}: lashes[{i}]: needs at least 2 points spanning >= 0.1 mm")
        pts.append(resample(p, POINTS)[0])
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


class FitScene:
    """The fit's Mitsuba scene (``render.scene.build_scene`` with the fit's options) and the
    parameters a fit moves: one thin-lens sensor per view at the fit's spp, the lashes as
    curves with a colour texture (one row per segment, set from the fit's profiles), the
    eye region as a grey stand-in occluder read from the capture's eye mesh (no textures:
    the fit sees the real eye only through the photos), the capture's lights (a uniform
    environment when it records none) and the hair BSDF of the capture's recorded ``look``.

    model : "diffuse" (colour (V, n, 6, 3) albedo per view) or "hair" (colour (n, 6, 2)
    melanin shared by all views)
    """

    def __init__(self, mi, cap, views, lashes, radius, colour, *, model, spp, max_depth):
        from lashgen.render.scene import LashCurves, Look, build_scene

        self.mi, self.lashes, self.model = mi, lashes, model
        # the capture's look (captures written before it was recorded: Look's defaults), with
        # the fit's own lash model, which may differ from the one the capture was rendered with
        self.look = Look.from_dict(cap.look or {}, where=f"{cap.file}: look", lash_model=model)
        lights = cap.lights or [UNIFORM_ENVIRONMENT]
        eye_mesh = cap.path(cap.eye_mesh) if cap.eye_mesh and cap.path(cap.eye_mesh).exists() else None
        # the sentinel curve 10 m behind the lashes, away from the cameras: no ray of the fit goes there
        roots = lashes.points[:, 0].mean(axis=0)
        towards_cameras = np.mean([v.camera.origin for v in views], axis=0) - roots
        sentinel_at = roots - SENTINEL_DISTANCE_MM * towards_cameras / np.linalg.norm(towards_cameras)
        self.scene, self.info = build_scene(
            mi, None, LashCurves(lashes.control_points(radius), self._rows(colour, 0)), [v.camera for v in views],
            lights, self.look, spp=spp, max_depth=max_depth, target=cap.light_target, include_eye=False,
            stand_in_eye=eye_mesh, sentinel_at=sentinel_at)
        self.params = mi.traverse(self.scene)
        self.texture_key = self.info.lash_texture_key

    def _rows(self, colour, view):
        """Texture rows of the fit's colour profiles (view's albedo, or melanin -> sigma_a)."""
        if self.model == "diffuse":
            return self.lashes.rows(colour[view])
        melanin = self.lashes.rows(colour)
        return melanin_sigma_a(melanin[:, 0], melanin[:, 1])

    def set_radius(self, radius):
        """Radius profiles (n, 6) mm; takes effect at the next ``params.update()``."""
        self.params[self.info.lash_curve_key] = self.mi.Float(self.info.curve_parameter(
            self.lashes.control_points(radius)))

    def set_state(self, radius, colour, view=0):
        """Radius profiles and the colour a view renders (diffuse: that view's albedo)."""
        from lashgen.appearance.render_fit import texture_tensor

        self.set_radius(radius)
        self.params[self.texture_key] = texture_tensor(self.mi, self.info.texture_rows(self._rows(colour, view)))
        self.params.update()

    def refresh(self):
        """Re-attach the grad-enabled texture (for each chunk's kernels of a render)."""
        self.params.set_dirty(self.texture_key)
        self.params.update()


@dataclass
class FitState:
    """Where the optimisation stands: log radius (n, 6), log colour ((V, n, 6, 3) albedo or
    (n, 6, 2) melanin) and the iterations done."""

    log_r: np.ndarray
    log_c: np.ndarray
    iteration: int = 0

    @property
    def radius(self):
        return np.exp(self.log_r)

    @property
    def colour(self):
        return np.exp(self.log_c)


class AppearanceFit:
    """The appearance fit of one capture, in named steps:

        with AppearanceFit(capture, strands, settings) as fit:
            while fit.state.iteration < fit.settings.iterations:
                fit.step()               # one Adam iteration (shadows refreshed on schedule)
            fit.evaluate()               # final residual and noise floors per view
            result = fit.result()        # AppearanceResult, with fit.report()

    capture : a capture folder or Capture; strands : a strands file path, a Strands, or None
    (the capture's own); views : loaded Views to fit instead of the capture's (e.g. with
    altered cameras); initial : (radius (n, 6), colour) instead of the paper's start, colour
    (n, 6, 3) albedo or (n, 6, 2) melanin; with 0 iterations the report then scores that
    state (e.g. the truth of a synthetic capture: the best residual these backgrounds allow).

    Nothing is left on disk: the scene's curve file lives in a temporary folder removed as
    soon as Mitsuba has read it. ``close()`` (or leaving the ``with`` block) drops the scene.
    """

    def __init__(self, capture, strands=None, settings=None, *, views=None, initial=None, quiet=True):
        from lashgen.appearance.render_fit import FitLashes
        from lashgen.capture import Capture, strands_in_views
        from lashgen.model import read_strands
        from lashgen.render.backend import mitsuba

        t0 = time.time()
        self.settings = s = settings or AppearanceSettings()
        self.quiet = quiet
        self.bar = None  # the progress bar, from the first iteration this run makes
        self.capture = cap = capture if isinstance(capture, Capture) else Capture.read(capture)
        if views is None:
            views = cap.load_views(s.views)
            if s.resolution:
                views = [v.resized(*s.resolution) for v in views]
        self.views = views
        if strands is None or isinstance(strands, (str, Path)):
            source = Path(strands) if strands else cap.path(cap.strands or "strands.json")
            strands = read_strands(source)
        else:
            source = "strands"
        self.strands = strands
        self.points = points = strand_points(strands, source)
        self.seen = strands_in_views(points, views)
        if not self.seen.any():
            raise LashgenError(f"{source}: no lash is inside any view (wrong strands file, units or cameras?)")
        self.lashes = FitLashes(points)
        radius, colour = self._start(initial)
        self.mi = mitsuba()
        self.scene = FitScene(self.mi, cap, views, self.lashes, radius, colour, model=s.model, spp=s.spp,
                              max_depth=s.max_depth)
        self._load_views()
        self.state = FitState(np.log(radius), np.log(colour))
        self.levels = MelaninLevels(np.array([LID_CODE[st.eyelid] for st in strands.lashes]), self.seen.any(axis=0),
                                    self.state.log_c) if s.model == "hair" and s.melanin_levels else None
        shapes = [radius.shape, colour.shape] if self.levels is None else [radius.shape, *self.levels.shapes]
        self.adam = Adam(shapes, beta1=[RADIUS_BETA1] + [s.colour_beta1] * (len(shapes) - 1))
        self.rng = stream(s.seed, "appearance.subsets")  # views and pixel shares drawn per iteration
        has_eye = bool(cap.eye_mesh) and cap.path(cap.eye_mesh).exists()
        self.shade = s.shadows and s.background == "inpaint" and has_eye and s.shadow_updates > 0
        self.shadow_at = set(np.linspace(0, max(s.iterations - 1, 0), s.shadow_updates).astype(int).tolist()) \
            if self.shade else set()
        self.shadow_updates_done = 0
        self.history, self.shadow_seconds, self.forward_seconds = [], 0.0, 0.0
        self.evaluation = None
        self.t0, self.setup_seconds = t0, time.time() - t0

    # -- setup ---------------------------------------------------------------------------
    def _start(self, initial):
        """Initial radius (n, 6) and colour: the paper's constants, or ``initial``."""
        s, n = self.settings, self.lashes.n
        radius = np.full((n, N_CONTROL), float(s.init_radius))
        if s.model == "diffuse":
            colour = np.full((len(self.views), n, N_CONTROL, 3), float(s.init_albedo))
        else:
            colour = np.broadcast_to(np.asarray(s.init_melanin, float), (n, N_CONTROL, 2)).copy()
            if s.pheomelanin_ratio is not None:
                colour[..., 1] = s.pheomelanin_ratio * colour[..., 0]
        if initial is not None:
            radius = np.array(initial[0], float).reshape(n, N_CONTROL)
            colour = np.broadcast_to(np.asarray(initial[1], float), colour.shape).copy()
        return radius, colour

    def _load_views(self):
        """Per view: the pixels near the lashes, the background (inpainted, or the truth),
        where the shadow ratio is rendered, the second shot's pixels and the report's row."""
        import cv2

        from lashgen.appearance.inpaint import inpaint, lash_mask
        from lashgen.appearance.render_fit import SparseView
        from lashgen.image import read_exr

        s, cap, points = self.settings, self.capture, self.points
        self.fit_views, self.view_info, self.holes, self.inpainted, self.shadow_px, self.repeats = [], [], [], [], [], []
        for k, v in enumerate(self.views):
            ys, xs = np.nonzero(fit_pixel_mask(v.camera, points, s))
            if s.background == "true":
                bg_path = cap.root / "truth" / f"background_{v.name}.exr"
                if not bg_path.exists():
                    raise LashgenError(f"{bg_path}: missing (capture with --backgrounds to fit on true backgrounds)")
                bg = read_exr(bg_path)["RGB"]
                if s.resolution:
                    bg = cv2.resize(bg, (v.camera.width, v.camera.height), interpolation=cv2.INTER_AREA)
            else:
                hole = lash_mask(v.camera, points, radius_mm=INPAINT_RADIUS_MM, extra_px=INPAINT_EXTRA_PX)
                bg = inpaint(v.image, hole)
                self.holes.append(hole)
                self.inpainted.append(bg)
                # where the shadow ratio is needed: the hole and the rim inpainting reads from
                rim = np.ones((SHADOW_RIM_PX, SHADOW_RIM_PX), np.uint8)
                ring = cv2.dilate(hole, rim)[::SHADOW_STRIDE, ::SHADOW_STRIDE]
                self.shadow_px.append(np.stack(np.nonzero(ring)[::-1], 1) * SHADOW_STRIDE)
            self.repeats.append(None if v.repeat is None else v.repeat[ys, xs].astype(np.float64))
            self.fit_views.append(SparseView(self.mi, self.scene.scene, k, v.camera, np.stack([xs, ys], 1),
                                             v.image[ys, xs], bg, exposure=cap.exposure_scale, info=self.scene.info,
                                             max_depth=s.max_depth, photo_indirect=s.photo_indirect))
            z = v.camera.project(points[self.seen[k]])[1] if self.seen[k].any() else np.array([1.0])
            self.view_info.append({"name": v.name, "pixels": int(len(xs)), "lashes_seen": int(self.seen[k].sum()),
                                   "blur_px_median": float(np.median(v.camera.blur_radius_px(z))),
                                   "lash_width_px_median": float(np.median(2 * TYPICAL_RADIUS_MM * v.camera.focal_px
                                                                           / z))})
        self.total_px = sum(len(fv.pixels) for fv in self.fit_views)

    # -- steps ---------------------------------------------------------------------------
    def update_shadows(self, radius=None):
        """Re-render the lashes' shadows on the inpainted backgrounds from the radii (default
        the current state's); returns the seconds it took."""
        from lashgen.render.scene import MIN_CURVE_RADIUS_MM

        t = time.time()
        r = self.state.radius if radius is None else radius
        fs, s, u = self.scene, self.settings, self.shadow_updates_done
        seeds = [render_seed(s.seed, "appearance.shadow", u, k) for k in range(len(self.fit_views))]
        fs.set_radius(r)
        fs.params.update()
        with_l = [fv.irradiance_behind(spp=s.shadow_spp, seed=seeds[k], pixels=self.shadow_px[k])
                  for k, fv in enumerate(self.fit_views)]
        fs.set_radius(np.full_like(r, MIN_CURVE_RADIUS_MM))  # lashes shrunk to nothing: the unshadowed eye
        fs.params.update()
        for k, fv in enumerate(self.fit_views):
            without = fv.irradiance_behind(spp=s.shadow_spp, seed=seeds[k], pixels=self.shadow_px[k])
            fv.set_background(lash_shadow_background(self.shadow_px[k], self.inpainted[k], self.holes[k], with_l[k],
                                                     without, stride=SHADOW_STRIDE))
        self.shadow_updates_done += 1
        dt = time.time() - t
        self.shadow_seconds += dt
        return dt

    def gradients(self):
        """(loss, d loss / d radius (n, 6), d loss / d colour) of the current state over this
        iteration's views and pixel shares (unbiased estimates of the full L1 loss)."""
        import drjit as dr

        from lashgen.appearance.render_fit import sigma_grad_to_melanin

        s, fs, lashes, st = self.settings, self.scene, self.lashes, self.state
        r, col = st.radius, st.colour
        g_r, g_c = np.zeros_like(r), np.zeros_like(col)
        loss, n_views = 0.0, len(self.views)
        order = range(n_views) if not s.views_per_iteration else \
            self.rng.choice(n_views, min(s.views_per_iteration, n_views), replace=False)
        scale = n_views / len(order)  # unbiased when sampling views
        for k in order:
            fv = self.fit_views[k]
            fs.set_state(r, col, k)
            dr.enable_grad(fs.params[fs.texture_key])
            fs.params.update()
            adj_img = np.zeros((fv.camera.height, fv.camera.width, 3))

            def adjoint(values, idx, fv=fv, adj_img=adj_img):
                g = np.sign(values - fv.photo[idx]) * (scale / (3 * self.total_px * s.pixel_fraction))
                adj_img[fv.pixels[idx, 1], fv.pixels[idx, 0]] = g  # last call (odd half) is kept
                return g

            subset = _share(self.rng, len(fv.pixels), s.pixel_fraction)
            img = fv.render(spp=s.spp, seed=render_seed(s.seed, "appearance.forward", st.iteration, k),
                            adjoint=adjoint, refresh=fs.refresh, subset=subset)
            photo = fv.photo if subset is None else fv.photo[subset]
            loss += np.abs(img - photo).sum() / (3 * self.total_px) * scale / s.pixel_fraction
            g_tex = np.asarray(dr.grad(fs.params[fs.texture_key]))[:, :, :].sum(axis=1)
            dr.disable_grad(fs.params[fs.texture_key])
            fs.params.update()
            g_rows = g_tex[: lashes.n * lashes.segments]
            if s.model == "diffuse":
                g_c[k] += lashes.rows_grad(g_rows)
            else:
                g_c += lashes.rows_grad(sigma_grad_to_melanin(g_rows))
            g_r += fv.radius_gradient(lashes, r, adj_img, samples_per_segment=s.edge_samples,
                                      seed=render_seed(s.seed, "appearance.edge_trace", st.iteration, k))
        return loss, g_r, g_c

    def step(self):
        """One iteration: shadows if due, gradients, one Adam step on log radius and log
        colour (hair: level per lid plus deviations), bounds. Returns its history row."""
        s, st = self.settings, self.state
        t_it = time.time()
        if st.iteration in self.shadow_at:
            self.update_shadows()
        loss, g_r, g_c = self.gradients()
        r, col = st.radius, st.colour
        decay = s.lr_decay ** (st.iteration / max(1, s.iterations - 1))
        g_log_c = g_c * col
        tied = s.model == "hair" and s.pheomelanin_ratio is not None
        if tied:  # pheomelanin = ratio * eumelanin: both move with log eumelanin
            g_log_c = np.stack([g_log_c.sum(-1), np.zeros_like(g_log_c[..., 0])], -1)
        lo, hi = np.log(MIN_COLOUR), np.log(MAX_ALBEDO if s.model == "diffuse" else MAX_MELANIN)
        if self.levels is None:
            log_r, log_c = self.adam.step([st.log_r, st.log_c], [g_r * r, g_log_c], [s.lr * decay, s.colour_lr * decay])
            log_c = np.clip(log_c, lo, hi)
        else:
            log_r, *levels = self.adam.step([st.log_r, *self.levels.state], [g_r * r, *self.levels.gradients(g_log_c)],
                                            [s.lr * decay, s.colour_lr * decay, s.deviation_lr * decay])
            log_c = self.levels.set(levels, lo, hi)
        st.log_r = np.clip(log_r, np.log(s.radius_bounds[0]), np.log(s.radius_bounds[1]))
        if tied:
            log_c[..., 1] = log_c[..., 0] + np.log(s.pheomelanin_ratio)
        st.log_c = log_c
        row = {"iteration": st.iteration, "loss": float(loss), "seconds": time.time() - t_it}
        if self.levels is not None:
            row["melanin_level"] = np.exp(self.levels.level[:, 0]).tolist()
        self.history.append(row)
        if self.bar is None:
            self.bar = Bar("fit-appearance", s.iterations, unit="it", done=st.iteration, quiet=self.quiet)
        st.iteration += 1
        self.bar.update(st.iteration, note=f"loss {loss:.5f}")
        return row

    def run(self):
        """All remaining iterations; returns self."""
        while self.state.iteration < self.settings.iterations:
            self.step()
        if self.bar is not None:
            self.bar.close()
        return self

    def evaluate(self):
        """Score the current state: one plain forward render of what an iteration renders
        (for the iteration-cost ratio), then per view the L1 residual and the Monte Carlo
        noise floors on at most EVAL_PIXELS random pixels: the renderer's (two seeds) and,
        where the capture has second shots, the photos' (photo vs repeat); see
        residual_floor. Returns the per-view rows (also in the report)."""
        s, fs = self.settings, self.scene
        r, col = self.state.radius, self.state.colour
        if self.shade and not self.shadow_updates_done:
            self.update_shadows(r)
        per_iteration = min(s.views_per_iteration or len(self.views), len(self.views))
        t_fwd = time.time()
        for k, fv in enumerate(self.fit_views[:per_iteration]):
            fs.set_state(r, col, k)
            fv.render(spp=s.spp, seed=render_seed(s.seed, "appearance.timing", k),
                      subset=_share(self.rng, len(fv.pixels), s.pixel_fraction))
        self.forward_seconds = time.time() - t_fwd
        final, floor, photo_floor = [], [], []
        for k, fv in enumerate(self.fit_views):
            fs.set_state(r, col, k)
            sub = _share(self.rng, len(fv.pixels), min(1.0, EVAL_PIXELS / len(fv.pixels)))
            a = fv.render(spp=s.spp, seed=render_seed(s.seed, "appearance.floor", 0, k), subset=sub)
            b = fv.render(spp=s.spp, seed=render_seed(s.seed, "appearance.floor", 1, k), subset=sub)
            photo = fv.photo if sub is None else fv.photo[sub]
            final.append(float(np.abs(a - photo).mean()))
            floor.append(float(np.abs(a - b).mean() / np.sqrt(2)))
            self.view_info[k].update(loss=final[-1], noise_floor=floor[-1])
            if self.repeats[k] is not None:
                again = self.repeats[k] if sub is None else self.repeats[k][sub]
                photo_floor.append(float(np.abs(photo - again).mean() / np.sqrt(2)))
                self.view_info[k].update(photo_noise_floor=photo_floor[-1],
                                         floor=residual_floor(floor[-1], photo_floor[-1]))
        self.evaluation = {"final": final, "floor": floor, "photo_floor": photo_floor}
        return self.view_info

    def report(self):
        """The report dict (see docs/fit-appearance.md); evaluates first if not done."""
        if self.evaluation is None:
            self.evaluate()
        s, e = self.settings, self.evaluation
        weights = np.array([len(fv.pixels) for fv in self.fit_views], float)
        v0 = self.views[0].camera
        rep = {"version": 1, "model": s.model, "iterations": s.iterations, "spp": s.spp,
               "resolution": [v0.width, v0.height], "lashes": self.lashes.n,
               "lashes_seen": int(self.seen.any(axis=0).sum()), "setup_seconds": self.setup_seconds,
               "seconds": time.time() - self.t0, "loss": float(np.average(e["final"], weights=weights)),
               "noise_floor": float(np.average(e["floor"], weights=weights)), "views": self.view_info,
               "forward_seconds": self.forward_seconds, "shadows": bool(self.shade),
               "shadow_seconds": self.shadow_seconds, "history": self.history}
        rep["loss_over_renderer_floor"] = rep["loss"] / max(rep["noise_floor"], 1e-12)
        if len(e["photo_floor"]) == len(self.fit_views):  # every view has a second shot
            rep["photo_noise_floor"] = float(np.average(e["photo_floor"], weights=weights))
            rep["floor"] = float(np.average([vi["floor"] for vi in self.view_info], weights=weights))
            rep["floor_kind"] = "renderer and photo"
        else:
            rep["floor"], rep["floor_kind"] = rep["noise_floor"], "renderer only (no second shots)"
        rep["loss_over_floor"] = rep["loss"] / max(rep["floor"], 1e-12)
        return rep

    def result(self):
        """AppearanceResult of the current state, with the report."""
        r, col = self.state.radius, self.state.colour
        albedo = melanin = view_albedo = None
        if self.settings.model == "diffuse":
            view_albedo = col
            albedo = darkest_views_albedo(col, self.seen, self.settings.init_albedo)
        else:
            melanin = col
        return AppearanceResult(r, albedo, melanin, view_albedo, self.seen, self.report())

    def close(self):
        """Drop the Mitsuba scene and views (their memory); the fit cannot step after this."""
        self.fit_views, self.scene = [], None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


def fit_appearance(capture_dir, *, strands_path=None, settings=None, quiet=False, initial=None):
    """Fit per-lash radius and colour profiles to a capture (``AppearanceFit`` run to the
    end). Returns AppearanceResult; ``initial`` as AppearanceFit's."""
    with AppearanceFit(capture_dir, strands_path, settings, initial=initial, quiet=quiet) as fit:
        fit.run()
        fit.evaluate()
        return fit.result()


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


def write_result(result, strands_path, out_path, *, report_path=None):
    """The fitted strands (same lashes, same order) with radius and albedo / melanin per
    point from the profiles, and the per-view report beside it."""
    from lashgen.model import read_strands, write_strands
    from lashgen.model.strands import Strand, Strands

    src = read_strands(strands_path)
    out = []
    for i, s in enumerate(src.lashes):
        cum = arc_length(s.points)
        t = cum / max(cum[-1], 1e-12)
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
