"""Small file helpers shared by every writer: atomic writes and JSON reading with
one-line errors."""

import json
import os
import tempfile
from pathlib import Path

from lashgen.errors import LashgenError

_UMASK = os.umask(0)
os.umask(_UMASK)


def atomic_write_bytes(path, data):
    """Write ``data`` to ``path`` through a temporary file in the same folder, then
    rename, so a reader never sees a partial file and a crash leaves the old file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".part")
    try:
        os.fchmod(fd, 0o666 & ~_UMASK)  # mkstemp makes 0600 files; give the usual mode
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def atomic_write_text(path, text):
    atomic_write_bytes(path, text.encode("utf-8"))


def write_json(path, obj, *, indent=1):
    atomic_write_text(path, json.dumps(obj, indent=indent) + "\n")


def read_json(path, *, what="file"):
    """Parsed JSON of ``path``; a missing or malformed file raises LashgenError."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise LashgenError(f"{path}: {what} not found") from None
    except OSError as e:
        raise LashgenError(f"{path}: cannot read {what} ({e.strerror})") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as e:
        raise LashgenError(f"{path}: not valid JSON (line {e.lineno}, column {e.colno}: {e.msg})") from None


def pretty_json(obj):
    """Indented JSON with lists of numbers kept on one line (parameter files stay readable)."""
    import re

    text = json.dumps(obj, indent=2)
    number_list = re.compile(r"\[\s*(-?[\d.eE+-]+(?:,\s*-?[\d.eE+-]+)*)\s*\]")
    return number_list.sub(lambda m: "[" + ", ".join(x.strip() for x in m.group(1).split(",")) + "]", text) + "\n"
