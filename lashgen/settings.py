"""Typed, validated settings: one field helper, one check, one reader of settings files and one
bridge to argparse, so that each setting's default, range, unit and help are written once.

    @dataclass(frozen=True)
    class FitSettings:
        iterations: int = setting(30, 0, 100000, help="Adam iterations")
        lr: float = setting(0.1, 1e-6, 10.0, help="Adam's step on log radius")

        def __post_init__(self):
            check(self)

    add_options(parser, FitSettings)                 # --iterations N (default 30; an integer in [0, 100000])
    from_options(FitSettings, args)                  # what the user gave; the rest the defaults
    from_dict(FitSettings, data, source="fit.json")  # a settings file

A ``range_setting`` is a ``[low, high]`` pair inside its bounds (a tuple of floats; a file
writes a list): ``yaw: tuple[float, float] = range_setting((-25.0, 25.0), -80, 80, unit="deg")``.

A refused value is one LashgenError line naming where it came from (a file, an option), the
field and what is allowed.
"""

import argparse
import copy
from dataclasses import MISSING, fields
import dataclasses
import math
import types
import typing

from lashgen.errors import LashgenError, where

SETTINGS_VERSION = 1


def setting(default, lo=None, hi=None, *, unit="", help="", choices=None, option=True, parse=None, allowed=None,
            const=None, pair=False):
    """A dataclass field with its range [lo, hi] (None: open), unit, one-line help and, for
    strings, its ``choices``. ``option``: whether ``add_options`` makes a command-line option of
    it; ``parse``: that option's converter (text -> value) where the field's type has none;
    ``allowed``: a (test, words) pair for what a range cannot say (e.g. 'a multiple of 16');
    ``const``: the value of the option given without one (``--photo`` alone: 1.0); ``pair``:
    the value is a [low, high] range inside [lo, hi] (``range_setting``)."""
    meta = {"range": (lo, hi), "unit": unit, "help": help, "choices": choices, "option": option, "parse": parse,
            "allowed": allowed, "const": const, "pair": pair}
    if isinstance(default, (list, dict)):
        return dataclasses.field(default_factory=lambda: copy.deepcopy(default), metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def range_setting(default, lo=None, hi=None, *, unit="", help="", option=True):
    """A field holding a [low, high] range inside [lo, hi]: a (low, high) tuple of floats
    (``default`` any pair, or None where the field's type allows null); on the command line
    ``--name LOW,HIGH``."""
    default = None if default is None else tuple(float(x) for x in default)
    return setting(default, lo, hi, unit=unit, help=help, option=option, parse=_parse_pair, pair=True)


def _parse_pair(text):
    """'low,high' -> (low, high) floats: a range option's argparse type."""
    try:
        low, high = (float(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a range LOW,HIGH") from None
    return low, high


def _kinds(annotation):
    """The plain types a field's annotation allows ((int,), (float, NoneType), (tuple,), ...)."""
    if isinstance(annotation, str):
        annotation = eval(annotation, {"typing": typing})  # noqa: S307 - our own annotations
    if isinstance(annotation, types.UnionType) or typing.get_origin(annotation) is typing.Union:
        return tuple(typing.get_origin(a) or a for a in typing.get_args(annotation))
    return (typing.get_origin(annotation) or annotation,)


def _real(x):
    """Whether ``x`` is a finite number (a bool is not one; nor an int beyond a float's range)."""
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        return False
    try:
        return math.isfinite(x)
    except OverflowError:
        return False


def _num(x):
    """A bound as its field writes it (10 for an int, 10.0 for a float)."""
    return str(x)


def allowed_text(f):
    """'an integer in [1, 100000]', 'one of cpu, cuda', ...: what a field takes, in words."""
    m, kinds = f.metadata, _kinds(f.type)
    if m.get("choices"):
        return f"one of {', '.join(map(str, m['choices']))}"
    lo, hi = m.get("range", (None, None))
    what = "a range [low, high]" if m.get("pair") else "an integer" if int in kinds and float not in kinds else \
        "a number" if float in kinds else "true or false" if bool in kinds else "a string" if str in kinds else \
        "an object" if dict in kinds else "a list"
    if lo is not None and hi is not None:
        what += f" in [{_num(lo)}, {_num(hi)}]"
    elif lo is not None:
        what += f" >= {_num(lo)}"
    elif hi is not None:
        what += f" <= {_num(hi)}"
    if m.get("unit"):
        what += f" ({m['unit']})"
    if m.get("allowed"):
        what += f", {m['allowed'][1]}"
    if type(None) in kinds:
        what += ", or null"
    return what


def _bad(value, kinds):
    """Whether ``value`` is not of the field's types (bool is not a number; an int is a float)."""
    if value is None:
        return type(None) not in kinds
    if isinstance(value, bool):
        return bool not in kinds
    if isinstance(value, int) and (int in kinds or float in kinds):
        return int not in kinds and not _real(value)
    if isinstance(value, float):
        return float not in kinds or not math.isfinite(value)
    return not any(k is not type(None) and isinstance(value, k) for k in kinds)


def check(obj, *, label=None):
    """Check every ``setting`` field of a settings dataclass instance: its type, range,
    choices and ``allowed`` test. ``label(name)`` names a field in the error (default: the
    name itself; from_options: its option)."""
    label = label or (lambda name: name)
    for f in fields(obj):
        m = f.metadata
        if "range" not in m:
            continue
        value, kinds = getattr(obj, f.name), _kinds(f.type)
        unit = f" ({m['unit']})" if m.get("unit") else ""
        if m.get("pair") and value is not None:
            _check_pair(f, value, label(f.name))
            continue
        if _bad(value, kinds) or (value is not None and m.get("choices") and value not in m["choices"]):
            raise LashgenError(f"{label(f.name)}: {value!r:.60} must be {allowed_text(f)}")
        if value is None or isinstance(value, bool) or not isinstance(value, (int, float)):
            if value is not None and m.get("allowed") and not m["allowed"][0](value):
                raise LashgenError(f"{label(f.name)}: {value!r:.60} must be {m['allowed'][1]}")
            continue
        lo, hi = m["range"]
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            raise LashgenError(f"{label(f.name)}: {value!r} is outside the allowed range {_bounds(f)}")
        if m.get("allowed") and not m["allowed"][0](value):
            raise LashgenError(f"{label(f.name)}: {value!r} must be {m['allowed'][1]}{unit}")


def _bounds(f):
    """'[lo, hi] (unit)' of a field, an open end as -inf or inf."""
    lo, hi = f.metadata["range"]
    unit = f" ({f.metadata['unit']})" if f.metadata.get("unit") else ""
    return f"[{_num(lo) if lo is not None else '-inf'}, {_num(hi) if hi is not None else 'inf'}]{unit}"


def _check_pair(f, value, name):
    """A range field's value: two finite numbers, low <= high, both inside the field's bounds."""
    if not (isinstance(value, (tuple, list)) and len(value) == 2 and all(_real(x) for x in value)):
        shown = list(value) if isinstance(value, tuple) else value
        raise LashgenError(f"{name}: {shown!r:.60} must be {allowed_text(f)}")
    low, high = value
    if low > high:
        raise LashgenError(f"{name}: low {low!r} is above high {high!r}; must be {allowed_text(f)}")
    lo, hi = f.metadata["range"]
    if (lo is not None and low < lo) or (hi is not None and high > hi):
        raise LashgenError(f"{name}: [{low!r}, {high!r}] is outside the allowed range {_bounds(f)}")


def from_dict(cls, data, *, source, what="settings", label=None, names=None, versioned=True):
    """A settings dataclass from a file's JSON object: ``version`` checked (if given and
    ``versioned``: a file's top level, not a section of one), unknown keys refused, integers
    taken for floats, whole floats for integers and lists for tuples; every error one line
    naming ``source`` (None: none) and the field as ``label(name)`` writes it (default: the
    name). ``names``: the fields the data may set (default: every one)."""
    label = label or (lambda name: name)
    if not isinstance(data, dict):
        raise LashgenError(where(source, f"{what} must be a JSON object"))
    data = dict(data)
    if versioned:
        version = data.pop("version", SETTINGS_VERSION)
        if version != SETTINGS_VERSION:
            raise LashgenError(where(source, f"version: {version!r} is not supported (expected {SETTINGS_VERSION})"))
    known = {f.name: f for f in fields(cls) if f.init and (names is None or f.name in names)}
    for key in data:
        if key not in known:
            raise LashgenError(where(source, f"{label(key)}: unknown setting (known: {', '.join(known)})"))
    written = {key: _as_written(known[key], value) for key, value in data.items()}
    try:
        cls(**written)  # checked as written, so that an error quotes the file's own value
        return cls(**{key: _typed(known[key], value) for key, value in written.items()})
    except LashgenError as e:
        raise LashgenError(where(source, _relabel(str(e), cls, label))) from None
    except TypeError as e:  # a required field missing
        raise LashgenError(where(source, str(e))) from None


def _as_written(f, value):
    """A file's value in the field's container: a JSON list as a tuple, 64.0 as 64 for an integer."""
    kinds = _kinds(f.type)
    if isinstance(value, list) and tuple in kinds:
        return tuple(value)
    if isinstance(value, float) and int in kinds and float not in kinds and value.is_integer():
        return int(value)
    return value


def _typed(f, value):
    """A checked value as its field holds it: an integer of a float field, or of a range, as a float."""
    kinds = _kinds(f.type)
    if f.metadata.get("pair") and value is not None:
        return tuple(float(x) for x in value)
    if float in kinds and int not in kinds and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    return value


def _relabel(text, cls, label):
    """An error that starts with a field's name, with the name as ``label`` writes it."""
    name = text.split(":")[0]
    return label(name) + text[len(name):] if name in {f.name for f in fields(cls)} else text


def option_name(name):
    return "--" + name.replace("_", "-")


def _default(f):
    if f.default is not MISSING:
        return f.default
    if f.default_factory is not MISSING:
        return f.default_factory()
    return MISSING


def _converter(f):
    """argparse type= of a field's option: the field's parse, or int / float / str."""
    if f.metadata.get("parse"):
        return f.metadata["parse"]
    kinds = _kinds(f.type)
    return int if int in kinds and float not in kinds else float if float in kinds else str


def add_options(parser, cls, names=None):
    """Add an option per ``setting`` field of ``cls`` (those in ``names``, or every one marked
    ``option``): ``--field-name``, its default, range and unit in the help. Each option's
    argparse default is None, so ``given`` tells what the user gave from what they did not."""
    for f in fields(cls):
        m = f.metadata
        if "range" not in m or (names is None and not m.get("option")) or (names is not None and f.name not in names):
            continue
        default = _default(f)
        shown = "none" if default is None else ",".join(map(str, default)) if isinstance(default, (tuple, list)) \
            else str(default)
        help_text = f"{m.get('help', '')} (default {shown}; {allowed_text(f)})".strip()
        if bool in _kinds(f.type):
            parser.add_argument(option_name(f.name), action="store_true", default=None, help=m.get("help", ""))
            continue
        extra = {} if m.get("const") is None else {"nargs": "?", "const": m["const"]}
        metavar = None if m.get("choices") else "LOW,HIGH" if m.get("pair") else f.name.split("_")[-1].upper()
        parser.add_argument(option_name(f.name), dest=f.name, type=_converter(f), default=None,
                            choices=m.get("choices"), help=help_text.replace("%", "%%"), metavar=metavar, **extra)


def given(args, cls):
    """{field: value} of the options of ``cls`` the user gave (argparse's None: not given)."""
    return {f.name: getattr(args, f.name) for f in fields(cls)
            if "range" in f.metadata and getattr(args, f.name, None) is not None}


def from_options(cls, args, **fixed):
    """``cls`` from the given options and ``fixed`` values; an error names the option."""
    try:
        return cls(**{**given(args, cls), **fixed})
    except LashgenError as e:
        raise LashgenError(_relabel(str(e), cls, option_name)) from None
