"""What a photo shows behind its lashes: camera rays pass through the lashes (up to 8 of
them) and the scene is path traced from the first other surface, with the lashes still
in the scene, so their shadows and the light they block are kept. This is the exact
lash-free background of a capture view (the truth an inpainted background estimates)."""

import numpy as np

from lashgen.image import fill_nonfinite

_REGISTERED = set()


def step_past_lashes(mi, scene, ray, lash_id, max_skips=8, active=True):
    """A copy of ``ray`` whose origin is moved past up to ``max_skips`` lash hits (the lash
    shape's id as from ``labels.shape_id``): it then starts at the first other surface."""
    import drjit as dr

    ray = mi.Ray3f(ray)
    on_lash = mi.Bool(active)
    for _ in range(max_skips):  # only rays still on a lash trace again
        pi = scene.ray_intersect_preliminary(ray, on_lash)
        on_lash &= dr.isfinite(pi.t) & (dr.reinterpret_array(mi.UInt32, pi.shape) == lash_id)
        ray.o = dr.select(on_lash, ray.o + ray.d * (pi.t + 1e-3), ray.o)
    return ray


def _behind_integrator(mi, lash_id, max_depth, max_skips):
    """A Python sampling integrator: skip lash hits of the camera ray, then Mitsuba's path."""
    class BehindLashes(mi.SamplingIntegrator):
        def __init__(self, props):
            super().__init__(props)
            self.lash_id = int(props["lash_id"])
            self.max_skips = int(props["max_skips"])
            self.inner = mi.load_dict({"type": "path", "max_depth": int(props["max_depth"])})

        def sample(self, scene, sampler, ray, medium=None, active=True):
            ray = step_past_lashes(mi, scene, ray, self.lash_id, self.max_skips, active)
            return self.inner.sample(scene, sampler, mi.RayDifferential3f(ray), medium, active)

    # one registered name per variant: the plugin class is bound to the variant's types
    name = f"lashgen_behind_{mi.variant()}"
    if name not in _REGISTERED:
        mi.register_integrator(name, lambda props: BehindLashes(props))
        _REGISTERED.add(name)
    return mi.load_dict({"type": name, "lash_id": int(lash_id), "max_depth": int(max_depth),
                         "max_skips": int(max_skips)})


def render_behind_lashes(mi, scene, info, camera=None, *, sensor_index=0, spp=64, seed=0, max_skips=8,
                         max_depth=8):
    """(h, w, 3) linear image of ``scene`` (sensor ``sensor_index``) seen through its lashes.

    Rendered by ``mi.render`` with the sensor's own film and filter, so it matches a plain
    render of the same scene wherever no lash is in the way (about 1.8x its time)."""
    from lashgen.render.labels import shape_id

    if info.lash_shape is None:
        return fill_nonfinite(mi.render(scene, sensor=sensor_index, spp=spp, seed=seed))[0]
    integrator = _behind_integrator(mi, shape_id(mi, info.lash_shape), max_depth, max_skips)
    # non-finite pixels take their neighbours' mean, as in every other render (image.fill_nonfinite)
    return fill_nonfinite(mi.render(scene, sensor=sensor_index, spp=spp, seed=seed, integrator=integrator))[0]
