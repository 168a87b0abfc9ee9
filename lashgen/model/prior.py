"""Population prior: the calibrated range of every profile and the random-person prior.

Format (JSON, what ``lashgen calibrate`` writes):

    {"version": 1, "kind": "lashgen-prior", "subjects": n, "source": "...",
     "upper": {"density": {"mean": [6], "subject_sd": [6]},
               "<param>": {"mean": [6],        # population mean profile
                           "sd": [6],          # population sd of lash values (pooled)
                           "spread": [6],      # typical within-subject std (default std)
                           "subject_sd": [6],  # between-subject sd of subject means
                           "spread_sd": [6]},  # between-subject sd of subject stds
               ...},
     "lower": {...}}

The calibrated range of a parameter at each control point is mean +- 2 sd (section 4.3,
last paragraph): sampled lash values are truncated to it and the editor clamps profile
means into it.

The built-in prior below is calibrated from published measurements (each cited where its
number is used: Freitag et al. 2014, Kikuchi et al. 2015, Singh, Hammer & Paulsen 2023, ...) and the
qualitative findings of the paper's Appendix A, since the paper's 57-subject dataset is
not available. How each number was derived is written next to it.
"""

from dataclasses import dataclass

import numpy as np

from lashgen.errors import LashgenError, where
from lashgen.model.params import (ANGLES, INDEX, LIDS, PARAMS, LashSetParams, LidParams, MEAN_LIMITS,
                                  STD_LIMITS)
from lashgen.model.profiles import N_CONTROL, integral

FIELDS = ("mean", "sd", "spread", "subject_sd", "spread_sd")

# Chiang et al. 2016 (pbrt's SigmaAFromReflectance) relate hair colour c and absorption
# sigma_a by sigma_a = (ln c / f(beta_n))^2, f(0.3) = 5.888. We use c = exp(-K sqrt(sigma_a))
# with K = 2.86 chosen so that the default eumelanin 2.5 gives a red albedo of 0.05, the
# dark-brown lash colour (the paper initialises albedo at 0.1); the green and blue follow.
EUMELANIN_SIGMA_A = np.array([0.419, 0.697, 1.37])
PHEOMELANIN_SIGMA_A = np.array([0.187, 0.4, 1.05])
_ALBEDO_K = 2.86


def melanin_sigma_a(eumelanin, pheomelanin):
    """Absorption (per unit lash diameter) of melanin concentrations, as Mitsuba's hair
    BSDF computes it. (...,) each -> (..., 3)."""
    e = np.asarray(eumelanin, dtype=np.float64)[..., None]
    p = np.asarray(pheomelanin, dtype=np.float64)[..., None]
    return e * EUMELANIN_SIGMA_A + p * PHEOMELANIN_SIGMA_A


def melanin_to_albedo(eumelanin, pheomelanin):
    """Approximate diffuse albedo (linear RGB) of a lash with these melanins. (..., 3)"""
    return np.exp(-_ALBEDO_K * np.sqrt(melanin_sigma_a(eumelanin, pheomelanin)))


def _c(*values):
    a = np.asarray(values, dtype=np.float64)
    return np.broadcast_to(a, (N_CONTROL,)).copy() if a.size == 1 else a


def _density(count, relative):
    rel = np.asarray(relative, dtype=np.float64)
    return rel * count / integral(rel)


def _entry(mean, spread, subject_sd, spread_sd=None):
    mean, spread, subject_sd = _c(*np.atleast_1d(mean)), _c(*np.atleast_1d(spread)), _c(*np.atleast_1d(subject_sd))
    spread_sd = 0.25 * spread if spread_sd is None else _c(*np.atleast_1d(spread_sd))
    # pooled sd of lash values = within-subject spread and between-subject spread combined
    sd = np.sqrt(spread ** 2 + subject_sd ** 2)
    return {"mean": mean, "sd": sd, "spread": spread, "subject_sd": subject_sd, "spread_sd": spread_sd}


def _builtin_lid(lid):
    up = lid == "upper"
    e = {}
    # Counts. Upper: the review's 90-160 lashes (midpoint 125) and root spacing 0.5 mm
    # (Singh 2023) over a ~30 mm lid in 2-3 rows (120-180) -> 150; Freitag's 72 counted on
    # photographs misses overlapping lashes. Lower: the review's 75-80 and Freitag's 38 ->
    # 65. Shape (Appendix A): upper spread fairly uniformly with fewer at the corners,
    # lower concentrated in the middle. Between-subject sd 22 % (Kikuchi's density index
    # 12.1 +- 2.0 / 15.2 +- 4.2).
    if up:
        dens = _density(150.0, [0.45, 1.0, 1.15, 1.15, 1.0, 0.55])
    else:
        dens = _density(65.0, [0.15, 0.8, 1.45, 1.45, 0.9, 0.2])
    density = {"mean": dens, "subject_sd": 0.22 * dens}
    # Length (Kikuchi 2015): upper 7.3-7.5 +- 0.7-0.8 mm between subjects, lower 5.0-5.6
    # +- 0.6-0.75. Appendix A: longest upper lashes at the outer side, longest lower ones in
    # the middle, upper longer everywhere. Within-lid spread ~15 % (growing lashes of every
    # age on one lid).
    if up:
        e["length"] = _entry([5.2, 6.6, 7.3, 7.9, 8.3, 7.0], 1.15, 0.75)
    else:
        e["length"] = _entry([3.3, 4.6, 5.4, 5.5, 4.8, 3.6], 0.8, 0.65)
    # Curvature: no published curl radius. An upper lash of 7.5 mm turning ~45-50 deg
    # root to tip (side photographs) gives ~6 deg/mm; Appendix A: lower lashes more curved,
    # up to 2x in the outer region; Kikuchi: curl frequent (40-76 % upper, all lower).
    if up:
        e["curvature"] = _entry([6.0, 6.0, 6.2, 6.5, 7.0, 7.5], 2.5, 2.0)
    else:
        e["curvature"] = _entry([8.0, 9.0, 10.0, 11.5, 13.5, 15.0], 3.0, 2.5)
    # Root v: lashes grow from the anterior lid margin in 2-3 rows ~0.5 mm apart;
    # the built-in margin is ~2 mm (upper) / 1.7 mm (lower) wide from the eyeball in the
    # middle, narrowing to ~0.5 mm at the corners, where the lashes sit closer to the eye.
    shape = np.array([0.75, 0.95, 1.0, 1.0, 0.95, 0.75])
    e["v"] = _entry((1.3 if up else 1.1) * shape, 0.2, 0.1)
    # Yaw (Appendix A): upper lashes on the outer lid turn towards the outer corner
    # (large yaw); inner ones slightly towards the inner corner; lower: no clear pattern,
    # a milder version of the same fan.
    if up:
        e["yaw"] = _entry([-14.0, -7.0, 0.0, 6.0, 14.0, 24.0], 8.0, 5.0)
    else:
        e["yaw"] = _entry([-10.0, -5.0, 0.0, 4.0, 9.0, 14.0], 9.0, 5.0)
    # Pitch: root-to-skin angle 75 +- 11 deg (Singh 2023) = ~15 deg from the skin normal
    # (b_z), lash angle spread ~13.5 deg (Kikuchi). Appendix A: on the outer upper lid
    # lashes point more downwards (low pitch); no pattern on the lower lid.
    if up:
        e["pitch"] = _entry([6.0, 6.0, 5.0, 3.0, -2.0, -7.0], 8.0, 6.0)
    else:
        e["pitch"] = _entry(4.0, 9.0, 6.0)
    # Roll (Appendix A): varies a lot between people on the upper lid, little along it.
    e["roll"] = _entry(0.0, 6.0, 10.0 if up else 4.0)
    # Thickness = radius along the lash: shaft diameter 61-72 um (Na 2006) -> base radius
    # ~0.034 mm, tapering over the last third to a fine tip; lower lashes thinner (0.8x).
    taper = np.array([0.034, 0.033, 0.031, 0.027, 0.019, 0.008]) * (1.0 if up else 0.8)
    e["thickness"] = _entry(taper, 0.15 * taper, 0.11 * taper)
    # Colour: dark brown by default; tips lighter (less melanin). Between-subject spread
    # of eumelanin covers light brown to black; albedo follows from melanin (see top).
    eu = np.array([2.5, 2.5, 2.45, 2.35, 2.1, 1.7])
    pheo = np.full(N_CONTROL, 0.25)
    e["eumelanin"] = _entry(eu, 0.12 * eu, 0.5 * eu)
    e["pheomelanin"] = _entry(pheo, 0.2 * pheo, 0.5 * pheo)
    # albedo = melanin_to_albedo(melanin); its between-subject spread is set so that mean
    # +- 2 sd spans the albedos of the melanin range (light brown to black lashes)
    alb = melanin_to_albedo(eu, pheo)  # (6, 3)
    eu_sd = e["eumelanin"]["sd"]
    light = melanin_to_albedo(np.maximum(eu - 2 * eu_sd, 0.05), pheo)
    for k, ch in enumerate(("albedo_r", "albedo_g", "albedo_b")):
        e[ch] = _entry(alb[:, k], 0.2 * alb[:, k], (light[:, k] - alb[:, k]) / 2)
    return density, e


@dataclass
class Prior:
    """Population prior per eyelid.

    density[lid] = {"mean": (p,), "subject_sd": (p,)}
    profiles[lid] = {field: (len(PARAMS), p) array} for field in FIELDS
    """

    density: dict
    profiles: dict
    subjects: int = 0
    source: str = "built-in (published measurements + Appendix A)"

    def ranges(self, lid):
        """(lo, hi), each (len(PARAMS), p): the calibrated range mean +- 2 sd, within the
        physical limits."""
        pr = self.profiles[lid]
        lo = pr["mean"] - 2 * pr["sd"]
        hi = pr["mean"] + 2 * pr["sd"]
        limits = np.array([MEAN_LIMITS[n] for n in PARAMS])
        return np.maximum(lo, limits[:, :1]), np.minimum(hi, limits[:, 1:])

    def std_ranges(self, lid):
        """(lo, hi) for std profiles: spread +- 2 spread_sd, at least 0."""
        pr = self.profiles[lid]
        smax = np.array([STD_LIMITS[n] for n in PARAMS])[:, None]
        return (np.maximum(pr["spread"] - 2 * pr["spread_sd"], 0.0),
                np.minimum(pr["spread"] + 2 * pr["spread_sd"], smax))

    def default_params(self):
        """The average person: mean profiles and typical spreads."""
        lids = {lid: LidParams(self.density[lid]["mean"], self.profiles[lid]["mean"],
                               self.profiles[lid]["spread"]) for lid in LIDS}
        return LashSetParams(**lids)

    def clamp(self, params):
        """A copy of params with every profile moved into the calibrated range (the
        editor's bounds)."""
        out = params.copy()
        for lid in LIDS:
            lo, hi = self.ranges(lid)
            slo, shi = self.std_ranges(lid)
            lp = out.lid(lid)
            lp.mean = np.clip(lp.mean, lo, hi)
            lp.std = np.clip(lp.std, slo, shi)
            lp.density = np.maximum(lp.density, 0.0)
        return out

    def random_person(self, rng):
        """Parameters of a random individual.

        Each parameter gets a person-level normal score shared by both lids (long upper
        lashes go with long lower ones) plus smaller per-lid and per-control-point terms;
        profile means = mean + subject_sd x score, spreads scaled log-normally, density
        scaled by a log-normal count factor. Melanins carry one shared 'hair colour'
        score and the albedos follow them, so colour models agree. Everything is clamped
        into the calibrated ranges.
        """
        rng = np.random.default_rng(rng)
        n = len(PARAMS)
        person = rng.standard_normal(n)
        # lashes are darker than scalp hair for most people: the colour score is skewed
        # towards more melanin (mean +0.3 sd, lightest ~ -1.6 sd)
        hair = float(np.clip(0.3 + 0.85 * rng.standard_normal(), -1.6, 2.0))
        count_score = rng.standard_normal()
        lids = {}
        for lid in LIDS:
            pr = self.profiles[lid]
            score = (0.75 * person + 0.45 * rng.standard_normal(n))[:, None] \
                + 0.35 * rng.standard_normal((n, N_CONTROL))
            for name in ("eumelanin", "pheomelanin", "thickness"):
                score[INDEX[name]] = 0.95 * (hair if name != "thickness" else person[INDEX[name]]) \
                    + 0.1 * rng.standard_normal(N_CONTROL)
            mean = pr["mean"] + pr["subject_sd"] * np.clip(score, -2.0, 2.0)
            rel = np.exp(np.clip(pr["spread_sd"] / np.maximum(pr["spread"], 1e-12), 0, 1.0)
                         * np.clip(rng.standard_normal((n, 1)), -2, 2))
            std = pr["spread"] * rel
            eu, pheo = mean[INDEX["eumelanin"]], mean[INDEX["pheomelanin"]]
            eu, pheo = np.maximum(eu, 0.05), np.maximum(pheo, 0.0)
            mean[INDEX["eumelanin"]], mean[INDEX["pheomelanin"]] = eu, pheo
            alb = melanin_to_albedo(eu, pheo)
            for k, ch in enumerate(("albedo_r", "albedo_g", "albedo_b")):
                mean[INDEX[ch]] = alb[:, k]
                std[INDEX[ch]] = 0.2 * alb[:, k]
            d = self.density[lid]
            factor = np.exp(0.2 * np.clip(count_score + 0.5 * rng.standard_normal(), -2.5, 2.5)
                            + 0.08 * rng.standard_normal(N_CONTROL))
            lids[lid] = LidParams(np.maximum(d["mean"] * factor, 0.0), mean, std)
        return self.clamp(LashSetParams(**lids))

    # -- file format -------------------------------------------------------------------
    def to_dict(self):
        out = {"version": 1, "kind": "lashgen-prior", "subjects": int(self.subjects), "source": self.source}
        for lid in LIDS:
            d = {"density": {k: [float(f"{x:.6g}") for x in v] for k, v in self.density[lid].items()}}
            for i, name in enumerate(PARAMS):
                d[name] = {f: [float(f"{x:.6g}") for x in self.profiles[lid][f][i]] for f in FIELDS}
            out[lid] = d
        return out

    @classmethod
    def from_dict(cls, data, *, source=None):
        if not isinstance(data, dict) or data.get("kind") != "lashgen-prior":
            raise LashgenError(f"{where(source, 'kind')}: not a lashgen prior file (expected \"lashgen-prior\")")
        if data.get("version") != 1:
            raise LashgenError(f"{where(source, 'version')}: {data.get('version')!r} is not supported (expected 1)")
        density, profiles = {}, {}
        for lid in LIDS:
            entry = data.get(lid)
            if not isinstance(entry, dict):
                raise LashgenError(f"{where(source, lid)}: missing or not an object")
            density[lid] = {k: _vec(entry, ("density", k), source, lid) for k in ("mean", "subject_sd")}
            profiles[lid] = {f: np.stack([_vec(entry, (name, f), source, lid) for name in PARAMS]) for f in FIELDS}
            for f in ("sd", "spread", "subject_sd", "spread_sd"):
                if (profiles[lid][f] < 0).any():
                    i, j = np.argwhere(profiles[lid][f] < 0)[0]
                    raise LashgenError(f"{where(source, f'{lid}.{PARAMS[i]}.{f}[{j}]')}: must be >= 0")
        return cls(density, profiles, int(data.get("subjects", 0)), str(data.get("source", source or "")))


def _vec(entry, keys, source, lid):
    node = entry
    for k in keys:
        if not isinstance(node, dict) or k not in node:
            raise LashgenError(f"{where(source, lid + '.' + '.'.join(keys))}: missing")
        node = node[k]
    a = np.asarray(node, dtype=np.float64) if isinstance(node, list) else None
    if a is None or a.shape != (N_CONTROL,) or not np.isfinite(a).all():
        raise LashgenError(f"{where(source, lid + '.' + '.'.join(keys))}: must be a list of {N_CONTROL} finite numbers")
    return a


def builtin_prior():
    density, profiles = {}, {}
    for lid in LIDS:
        d, e = _builtin_lid(lid)
        density[lid] = d
        profiles[lid] = {f: np.stack([e[name][f] for name in PARAMS]) for f in FIELDS}
    return Prior(density, profiles)


_BUILTIN = None


def _cached_builtin():
    global _BUILTIN
    if _BUILTIN is None:
        _BUILTIN = builtin_prior()
        for table in (_BUILTIN.density, _BUILTIN.profiles):
            for entry in table.values():
                for a in entry.values():
                    a.setflags(write=False)
    return _BUILTIN


def default_prior():
    """The built-in prior, built once and cached.

    Every call returns its own Prior and dicts (replacing a profile changes no one
    else's); the arrays are shared and read-only, so changing one in place raises
    instead of changing every caller's prior (copy it first)."""
    p = _cached_builtin()
    return Prior({lid: dict(d) for lid, d in p.density.items()},
                 {lid: dict(f) for lid, f in p.profiles.items()}, p.subjects, p.source)


def load_prior(path):
    from lashgen.fileio import read_json

    return Prior.from_dict(read_json(path, what="prior file"), source=path)


def default_params():
    """Parameters of the default (average) person (a new object on every call)."""
    return _cached_builtin().default_params()


__all__ = ["Prior", "default_prior", "default_params", "load_prior", "melanin_to_albedo", "ANGLES"]
