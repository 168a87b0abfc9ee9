"""Eye-region morphology parameters, with anatomical defaults and ranges.

Defaults and ranges come from ``shared/reference/anthropometry.md``:

- fissure width 27.1 +- 1.5 mm, height 9.7 +- 1.2 mm (Read et al. 2006, n=76); the allowed
  range is about mean +- 3 sd, widened a little for stylised use.
- canthal tilt (lateral canthus above medial) about 3.5 deg on average; the Japanese figure
  of 4.5 +- 1.7 gives the spread; range -4..14 deg covers down-slanted to strongly up-slanted.
- aperture: 1 open (straight gaze), 0.5 half closed, 0 closed; any value between works.
- eyeball diameter 24 mm (axial), cornea front radius 7.8 mm and diameter about 11.75 mm.
"""

from dataclasses import dataclass, fields, asdict
import math

from lashgen.errors import LashgenError, where

APERTURES = {"open": 1.0, "half-closed": 0.5, "closed": 0.0}
SIDES = ("left", "right")

# field -> (default, low, high, unit); the morphology file uses these names
_SPEC = {
    "fissure_width": (27.1, 22.0, 33.0, "mm"),
    "fissure_height": (9.7, 6.0, 14.0, "mm"),
    "canthal_tilt": (3.5, -4.0, 14.0, "deg"),
    "aperture": (1.0, 0.0, 1.0, "1 open, 0.5 half closed, 0 closed"),
    "eyeball_radius": (12.0, 10.5, 13.5, "mm"),
    "cornea_radius": (7.8, 6.8, 8.8, "mm"),
    "iris_radius": (5.9, 5.2, 6.6, "mm"),
    "pupil_radius": (1.8, 0.8, 4.0, "mm"),
}
FORMAT_VERSION = 1


@dataclass(frozen=True)
class Morphology:
    """Parameters of a procedural eye region. Units in ``Morphology.spec()``.

    side is the subject's eye ('left' or 'right'); lashgen's eye frame has +z out of the
    face (gaze), +y up and +x towards the subject's left, so a left eye's outer corner is
    at +x and a right eye's at -x.
    """

    fissure_width: float = 27.1
    fissure_height: float = 9.7
    canthal_tilt: float = 3.5
    aperture: float = 1.0
    eyeball_radius: float = 12.0
    cornea_radius: float = 7.8
    iris_radius: float = 5.9
    pupil_radius: float = 1.8
    side: str = "left"

    def __post_init__(self):
        self.validate()

    @staticmethod
    def spec():
        """{field: (default, low, high, unit)}"""
        return dict(_SPEC)

    def validate(self, source=None):
        for name, (_, lo, hi, unit) in _SPEC.items():
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value) \
                    or not lo <= value <= hi:
                raise LashgenError(f"{where(source, name)}: {value!r} is outside the allowed range "
                                   f"[{lo}, {hi}] ({unit})")
        if self.side not in SIDES:
            raise LashgenError(f"{where(source, 'side')}: {self.side!r} is not one of {', '.join(SIDES)}")
        if self.iris_radius >= self.eyeball_radius * 0.6:
            raise LashgenError(f"{where(source, 'iris_radius')}: {self.iris_radius} must be below 0.6 x "
                               f"eyeball_radius ({0.6 * self.eyeball_radius:.2f} mm)")
        if self.pupil_radius >= self.iris_radius - 0.5:
            raise LashgenError(f"{where(source, 'pupil_radius')}: {self.pupil_radius} must be at least "
                               f"0.5 mm below iris_radius ({self.iris_radius})")
        if self.cornea_radius <= self.iris_radius + 0.3:
            raise LashgenError(f"{where(source, 'cornea_radius')}: {self.cornea_radius} must exceed "
                               f"iris_radius + 0.3 ({self.iris_radius + 0.3:.2f} mm)")

    def to_dict(self):
        return {"version": FORMAT_VERSION, **asdict(self)}

    @classmethod
    def from_dict(cls, data, *, source=None):
        """Build from a morphology file's content; unknown or ill-typed fields are errors.
        ``aperture`` may also be one of 'open', 'half-closed', 'closed'."""
        if not isinstance(data, dict):
            raise LashgenError(f"{where(source, '')}: a morphology file holds a JSON object")
        data = dict(data)
        version = data.pop("version", FORMAT_VERSION)
        if version != FORMAT_VERSION:
            raise LashgenError(f"{where(source, 'version')}: {version!r} is not supported (expected {FORMAT_VERSION})")
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise LashgenError(f"{where(source, unknown[0])}: unknown field (allowed: {', '.join(sorted(known))})")
        if isinstance(data.get("aperture"), str):
            name = data["aperture"]
            if name not in APERTURES:
                raise LashgenError(f"{where(source, 'aperture')}: {name!r} is not one of "
                                   f"{', '.join(APERTURES)} or a number in [0, 1]")
            data["aperture"] = APERTURES[name]
        try:
            return cls(**data)
        except LashgenError as e:
            # re-raise with the file name in front
            raise LashgenError(f"{source}: {e}" if source else str(e)) from None

    def replace(self, **changes):
        return Morphology(**{**asdict(self), **changes})


def random_morphology(rng):
    """A plausible random morphology: normal draws around the published means,
    clipped to mean +- 2 sd (Read et al. 2006 for the fissure, canthal tilt 3.5 +- 1.7)."""
    import numpy as np

    rng = np.random.default_rng(rng)

    def draw(mean, sd):
        return float(np.clip(rng.normal(mean, sd), mean - 2 * sd, mean + 2 * sd))

    return Morphology(
        fissure_width=draw(27.1, 1.5),
        fissure_height=draw(9.7, 1.2),
        canthal_tilt=draw(3.5, 1.7),
        aperture=float(rng.choice([1.0, 1.0, 1.0, 0.85, 0.7])),
        eyeball_radius=draw(12.0, 0.35),
        cornea_radius=draw(7.8, 0.25),
        iris_radius=draw(5.9, 0.2),
        pupil_radius=draw(1.9, 0.5),
        side=str(rng.choice(SIDES)),
    )
