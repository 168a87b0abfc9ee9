"""Transfer and resampling (section 5.3): the fitted lashes of one eye regenerated on
another, or new lash sets drawn from the parameters estimated from them.

Both rest on the model's independence from morphology: a lash is (u, v) on the
implantation area plus a shape in the local base frame, so the same numbers give the
same-looking lash on any eye region.
"""

import numpy as np

from lashgen.model.lashset import LashSet
from lashgen.model.params import INDEX, LIDS


def _lid_profiles(fallback, names):
    """(2, p, c) mean profiles of the named parameters per lid (upper, lower)."""
    return np.stack([np.stack([fallback.lid(lid).mean[INDEX[n]] for n in names], axis=-1) for lid in LIDS])


def lashes_from_fit(fit, eye, *, fallback=None):
    """The fitted lashes as a LashSet on ``eye`` (roots and frames from their (u, v)).

    Thickness, albedo and melanin come from the fit where the strands carried them, else
    from ``fallback``'s mean profiles (default: the built-in average person).
    """
    from lashgen.model import default_params

    fallback = default_params() if fallback is None else fallback
    lid = fit.eyelid.astype(np.int8)
    n = len(fit)
    appearance = {}
    for field, names in (("thickness", ("thickness",)), ("albedo", ("albedo_r", "albedo_g", "albedo_b")),
                         ("melanin", ("eumelanin", "pheomelanin"))):
        default = _lid_profiles(fallback, names)[lid]  # (n, p, c)
        got = getattr(fit, field)
        if got is not None:
            got = got[..., None] if got.ndim == 2 else got
            ok = np.isfinite(got.reshape(n, -1)).all(axis=1)
            default[ok] = np.maximum(got[ok], 0.0)
        appearance[field] = default[..., 0] if field == "thickness" else default
    appearance["thickness"] = np.maximum(appearance["thickness"], 1e-4)
    appearance["albedo"] = np.clip(appearance["albedo"], 0.0, 1.0)
    roots, frames, uv = eye.lookup(lid, fit.u, fit.v, return_uv=True)
    return LashSet(eyelid=lid, u=uv[:, 0].copy(), v=uv[:, 1].copy(), length=fit.length.copy(),
                   curvature=fit.curvature.copy(), yaw=fit.yaw.copy(), pitch=fit.pitch.copy(), roll=fit.roll.copy(),
                   roots=roots, frames=frames, **appearance)


def transfer_lashes(fit, to_eye, *, fallback=None):
    """The fitted lashes regenerated on another eye region: the same (u, v) and shape per
    lash, rooted and oriented by ``to_eye``'s implantation areas (clamped onto them where
    the other eye's lid margin is narrower)."""
    return lashes_from_fit(fit, to_eye, fallback=fallback)


def resample_sets(params, eye, seeds, *, prior=None):
    """New lash sets drawn from estimated parameters, one per seed: [(seed, LashSet)]."""
    from lashgen.model import sample_lashes

    return [(int(s), sample_lashes(params, eye, int(s), prior=prior)) for s in seeds]
