"""Eye-region morphology (lashgen/eye/morphology.py): every range validated with the field
named, the cross-field constraints, the file round trip and the random draws' ranges."""

import math

import numpy as np
import pytest

from lashgen.errors import LashgenError
from lashgen.eye.morphology import (APERTURES, LOWER_LID_COVER_RANGE, UPPER_LID_COVER_RANGE, Morphology,
                                    random_morphology)

SPEC = Morphology.spec()


def test_defaults_are_the_published_means_inside_their_ranges():
    m = Morphology()
    for name, (default, lo, hi, _) in SPEC.items():
        assert getattr(m, name) == default and (default is None or lo < default <= hi), name
    # fissure 27.1 x 9.7 mm (Read et al. 2006), eyeball 24 mm, cornea 7.8 mm
    assert (m.fissure_width, m.fissure_height, 2 * m.eyeball_radius, m.cornea_radius) == (27.1, 9.7, 24.0, 7.8)
    # the visible cornea 11.75 x 11 mm (schematic eye); the centred lids overlap it by 1.15 mm
    # (upper, within 1-2 mm) and 0.15 mm (lower, within 0-1 mm)
    assert 2 * (m.iris_radius + 0.25) == pytest.approx(11.75) and 2 * m.cornea_half_height == pytest.approx(11.0)
    assert 1.0 < m.upper_cover < 2.0 and 0.0 < m.lower_lid_cover < 1.0
    assert m.upper_cover + m.lower_lid_cover + m.fissure_height == pytest.approx(11.0)
    assert Morphology(upper_lid_cover=1.8).upper_cover == 1.8


def test_old_files_without_lid_covers_load_with_centred_lids():
    old = {"version": 1, "fissure_width": 27.1, "fissure_height": 9.0, "canthal_tilt": 3.5, "aperture": 1.0,
           "eyeball_radius": 12.0, "cornea_radius": 7.8, "iris_radius": 5.625, "pupil_radius": 1.8, "side": "left"}
    m = Morphology.from_dict(old)
    assert m.upper_lid_cover is None
    assert m.upper_cover == pytest.approx(1.5) and m.lower_lid_cover == pytest.approx(0.5)
    assert Morphology.from_dict(m.to_dict()) == m


@pytest.mark.parametrize("name", sorted(SPEC))
def test_each_range_is_validated_at_its_ends_with_the_field_named(name):
    _, lo, hi, unit = SPEC[name]
    ok = dict(pupil_radius=1.0, iris_radius=5.9, cornea_radius=7.8)  # keeps the cross-field rules out of the way
    ok.pop(name, None)
    for value in (lo, hi):  # the ends are allowed (cross-field rules aside)
        try:
            m = Morphology(**{**ok, name: value})
        except LashgenError as e:
            assert name not in str(e).split(":")[0], e  # only another field's rule may object
        else:
            assert getattr(m, name) == value
    span = hi - lo
    for value in (lo - 0.01 * span, hi + 0.01 * span, math.nan, "7", True):
        with pytest.raises(LashgenError) as err:
            Morphology(**{**ok, name: value})
        msg = str(err.value)
        assert msg.startswith(f"{name}: ") and f"[{lo}, {hi}] ({unit})" in msg, msg  # the field, its range, unit
        assert "outside the allowed range" in msg or "must be a number" in msg, msg


@pytest.mark.parametrize("changes,message", [
    (dict(side="middle"), r"^side: 'middle' must be one of left, right$"),
    (dict(eyeball_radius=10.5, iris_radius=6.4, cornea_radius=6.8), r"^iris_radius: 6.4 must be below 0.6 x eyeball_radius \(6.30 mm\)"),
    (dict(iris_radius=6.6, cornea_radius=6.8), r"^cornea_radius: 6.8 must exceed iris_radius \+ 0.3 \(6.90 mm\)"),
])
def test_cross_field_rules_name_the_field_and_the_bound(changes, message):
    with pytest.raises(LashgenError, match=message):
        Morphology(**changes)


def test_file_round_trip_and_named_apertures():
    m = Morphology(fissure_width=25.0, canthal_tilt=-2.0, aperture=0.3, side="right")
    d = m.to_dict()
    assert d["version"] == 1 and set(d) == {"version", "side", *SPEC}
    assert Morphology.from_dict(d) == m
    for name, value in APERTURES.items():
        assert Morphology.from_dict({"aperture": name}).aperture == value
    fields = {k: v for k, v in d.items() if k != "version"}
    assert m.replace(aperture=1.0) == Morphology(**{**fields, "aperture": 1.0}) != m
    with pytest.raises(LashgenError, match=r"^fissure_width: 40 is outside"):
        m.replace(fissure_width=40)  # edits are validated too


@pytest.mark.parametrize("data,message", [
    ({"version": 2}, r"^eye.json: version: 2 is not supported \(expected 1\)"),
    ({"colour": "blue"}, r"^eye.json: colour: unknown setting \(known: fissure_width, fissure_height, canthal_tilt, aperture"),
    ({"aperture": "squint"}, r"^eye.json: aperture: 'squint' is not one of open, half-closed, closed or a number"),
    ({"fissure_height": 20}, r"^eye.json: fissure_height: 20 is outside the allowed range \[6.0, 14.0\] \(mm\)$"),
    ([1, 2], r"^eye.json: a morphology file must be a JSON object"),
])
def test_bad_files_are_one_line_errors_naming_file_and_field(data, message):
    with pytest.raises(LashgenError, match=message) as err:
        Morphology.from_dict(data, source="eye.json")
    assert "\n" not in str(err.value)


def test_random_morphologies_stay_within_two_sd_of_the_published_means():
    draws = [random_morphology(np.random.default_rng([5, i])) for i in range(300)]
    # (mean, sd) each is drawn from (morphology.py's docstring and the sources it cites)
    for name, mean, sd in (("fissure_width", 27.1, 1.5), ("canthal_tilt", 3.5, 1.7),
                           ("eyeball_radius", 12.0, 0.35), ("iris_radius", 5.6, 0.21)):
        x = np.array([getattr(m, name) for m in draws])
        assert (x >= mean - 2 * sd - 1e-12).all() and (x <= mean + 2 * sd + 1e-12).all(), name
        # clipped (not truncated) at 2 sd: the mean stays, the sd is 0.96 sd, and 2.3 % of
        # the draws sit on each bound (normal tail beyond 2 sd)
        assert abs(x.mean() - mean) < 4 * sd / np.sqrt(len(x)), name
        assert x.std() == pytest.approx(0.96 * sd, rel=0.1), name
        assert np.mean(np.isclose(np.abs(x - mean), 2 * sd)) < 0.1, name
    assert {m.side for m in draws} == {"left", "right"}
    assert set(m.aperture for m in draws) <= {1.0, 0.85, 0.7}
    # the lid covers are uniform over their published ranges, and set the fissure height:
    # inside Read et al.'s 9.7 +- 2 x 1.2 mm, its mean within one sd of theirs
    for name, (lo, hi) in (("upper_lid_cover", UPPER_LID_COVER_RANGE), ("lower_lid_cover", LOWER_LID_COVER_RANGE)):
        x = np.array([getattr(m, name) for m in draws])
        assert lo - 1e-9 <= x.min() and x.max() <= hi + 1e-9, name
        assert abs(x.mean() - (lo + hi) / 2) < 4 * (hi - lo) / np.sqrt(12 * len(x)), name
    h = np.array([m.fissure_height for m in draws])
    assert 9.7 - 2.4 < h.min() and h.max() < 9.7 + 2.4 and abs(h.mean() - 9.7) < 1.2
    assert random_morphology(3) == random_morphology(3) != random_morphology(4)
