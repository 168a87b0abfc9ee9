"""The dataset manifest: DIR/manifest.jsonl, one JSON line per finished sample.

A row is appended only after every file of its sample has been written completely
(each file is written to a temporary name and renamed). Appends are single writes
followed by fsync; a crash in the middle of one leaves at most a partial last line,
which ``repair`` cuts off before a resumed run appends again.
"""

import json
import os
from pathlib import Path

MANIFEST = "manifest.jsonl"


def read_rows(out_dir):
    """(rows, problems): parsed rows in file order and a list of (line number, problem)."""
    path = Path(out_dir) / MANIFEST
    rows, problems = [], []
    if not path.exists():
        return rows, problems
    with open(path, "rb") as f:
        data = f.read()
    lines = data.split(b"\n")
    for n, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
        except (ValueError, RecursionError):
            last = n == len(lines) or (n == len(lines) - 1 and lines[-1] == b"")
            problems.append((n, "truncated last line" if last and not data.endswith(b"\n") else "malformed line"))
            continue
        problem = row_problem(row)
        if problem:
            problems.append((n, problem))
        else:
            rows.append(row)
    return rows, problems


# the row fields that are not file paths
NON_FILE_FIELDS = ("index", "seed", "files", "lashes")


def row_problem(row):
    """What is wrong with a parsed manifest row (None when nothing): the index a
    non-negative integer, file fields strings, ``files`` a map of {"size": int, "sha256": str}."""
    if not isinstance(row, dict):
        return "not a JSON object"
    index = row.get("index")
    if isinstance(index, bool) or not isinstance(index, int) or index < 0:
        return f"index: {index!r} is not a non-negative integer"
    files = row.get("files", {})
    if not isinstance(files, dict):
        return "files: must be an object of {key: {size, sha256}}"
    for key, rec in files.items():
        if not isinstance(rec, dict) or isinstance(rec.get("size"), bool) or not isinstance(rec.get("size"), int) \
                or not isinstance(rec.get("sha256"), str):
            return f"files.{key}: must be {{\"size\": bytes, \"sha256\": hex digest}}"
    for key, value in row.items():
        if key not in NON_FILE_FIELDS and not isinstance(value, str):
            return f"{key}: must be a file path relative to the dataset, found {type(value).__name__}"
    return None


def repair(out_dir):
    """Cut a partial last line (from a crash during an append). Returns bytes removed."""
    path = Path(out_dir) / MANIFEST
    if not path.exists():
        return 0
    size = path.stat().st_size
    with open(path, "rb+") as f:
        data = f.read()
        if not data or data.endswith(b"\n"):
            return 0
        keep = data.rfind(b"\n") + 1
        f.truncate(keep)
        f.flush()
        os.fsync(f.fileno())
    return size - keep


def append_row(out_dir, row):
    """Append one row atomically enough: one write, fsync; on failure (disk full) the file
    is cut back to its previous length so it never holds a partial row."""
    path = Path(out_dir) / MANIFEST
    line = (json.dumps(row, separators=(",", ":")) + "\n").encode()
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
    try:
        before = os.fstat(fd).st_size
        try:
            written = os.write(fd, line)
            if written != len(line):
                raise OSError(28, "short write to the manifest")
            os.fsync(fd)
        except OSError:
            os.ftruncate(fd, before)
            raise
    finally:
        os.close(fd)
