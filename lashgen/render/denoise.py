"""Open Image Denoise for path-traced renders (optional: the ``[denoise]`` extra, ``pyoidn``).

A guided render (``guided_integrator``) returns the colour and, from the same camera rays,
two guides at the first hit: Mitsuba's ``albedo`` AOV and the shading normal. ``denoise``
runs OIDN's ``RT`` filter on the linear HDR colour with them, before exposure and sensor
noise. (The ``albedo`` AOV of this scene's principled and hair BSDFs is dark and flat, so
the normals carry most of the guides' information; docs/performance.md measures both.)
"""

import numpy as np

from lashgen.errors import LashgenError
from lashgen.image import fill_nonfinite
from lashgen.render.extra_samples import add_samples

GUIDES = "albedo:albedo,normal:sh_normal"
DENOISE_MODES = ("off", "color", "guided")


def require_oidn():
    """The ``pyoidn`` module, or one clear error saying how to install it."""
    try:
        import pyoidn
    except ImportError as e:
        raise LashgenError(f"image.denoise needs Open Image Denoise: pip install 'lashgen[denoise]' "
                           f"(the pyoidn package; import failed: {e})") from None
    return pyoidn


def guided_integrator(path_integrator):
    """An ``aov`` integrator dict that renders ``path_integrator`` (a dict) plus the guides:
    the render then has 9 channels, colour, albedo, normal (``split_guided``)."""
    return {"type": "aov", "aovs": GUIDES, "integrator": dict(path_integrator)}


def split_guided(img):
    """(colour, albedo, normal) float32 (h, w, 3) of a guided render (h, w, 9)."""
    img = np.asarray(img, dtype=np.float32)
    if img.ndim != 3 or img.shape[2] < 9:
        raise LashgenError(f"denoise: a guided render has 9 channels, got shape {img.shape}")
    return img[..., :3], img[..., 3:6], img[..., 6:9]


def denoise(color, albedo=None, normal=None):
    """OIDN (RT filter, HDR, high quality) of a linear colour image (h, w, 3); the guides are
    optional (a normal needs an albedo). Returns float32 (h, w, 3), >= 0."""
    oidn = require_oidn()
    c = np.ascontiguousarray(np.maximum(np.asarray(color, dtype=np.float32), 0.0))
    a = None if albedo is None else np.ascontiguousarray(np.clip(np.asarray(albedo, np.float32), 0.0, 1.0))
    n = None if normal is None else np.ascontiguousarray(np.clip(np.asarray(normal, np.float32), -1.0, 1.0))
    if n is not None and a is None:
        raise LashgenError("denoise: a normal guide needs an albedo guide")
    return np.maximum(oidn.denoise(c, a, n, hdr=True, quality="high"), 0.0)


def render_rgb(mi, scene, *, spp, seed, denoise_mode="off", max_depth=8, rr_depth=5, sensor=0, extra=None):
    """Linear RGB (h, w, 3) float32 of a scene's sensor: the scene's own integrator when
    ``denoise_mode`` is off, else a path tracer with these depths (guided: with the guides of
    ``guided_integrator``) followed by ``denoise``. ``extra``: (pixels, spp) groups of more
    samples in those pixels (render.extra_samples), added before the denoiser."""
    if denoise_mode not in DENOISE_MODES:
        raise LashgenError(f"denoise {denoise_mode!r}: not one of {', '.join(DENOISE_MODES)}")

    def more_samples(colour, integrator=None):
        if not extra:
            return colour
        return add_samples(mi, scene, colour, spp, extra, seed, sensor_index=sensor, integrator=integrator)

    if denoise_mode == "off":
        # a rare NaN sample (the skin's BSDFs at grazing angles) would spoil the exposure of
        # the whole image: such pixels take their neighbours' mean
        return more_samples(fill_nonfinite(mi.render(scene, sensor=sensor, spp=spp, seed=seed))[0])
    require_oidn()
    path_dict = {"type": "path", "max_depth": int(max_depth), "rr_depth": int(rr_depth)}
    path = mi.load_dict(path_dict)
    if denoise_mode == "color":
        img = mi.render(scene, sensor=sensor, spp=spp, seed=seed, integrator=path)
        return denoise(more_samples(fill_nonfinite(img)[0], path))
    img = mi.render(scene, sensor=sensor, spp=spp, seed=seed, integrator=mi.load_dict(guided_integrator(path_dict)))
    colour, albedo, normal = split_guided(fill_nonfinite(img)[0])
    return denoise(more_samples(colour, path), albedo, normal)
