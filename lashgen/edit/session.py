"""The editor's state: parameters, eye region, seed, undo/redo, and what the page draws.

Renderer-free (plain numpy). Every change is validated before it is applied: a refused
change raises ``EditError`` naming the field and leaves the state as it was. A drag sends
many edits with one ``gesture`` id; they make one undo step.

Sampling is stable under edits (``lashgen.model.sampling``): the same seed gives lash i the
same random variates, so an edit moves lashes smoothly instead of re-drawing them.
"""

import base64
from dataclasses import dataclass
import math

import numpy as np

from lashgen.errors import LashgenError
from lashgen.eye import Morphology, build_eye_region, load_eye
from lashgen.model import LIDS, PARAMS, LashSetParams, Strands, default_params, default_prior, sample_lashes
from lashgen.model.params import DENSITY_LIMIT, LASH_PARAMS, LID_PARAMS, MEAN_LIMITS, STD_LIMITS, UNITS, validate
from lashgen.model.profiles import N_CONTROL
from lashgen.validate import MAX_SEED

SAMPLES = 16  # points per lash in the page's geometry and in exported strands
KINDS = ("mean", "std")
MORPHOLOGY_FIELDS = ("fissure_width", "fissure_height", "canthal_tilt", "aperture")
HISTORY = 200  # undo steps kept


class EditError(LashgenError):
    """A refused edit; ``field`` names the page's field (e.g. 'upper.length.mean.3')."""

    def __init__(self, message, field=""):
        super().__init__(message)
        self.field = field


def b64(array, dtype):
    """Base64 of an array's bytes (little-endian), for the page's typed arrays."""
    return base64.b64encode(np.ascontiguousarray(array, dtype=dtype).tobytes()).decode("ascii")


def from_b64(text, dtype):
    return np.frombuffer(base64.b64decode(text), dtype=dtype)


@dataclass
class Snapshot:
    params: LashSetParams
    eye: object  # EyeRegion
    eye_source: str
    morphology: Morphology | None
    seed: int


def _number(value, field):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise EditError(f"{field}: {value!r} is not a number", field)
    return float(value)


class EditSession:
    """Editor state. ``version`` grows with every applied change.

    params : LashSetParams or None (the default person)
    eye : anything ``load_eye`` takes (None: the built-in default eye)
    """

    def __init__(self, params=None, eye=None, *, seed=0, prior=None):
        self.prior = default_prior() if prior is None else prior
        region = load_eye(eye)
        self.current = Snapshot(params.copy() if params is not None else default_params(), region,
                                "default" if eye is None else str(eye), region.morphology, int(seed))
        self.undo_stack, self.redo_stack = [], []
        self.version = 0
        self.eye_version = 0
        self._gesture = None
        self._geometry = None  # (version, payload, lashes)
        self._eye_payload = None  # (eye_version, payload)

    # -- properties ----------------------------------------------------------------------
    @property
    def params(self):
        return self.current.params

    @property
    def eye(self):
        return self.current.eye

    @property
    def seed(self):
        return self.current.seed

    # -- history -------------------------------------------------------------------------
    def _apply(self, snapshot, gesture=None):
        if gesture is None or gesture != self._gesture:
            self.undo_stack.append(self.current)
            del self.undo_stack[:-HISTORY]
        self._gesture = gesture
        self.redo_stack.clear()
        self._set(snapshot)

    def _set(self, snapshot):
        if snapshot.eye is not self.current.eye:
            self.eye_version += 1
        self.current = snapshot
        self.version += 1

    def undo(self):
        if not self.undo_stack:
            raise EditError("nothing to undo")
        self.redo_stack.append(self.current)
        self._gesture = None
        self._set(self.undo_stack.pop())

    def redo(self):
        if not self.redo_stack:
            raise EditError("nothing to redo")
        self.undo_stack.append(self.current)
        self._gesture = None
        self._set(self.redo_stack.pop())

    def _with(self, **changes):
        c = self.current
        d = {"params": c.params, "eye": c.eye, "eye_source": c.eye_source, "morphology": c.morphology,
             "seed": c.seed}
        d.update(changes)
        return Snapshot(**d)

    # -- ranges --------------------------------------------------------------------------
    def ranges(self, lid, name, kind="mean"):
        """(lo, hi), each (p,): the calibrated range the editor allows for a profile."""
        if name == "density":
            d = self.prior.density[lid]
            return (np.maximum(d["mean"] - 2 * d["subject_sd"], 0.0),
                    np.minimum(d["mean"] + 2 * d["subject_sd"], DENSITY_LIMIT))
        i = PARAMS.index(name)
        lo, hi = self.prior.ranges(lid) if kind == "mean" else self.prior.std_ranges(lid)
        return lo[i], hi[i]

    def _check_target(self, lid, name, kind):
        if lid not in LIDS:
            raise EditError(f"eyelid {lid!r} is not one of {', '.join(LIDS)}", "")
        if name != "density" and name not in PARAMS:
            raise EditError(f"{lid}: unknown parameter {name!r} (density or one of {', '.join(PARAMS)})", "")
        if name != "density" and kind not in KINDS:
            raise EditError(f"{lid}.{name}: kind {kind!r} is not mean or std", "")

    # -- edits ---------------------------------------------------------------------------
    def set_points(self, lid, name, kind, values, *, gesture=None):
        """Set control points of one profile. values: {index: value} (or a list of
        N_CONTROL values). Each value must lie in the calibrated range at its index."""
        self._check_target(lid, name, kind)
        if isinstance(values, (list, tuple)):
            if len(values) != N_CONTROL:
                raise EditError(f"{lid}.{name}: give {N_CONTROL} values, got {len(values)}", f"{lid}.{name}")
            values = dict(enumerate(values))
        kind = "mean" if name == "density" else kind
        label = f"{lid}.{name}" if name == "density" else f"{lid}.{name}.{kind}"
        lo, hi = self.ranges(lid, name, kind)
        profile = self.params.lid(lid).profile(name, kind).copy()
        unit = UNITS[name]
        for key, value in values.items():
            try:
                j = int(key)
            except (TypeError, ValueError):
                raise EditError(f"{label}: control point {key!r} is not an index 0..{N_CONTROL - 1}", label) from None
            field = f"{label}.{j}"
            if not 0 <= j < N_CONTROL:
                raise EditError(f"{label}: control point {j} is not an index 0..{N_CONTROL - 1}", label)
            x = _number(value, field)
            if not lo[j] - 1e-9 <= x <= hi[j] + 1e-9:
                raise EditError(f"{label}[{j}]: {x:g} is outside the calibrated range "
                                f"[{lo[j]:.4g}, {hi[j]:.4g}] ({unit})", field)
            profile[j] = x
        params = self.params.copy()
        target = params.lid(lid)
        if name == "density":
            target.density = profile
        else:
            (target.mean if kind == "mean" else target.std)[PARAMS.index(name)] = profile
        try:
            validate(params)
        except LashgenError as e:
            raise EditError(str(e), label) from None
        self._apply(self._with(params=params), gesture)

    def set_morphology(self, changes, *, gesture=None):
        """Change fields of the procedural eye's morphology (rebuilds the eye region)."""
        m = self.current.morphology
        if m is None:
            raise EditError(f"the eye ({self.current.eye_source}) is a registered mesh: its morphology is fixed",
                            "morphology")
        allowed = (*MORPHOLOGY_FIELDS, "side")
        clean = {}
        for key, value in dict(changes).items():
            if key not in allowed:
                raise EditError(f"morphology: unknown field {key!r} (allowed: {', '.join(allowed)})", "morphology")
            clean[key] = value if key == "side" else _number(value, f"morphology.{key}")
        try:
            m2 = m.replace(**clean)
        except LashgenError as e:
            raise EditError(f"morphology.{e}", f"morphology.{next(iter(clean), '')}") from None
        if m2 == m:
            return
        region = build_eye_region(m2)
        self._apply(self._with(eye=region, morphology=m2, eye_source="morphology"), gesture)

    def set_seed(self, seed):
        if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= MAX_SEED:
            raise EditError(f"seed: {seed!r} must be an integer in [0, {MAX_SEED}]", "seed")
        if seed != self.seed:
            self._apply(self._with(seed=int(seed)))

    def set_params(self, data, *, source="parameter file"):
        """Replace every profile by a parameter file's content (validated as `params check`)."""
        try:
            params = LashSetParams.from_dict(data, source=source)
        except LashgenError as e:
            raise EditError(str(e), "params") from None
        self._apply(self._with(params=params))

    def transfer(self, eye, *, source=None):
        """Put the lash set on another eye region (an EyeRegion, an eye file path, a
        Morphology, or None for the default eye); ``source`` names it on the page. The
        lashes keep their (u, v) and every other parameter."""
        try:
            region = load_eye(eye)
        except LashgenError as e:
            raise EditError(str(e), "eye") from None
        except (OSError, ValueError) as e:
            raise EditError(f"{eye}: cannot load eye region ({e})", "eye") from None
        if source is None:
            source = "default" if eye is None else ("morphology" if isinstance(eye, Morphology) else str(eye))
        self._apply(self._with(eye=region, morphology=region.morphology, eye_source=source))

    # -- what the page shows -------------------------------------------------------------
    def lashes(self):
        """The current LashSet (cached per version)."""
        if self._geometry is None or self._geometry[0] != self.version:
            lashes = sample_lashes(self.params, self.eye, self.seed, prior=self.prior)
            self._geometry = (self.version, None, lashes)
        return self._geometry[2]

    def geometry(self):
        """Lash centre lines per lid for the page: count, points (float32, n x SAMPLES x 3,
        mm, base64) and linear RGB albedo per point (float32, base64)."""
        lashes = self.lashes()
        if self._geometry[1] is not None:
            return self._geometry[1]
        pts, _ = lashes.curves(SAMPLES)
        alb = lashes.albedos(SAMPLES)
        out = {"version": self.version, "samples": SAMPLES, "lids": {}}
        for lid in LIDS:
            sel = lashes.lid_mask(lid)
            out["lids"][lid] = {"count": int(sel.sum()), "points": b64(pts[sel], "<f4"),
                                "albedo": b64(alb[sel], "<f4")}
        self._geometry = (self.version, out, lashes)
        return out

    def eye_payload(self):
        """The eye region's meshes for the page (float32 positions, uint32 triangle
        indices, base64) with each mesh's material name."""
        if self._eye_payload is None or self._eye_payload[0] != self.eye_version:
            meshes = {name: {"material": m.material, "positions": b64(m.vertices, "<f4"),
                             "indices": b64(m.faces, "<u4")} for name, m in self.eye.meshes.items()}
            self._eye_payload = (self.eye_version, {"eye_version": self.eye_version, "meshes": meshes})
        return self._eye_payload[1]

    def strands(self):
        return Strands.from_lashset(self.lashes(), samples=SAMPLES)

    def state(self):
        """The changing part of the state (sent after every change)."""
        m = self.current.morphology
        return {"version": self.version, "eye_version": self.eye_version, "seed": self.seed,
                "params": self.params.to_dict(),
                "counts": {lid: int(self.lashes().lid_mask(lid).sum()) for lid in LIDS},
                "expected": {lid: round(self.params.lid(lid).count, 2) for lid in LIDS},
                "morphology": None if m is None else m.to_dict(), "eye_source": self.current.eye_source,
                "can_undo": bool(self.undo_stack), "can_redo": bool(self.redo_stack)}

    def schema(self):
        """What does not change while editing: profile groups, units and calibrated ranges."""
        profiles = {}
        for lid in LIDS:
            d = {"density": {"range": [a.tolist() for a in self.ranges(lid, "density")]}}
            for name in PARAMS:
                d[name] = {kind: {"range": [a.tolist() for a in self.ranges(lid, name, kind)]} for kind in KINDS}
            profiles[lid] = d
        spec = Morphology.spec()
        return {"lids": list(LIDS), "lid_params": list(LID_PARAMS), "lash_params": list(LASH_PARAMS),
                "units": dict(UNITS, density=UNITS["density"]), "control_points": N_CONTROL,
                "mean_limits": MEAN_LIMITS, "std_limits": STD_LIMITS, "profiles": profiles,
                "morphology": {k: {"default": spec[k][0], "min": spec[k][1], "max": spec[k][2], "unit": spec[k][3]}
                               for k in MORPHOLOGY_FIELDS},
                "sides": ["left", "right"]}
