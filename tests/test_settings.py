"""One settings mechanism: fields with range, unit and help; one check; one file reader; the
command line made from the same fields, defaults written once."""

import argparse
from dataclasses import dataclass

import pytest

from lashgen.errors import LashgenError
from lashgen.settings import add_options, check, from_dict, from_options, range_setting, setting


@dataclass(frozen=True)
class Demo:
    iterations: int = setting(30, 0, 1000, help="Adam iterations")
    lr: float = setting(0.1, 0.0, 10.0, unit="log units", help="step", allowed=(lambda v: v > 0, "above 0"))
    model: str = setting("diffuse", choices=("diffuse", "hair"), help="lash model")
    ratio: float | None = setting(0.1, 0.0, 1.0, help="held ratio, null: free")
    size: tuple = setting((4, 8), parse=lambda t: tuple(int(x) for x in t.split(",")), help="sizes")
    quiet: bool = setting(False, help="no bar")
    share: float = setting(0.0, 0.0, 1.0, const=1.0, help="a share")
    yaw: tuple[float, float] = range_setting((-25, 25), -80, 80, unit="deg", help="camera yaw")
    height: tuple[float, float] | None = range_setting(None, 6, 14, unit="mm", help="null: from the iris")

    def __post_init__(self):
        check(self)


def parser():
    p = argparse.ArgumentParser()
    add_options(p, Demo)
    return p


def test_options_carry_the_fields_defaults_ranges_and_units():
    text = parser().format_help()
    assert "Adam iterations (default 30; an integer in [0, 1000])" in " ".join(text.split())
    assert "(default 0.1; a number in [0.0, 10.0] (log units), above 0)" in " ".join(text.split())
    assert "{diffuse,hair}" in text and "--quiet" in text
    assert "camera yaw (default -25.0,25.0; a range [low, high] in [-80, 80] (deg))" in " ".join(text.split())
    assert "--yaw LOW,HIGH" in text


def test_only_what_the_user_gives_replaces_a_default():
    args = parser().parse_args(["--iterations", "5", "--size", "1,2", "--share", "--yaw=-10,20"])
    s = from_options(Demo, args)
    assert (s.iterations, s.size, s.share, s.lr, s.model, s.quiet) == (5, (1, 2), 1.0, 0.1, "diffuse", False)
    assert s.yaw == (-10.0, 20.0) and Demo().yaw == (-25.0, 25.0) and Demo().height is None
    assert from_options(Demo, parser().parse_args([])) == Demo()


@pytest.mark.parametrize("argv, words", [(["--iterations", "5000"], "--iterations: 5000 is outside the allowed range [0, 1000]"),
                                         (["--lr", "0"], "--lr: 0.0 must be above 0 (log units)"),
                                         (["--ratio", "2"], "--ratio: 2.0 is outside the allowed range [0.0, 1.0]"),
                                         (["--yaw", "10,-10"], "--yaw: low 10.0 is above high -10.0; must be a range "
                                                               "[low, high] in [-80, 80] (deg)")])
def test_a_bad_option_is_one_line_naming_it(argv, words):
    with pytest.raises(LashgenError) as e:
        from_options(Demo, parser().parse_args(argv))
    assert str(e.value) == words


def test_a_settings_file_is_checked_field_by_field():
    s = from_dict(Demo, {"version": 1, "iterations": 7, "lr": 1, "ratio": None, "size": [2, 3], "yaw": [-5, 5],
                         "height": [8, 9]}, source="fit.json")
    assert s.lr == 1.0 and isinstance(s.lr, float) and s.ratio is None and s.size == (2, 3)
    assert s.yaw == (-5.0, 5.0) and all(isinstance(x, float) for x in s.yaw + s.height)
    assert from_dict(Demo, {"iterations": 7.0}, source="fit.json").iterations == 7  # a whole number written 7.0
    for data, words in (({"version": 2}, "fit.json: version: 2 is not supported"),
                        ({"iterationz": 3}, "fit.json: iterationz: unknown setting"),
                        ({"iterations": 2.5}, "fit.json: iterations: 2.5 must be an integer"),
                        ({"iterations": True}, "fit.json: iterations: True must be an integer"),
                        ({"model": "glossy"}, "fit.json: model: 'glossy' must be one of diffuse, hair"),
                        ({"lr": float("nan")}, "fit.json: lr: nan must be a number"),
                        ({"yaw": [10, -10]}, "fit.json: yaw: low 10 is above high -10; must be a range [low, high] "
                                             "in [-80, 80] (deg)"),
                        ({"yaw": [-100, 10]}, "fit.json: yaw: [-100, 10] is outside the allowed range [-80, 80] (deg)"),
                        ({"yaw": [1, 2, 3]}, "fit.json: yaw: [1, 2, 3] must be a range [low, high] in [-80, 80]"),
                        ({"yaw": [0, float("inf")]}, "fit.json: yaw: [0, inf] must be a range"),
                        ({"yaw": [False, 1]}, "fit.json: yaw: [False, 1] must be a range"),
                        ({"yaw": None}, "fit.json: yaw: None must be a range [low, high] in [-80, 80] (deg)"),
                        ({"height": 9}, "fit.json: height: 9 must be a range [low, high] in [6, 14] (mm), or null"),
                        ([1, 2], "fit.json: settings must be a JSON object")):
        with pytest.raises(LashgenError) as e:
            from_dict(Demo, data, source="fit.json")
        assert str(e.value).startswith(words) and "\n" not in str(e.value), (data, str(e.value))


def test_a_label_names_fields_as_their_file_section_does():
    """from_dict's ``label`` and ``names``: a section of a larger file, its keys named section.key."""
    with pytest.raises(LashgenError) as e:
        from_dict(Demo, {"yaw": [-90, 0]}, source="c.json", label=lambda n: f"camera.{n}", versioned=False)
    assert str(e.value) == "c.json: camera.yaw: [-90, 0] is outside the allowed range [-80, 80] (deg)"
    with pytest.raises(LashgenError, match=r"^c.json: camera.version: unknown setting"):
        from_dict(Demo, {"version": 1}, source="c.json", label=lambda n: f"camera.{n}", versioned=False)
    with pytest.raises(LashgenError, match=r"^camera.lr: unknown setting \(known: iterations, yaw\)$"):
        from_dict(Demo, {"lr": 1}, source=None, label=lambda n: f"camera.{n}", names=("iterations", "yaw"))
