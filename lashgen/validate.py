"""The validation layer for data that enters lashgen from outside (files, options).

Every check raises :class:`LashgenError` with one line that names where the value came
from (file and field, with its index), what was found and what is allowed. Readers call
these instead of trusting ``np.asarray`` / ``float``, which quietly turn strings and
booleans into numbers.
"""

from pathlib import Path

import numpy as np

from lashgen.errors import LashgenError

# no lash, eye or camera lies 10 m from the origin: larger coordinates are a units mistake
# (metres read as micrometres) or garbage, and they overflow squared distances in the fits
MAX_COORDINATE_MM = 1.0e4


def _kind(x):
    return "a boolean" if isinstance(x, bool) else "a string" if isinstance(x, str) else \
        "null" if x is None else f"a {type(x).__name__}"


def numbers(value, where, *, shape=None, expected="numbers", lo=None, hi=None):
    """``value`` as a float64 array of the given shape (None entries: any length), every
    entry a real number (not a string or a boolean), finite and within [lo, hi]."""
    if isinstance(value, np.ndarray) and value.dtype.kind in "iuf":
        a = value.astype(np.float64)
    else:
        try:
            obj = np.asarray(value, dtype=object)
        except ValueError:
            raise LashgenError(f"{where}: must be {expected} (rows of different lengths)") from None
        for x in obj.flat:
            if isinstance(x, bool) or not isinstance(x, (int, float, np.integer, np.floating)):
                raise LashgenError(f"{where}: must be {expected}, found {_kind(x)} ({x!r:.40})")
        try:
            a = obj.astype(np.float64)
        except OverflowError:
            raise LashgenError(f"{where}: holds a number too large for a 64-bit float") from None
    if shape is not None and (a.ndim != len(shape) or any(s is not None and s != n for s, n in zip(shape, a.shape))):
        raise LashgenError(f"{where}: must be {expected}, got shape {a.shape}")
    if not np.isfinite(a).all():
        raise LashgenError(f"{where}: holds a non-finite number (NaN or inf)")
    if lo is not None and (a < lo).any():
        raise LashgenError(f"{where}: {a[a < lo].flat[0]:g} is below the allowed minimum {lo:g}")
    if hi is not None and (a > hi).any():
        raise LashgenError(f"{where}: {a[a > hi].flat[0]:g} is above the allowed maximum {hi:g}")
    return a


def number(value, where, *, lo=None, hi=None, integer=False, unit=""):
    """One real number (an int when ``integer``) within [lo, hi]."""
    ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)
    if integer:
        ok = ok and float(value).is_integer()
    bounds = f"[{lo if lo is not None else '-inf'}, {hi if hi is not None else 'inf'}]"
    what = "an integer" if integer else "a number"
    suffix = f" {unit}" if unit else ""
    if not ok:
        raise LashgenError(f"{where}: must be {what} in {bounds}{suffix}, found {_kind(value)} ({value!r:.40})")
    if not np.isfinite(float(value)) or (lo is not None and value < lo) or (hi is not None and value > hi):
        raise LashgenError(f"{where}: {value!r:.40} is outside the allowed range {bounds}{suffix}")
    return int(value) if integer else float(value)


def points_mm(value, where, *, expected="[[x, y, z], ...] in mm"):
    """(k, 3) finite coordinates in mm, each within +-MAX_COORDINATE_MM."""
    a = numbers(value, where, shape=(None, 3), expected=expected)
    if a.size and np.abs(a).max() > MAX_COORDINATE_MM:
        raise LashgenError(f"{where}: coordinate {np.abs(a).max():.3g} mm is beyond +-{MAX_COORDINATE_MM:g} mm "
                           f"(wrong units?)")
    return a


def inside(root, relative, where):
    """``root / relative`` for a relative path that stays inside ``root`` (no '..' out of
    it, no absolute path, no link leaving it)."""
    if not isinstance(relative, str) or not relative:
        raise LashgenError(f"{where}: must be a relative file path (a non-empty string)")
    rel = Path(relative)
    if rel.is_absolute():
        raise LashgenError(f"{where}: {relative!r} is an absolute path; paths must stay inside {root}")
    root = Path(root).resolve()
    full = (root / rel).resolve()
    if full != root and root not in full.parents:
        raise LashgenError(f"{where}: {relative!r} points outside {root}")
    return full


def image_size(text, option, *, example="640x480", minimum=16):
    """(width, height) from a WIDTHxHEIGHT option value, each >= ``minimum`` pixels."""
    try:
        w, h = (int(x) for x in str(text).lower().split("x"))
        if w < minimum or h < minimum:
            raise ValueError
        return w, h
    except ValueError:
        raise LashgenError(f"{option}: {text!r} must be WIDTHxHEIGHT, each >= {minimum} (e.g. {example})") from None


# -- command-line option types (argparse ``type=``): a bad value is one line naming the option

MAX_SEED = 2 ** 32 - 1  # a seed fills one 32-bit word of a named random stream (lashgen.seeds)


def integer_option(lo, hi=None):
    """An argparse type: an integer in [lo, hi]."""
    import argparse

    def parse(text):
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if value < lo or (hi is not None and value > hi):
            raise argparse.ArgumentTypeError(f"{value} is outside the allowed range [{lo}, {hi if hi is not None else 'inf'}]")
        return value

    parse.__name__ = "integer"
    return parse


def number_option(lo=None, hi=None):
    """An argparse type: a finite number in [lo, hi]."""
    import argparse

    def parse(text):
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
        if not np.isfinite(value) or (lo is not None and value < lo) or (hi is not None and value > hi):
            raise argparse.ArgumentTypeError(f"{text} is outside the allowed range "
                                             f"[{lo if lo is not None else '-inf'}, {hi if hi is not None else 'inf'}]")
        return value

    parse.__name__ = "number"
    return parse


seed_option = integer_option(0, MAX_SEED)
count_option = integer_option(1)
