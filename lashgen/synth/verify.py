"""``lashgen verify DIR``: check a dataset so that a copy can be trusted.

Checks: every manifest line parses; indices are unique; every row's files exist with the
recorded size and sha256; no partial (temporary) or orphaned files (files in the dataset
folders that no row references). Returns a list of problems (empty = good).
"""

from pathlib import Path

from lashgen.errors import LashgenError
from lashgen.synth import manifest
from lashgen.validate import inside
from lashgen.synth.sample import FILES, LINEAR, file_digest


def verify_dataset(out_dir, *, checksums=True):
    out_dir = Path(out_dir)
    problems = []
    if not out_dir.is_dir():
        return [f"{out_dir}: not a folder"]
    if not (out_dir / manifest.MANIFEST).is_file():
        return [f"{out_dir}: no {manifest.MANIFEST} (not a lashgen dataset, or nothing finished yet)"]
    rows, bad = manifest.read_rows(out_dir)
    problems += [f"{manifest.MANIFEST}: line {n}: {what}" for n, what in bad]
    seen, referenced = {}, set()
    for row in rows:
        idx = row.get("index")
        if idx in seen:
            problems.append(f"index {idx}: appears twice in the manifest")
        seen[idx] = row
        files = row.get("files", {})
        for key in ("image", "matte", "instances", "depth", "meta"):
            if key not in row:
                problems.append(f"index {idx}: row has no '{key}'")
        for key, rel in row.items():
            if key in manifest.NON_FILE_FIELDS:
                continue
            try:
                path = inside(out_dir, rel, f"index {idx}: {key}")
            except LashgenError as e:
                problems.append(str(e))
                continue
            referenced.add(rel)
            if not path.is_file():
                problems.append(f"index {idx}: {key} file {rel} is missing")
                continue
            rec = files.get(key)
            if rec is None:
                problems.append(f"index {idx}: no size/sha256 recorded for {rel}")
                continue
            size = path.stat().st_size
            if size != rec.get("size"):
                problems.append(f"index {idx}: {rel} has {size} bytes, the manifest says {rec.get('size')}")
            elif checksums:
                digest, _ = file_digest(path)
                if digest != rec.get("sha256"):
                    problems.append(f"index {idx}: {rel} does not match its sha256")
    folders = {folder for folder, _ in FILES.values()} | {LINEAR[0]}
    for folder in sorted(folders):
        d = out_dir / folder
        if not d.is_dir():
            continue
        for p in sorted(d.iterdir()):
            rel = f"{folder}/{p.name}"
            if p.name.startswith(".") and p.name.endswith(".part"):
                problems.append(f"{rel}: partial file left by an interrupted write")
            elif rel not in referenced:
                problems.append(f"{rel}: orphaned file (no manifest row references it)")
    return problems
