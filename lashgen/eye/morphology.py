"""Eye-region morphology parameters, with anatomical defaults and ranges.

Defaults and ranges come from published measurements:

- fissure width 27.1 +- 1.5 mm, height 9.7 +- 1.2 mm (Read et al. 2006, n=76); the allowed
  range is about mean +- 3 sd, widened a little for stylised use.
- canthal tilt (lateral canthus above medial) about 3.5 deg on average; the Japanese figure
  of 4.5 +- 1.7 gives the spread; range -4..14 deg covers down-slanted to strongly up-slanted.
- aperture: 1 open (straight gaze), 0.5 half closed, 0 closed; any value between works.
- eyeball diameter 24 mm (axial), cornea front radius 7.8 mm; the visible cornea is 11.75 mm
  wide and 11 mm tall (schematic eye): the limbus (iris_radius + LIMBUS_MARGIN) is
  11.75 / 2 mm on the default eye (iris_radius 5.625), and the sclera overlaps the cornea at
  the top and bottom so that it shows 11 mm tall (VISIBLE_CORNEA_ASPECT). The spread of the
  iris radius: white-to-white corneal diameter 11.71 +- 0.42 mm (Ruefer et al., J Cataract
  Refract Surg 2005;31:1982-8, n = 1240 eyes, second-hand) gives iris_radius 5.6 +- 0.21.
- upper_lid_cover: how far the open upper lid's margin (at its peak) lies below the top of
  the visible cornea, mm. In primary gaze the upper lid covers the top 1-2 mm of the cornea
  (clinical texts; Dutton's Atlas of Clinical and Surgical Orbital Anatomy gives 2-3 mm below the corneal top as the
  upper end) and the lower lid sits at its bottom or up to 1 mm above it (Dutton). The
  fissure height then places the lower lid (``lower_lid_cover`` gives its overlap), so a
  person drawn from both covers has fissure height = visible cornea height - both covers
  (8-10 mm for the 11 mm cornea: Dutton's 8-10 mm and within Read et al.'s 9.7 +- 1.2).
  None (the default, and files written before the field existed) centres the fissure on the
  cornea: the covers are the middles of their ranges (1.5 and 0.5 mm) when the fissure height
  is the cornea's height less both, and a taller or shorter fissure moves both lids by half
  the difference.
"""

from dataclasses import dataclass, fields, asdict
from lashgen.errors import LashgenError, where
from lashgen.settings import check, from_dict, setting

APERTURES = {"open": 1.0, "half-closed": 0.5, "closed": 0.0}
SIDES = ("left", "right")

# height / width of the visible cornea (11 x 11.75 mm, schematic eye): the sclera overlaps the
# cornea more at the top and bottom than at the sides
VISIBLE_CORNEA_ASPECT = 11.0 / 11.75
LIMBUS_MARGIN = 0.25  # mm, limbus radius = iris radius + this (the sclera overlaps the iris rim)
# the published ranges the synth sampler and random_morphology draw the lid covers from (mm)
UPPER_LID_COVER_RANGE = (1.0, 2.0)
LOWER_LID_COVER_RANGE = (0.0, 1.0)
FORMAT_VERSION = 1


@dataclass(frozen=True)
class Morphology:
    """Parameters of a procedural eye region. Units in ``Morphology.spec()``.

    side is the subject's eye ('left' or 'right'); lashgen's eye frame has +z out of the
    face (gaze), +y up and +x towards the subject's left, so a left eye's outer corner is
    at +x and a right eye's at -x.
    """

    fissure_width: float = setting(27.1, 22.0, 33.0, unit="mm")
    fissure_height: float = setting(9.7, 6.0, 14.0, unit="mm")
    canthal_tilt: float = setting(3.5, -4.0, 14.0, unit="deg")
    aperture: float = setting(1.0, 0.0, 1.0, unit="1 open, 0.5 half closed, 0 closed")
    eyeball_radius: float = setting(12.0, 10.5, 13.5, unit="mm")
    cornea_radius: float = setting(7.8, 6.8, 8.8, unit="mm")
    iris_radius: float = setting(5.625, 5.0, 6.6, unit="mm")
    pupil_radius: float = setting(1.8, 0.8, 4.0, unit="mm")
    upper_lid_cover: float | None = setting(None, -1.0, 4.0,
                                            unit="mm of the visible cornea's top under the open upper lid")
    side: str = setting("left", choices=SIDES, help="the subject's eye")

    def __post_init__(self):
        self.validate()

    @staticmethod
    def spec():
        """{field: (default, low, high, unit)} of the numeric fields (from their settings)."""
        return {f.name: (f.default, *f.metadata["range"], f.metadata["unit"]) for f in fields(Morphology)
                if f.metadata.get("range", (None, None)) != (None, None)}

    def validate(self, source=None):
        check(self, label=lambda name: where(source, name))
        if self.iris_radius >= self.eyeball_radius * 0.6:
            raise LashgenError(f"{where(source, 'iris_radius')}: {self.iris_radius} must be below 0.6 x "
                               f"eyeball_radius ({0.6 * self.eyeball_radius:.2f} mm)")
        if self.pupil_radius >= self.iris_radius - 0.5:
            raise LashgenError(f"{where(source, 'pupil_radius')}: {self.pupil_radius} must be at least "
                               f"0.5 mm below iris_radius ({self.iris_radius})")
        if self.cornea_radius <= self.iris_radius + 0.3:
            raise LashgenError(f"{where(source, 'cornea_radius')}: {self.cornea_radius} must exceed "
                               f"iris_radius + 0.3 ({self.iris_radius + 0.3:.2f} mm)")

    @property
    def cornea_half_height(self):
        """Half the visible cornea's height (mm): its top above the pupil centre."""
        return (self.iris_radius + LIMBUS_MARGIN) * VISIBLE_CORNEA_ASPECT

    @property
    def upper_cover(self):
        """upper_lid_cover, or when None the centred one (see the module's docstring), mm."""
        if self.upper_lid_cover is not None:
            return float(self.upper_lid_cover)
        mid_up, mid_lo = (sum(UPPER_LID_COVER_RANGE) / 2, sum(LOWER_LID_COVER_RANGE) / 2)
        nominal = 2 * self.cornea_half_height - mid_up - mid_lo
        return mid_up + 0.5 * (nominal - self.fissure_height)

    @property
    def lower_lid_cover(self):
        """How far the open lower lid's margin (at its lowest) lies above the bottom of the
        visible cornea (mm; negative: sclera shows below the cornea)."""
        return 2 * self.cornea_half_height - self.upper_cover - self.fissure_height

    def to_dict(self):
        return {"version": FORMAT_VERSION, **asdict(self)}

    @classmethod
    def from_dict(cls, data, *, source=None):
        """Build from a morphology file's content; unknown or ill-typed fields are errors.
        ``aperture`` may also be one of 'open', 'half-closed', 'closed'."""
        if isinstance(data, dict) and isinstance(data.get("aperture"), str):
            name = data["aperture"]
            if name not in APERTURES:
                raise LashgenError(f"{where(source, 'aperture')}: {name!r} is not one of "
                                   f"{', '.join(APERTURES)} or a number in [0, 1]")
            data = {**data, "aperture": APERTURES[name]}
        return from_dict(cls, data, source=source or "morphology", what="a morphology file")

    def replace(self, **changes):
        return Morphology(**{**asdict(self), **changes})


def fissure_height_for(iris_radius, upper_lid_cover, lower_lid_cover):
    """The fissure height (mm) at which the open lids overlap the visible cornea of an iris
    radius by these covers (mm)."""
    return 2 * (iris_radius + LIMBUS_MARGIN) * VISIBLE_CORNEA_ASPECT - upper_lid_cover - lower_lid_cover


def random_morphology(rng):
    """A plausible random morphology: normal draws around the published means,
    clipped to mean +- 2 sd (Read et al. 2006 for the fissure width, canthal tilt 3.5 +- 1.7,
    Ruefer et al. 2005 for the corneal diameter), the lid covers uniform over their published
    ranges (UPPER_ / LOWER_LID_COVER_RANGE), which set the fissure height."""
    import numpy as np

    rng = np.random.default_rng(rng)

    def draw(mean, sd):
        return float(np.clip(rng.normal(mean, sd), mean - 2 * sd, mean + 2 * sd))

    d = dict(
        fissure_width=draw(27.1, 1.5),
        fissure_height=draw(9.7, 1.2),  # drawn so the later draws stay as they were; replaced below
        canthal_tilt=draw(3.5, 1.7),
        aperture=float(rng.choice([1.0, 1.0, 1.0, 0.85, 0.7])),
        eyeball_radius=draw(12.0, 0.35),
        cornea_radius=draw(7.8, 0.25),
        iris_radius=draw(5.6, 0.21),
        pupil_radius=draw(1.9, 0.5),
        side=str(rng.choice(SIDES)),
    )
    up, lo = rng.uniform(*UPPER_LID_COVER_RANGE), rng.uniform(*LOWER_LID_COVER_RANGE)
    d.update(upper_lid_cover=float(up), fissure_height=float(fissure_height_for(d["iris_radius"], up, lo)))
    return Morphology(**d)
