"""Eye files the page uploads: a morphology JSON, or a registered mesh with its annotation.

The server opens no path that a request names: the uploaded contents are written to a
private temporary folder under names the server makes, loaded from there, and the folder
is removed. Only self-contained mesh formats are taken (an OBJ's ``mtllib`` lines are
dropped: materials are not used, and a material path could point anywhere).
"""

import base64
import binascii
import json
from pathlib import Path
import re
import tempfile

from lashgen.errors import LashgenError
from lashgen.eye import Morphology, build_eye_region
from lashgen.eye.loading import load_registered_eye

UPLOAD_MESH_SUFFIXES = (".obj", ".ply", ".stl", ".off")
MAX_FILES = 4
FILE_KEYS = {"name", "text", "base64"}


class UploadError(LashgenError):
    pass


def _safe_name(name, i):
    """A plain file name for upload ``i`` (no folders, no dots in front)."""
    if not isinstance(name, str) or not name.strip():
        raise UploadError(f"files[{i}].name: give the uploaded file's name")
    base = re.sub(r"[^A-Za-z0-9._-]", "_", Path(name.replace("\\", "/")).name).lstrip(".")
    if not base:
        raise UploadError(f"files[{i}].name: {name!r} is not a file name")
    return base[:120]


def _contents(entry, i):
    """The bytes of one uploaded file: {"name", "text"} or {"name", "base64"}."""
    if not isinstance(entry, dict):
        raise UploadError(f"files[{i}]: must be an object {{name, text}} or {{name, base64}}")
    unknown = sorted(set(entry) - FILE_KEYS)
    if unknown:
        raise UploadError(f"files[{i}]: unknown field {unknown[0]!r} (fields: name, text, base64)")
    name = _safe_name(entry.get("name"), i)
    if ("text" in entry) == ("base64" in entry):
        raise UploadError(f"{name}: give exactly one of 'text' and 'base64'")
    if "text" in entry:
        if not isinstance(entry["text"], str):
            raise UploadError(f"{name}: text must be a string")
        return name, entry["text"].encode("utf-8")
    if not isinstance(entry["base64"], str):
        raise UploadError(f"{name}: base64 must be a string")
    try:
        return name, base64.b64decode(entry["base64"], validate=True)
    except (binascii.Error, ValueError):
        raise UploadError(f"{name}: base64: not valid base64") from None


def _strip_mtllib(data):
    return b"\n".join(line for line in data.split(b"\n") if not line.lstrip().startswith(b"mtllib"))


def eye_from_uploads(files):
    """EyeRegion from uploaded files: ``[{"name", "text" | "base64"}, ...]``.

    One JSON file: a morphology (as ``--eye FILE.json``). A mesh (.obj, .ply, .stl, .off) with
    its annotation JSON: a registered eye; the annotation's own ``mesh`` path is not followed.
    Returns (EyeRegion, source name). Errors name the uploaded file, not the server's folder.
    """
    if not isinstance(files, list) or not files:
        raise UploadError("files: give a list of uploaded files")
    if len(files) > MAX_FILES:
        raise UploadError(f"files: {len(files)} files, at most {MAX_FILES} (an eye file, or a mesh and its annotation)")
    named = dict(_contents(entry, i) for i, entry in enumerate(files))
    meshes = [n for n in named if Path(n).suffix.lower() in UPLOAD_MESH_SUFFIXES]
    jsons = [n for n in named if Path(n).suffix.lower() == ".json"]
    other = sorted(set(named) - set(meshes) - set(jsons))
    if other:
        raise UploadError(f"{other[0]}: not an eye file (a .json eye file, or a mesh "
                          f"({', '.join(UPLOAD_MESH_SUFFIXES)}) with its annotation .json)")
    if len(meshes) > 1 or len(jsons) != 1:
        raise UploadError("files: upload one eye file (.json), or one mesh with its annotation (.json)")
    ann_name = jsons[0]
    try:
        data = json.loads(named[ann_name].decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise UploadError(f"{ann_name}: not valid JSON ({getattr(e, 'msg', e)})") from None
    if not meshes:
        if isinstance(data, dict) and "mesh" in data:
            raise UploadError(f"{ann_name}: an annotation of mesh {data['mesh']!r}: upload the mesh with it")
        return build_eye_region(Morphology.from_dict(data, source=ann_name)), ann_name
    mesh_name = meshes[0]
    mesh_bytes = named[mesh_name]
    if mesh_name.lower().endswith(".obj"):
        mesh_bytes = _strip_mtllib(mesh_bytes)
    with tempfile.TemporaryDirectory(prefix="lashgen-upload-") as tmp:
        folder = Path(tmp)
        (folder / ann_name).write_bytes(named[ann_name])
        (folder / mesh_name).write_bytes(mesh_bytes)
        try:
            eye = load_registered_eye(folder / ann_name, mesh_path=folder / mesh_name)
        except LashgenError as e:
            raise UploadError(str(e).replace(f"{folder}/", "")) from None
        except Exception as e:  # noqa: BLE001 - a hostile mesh may break the reader in any way
            raise UploadError(f"{mesh_name}: cannot read mesh ({type(e).__name__})") from None
    eye.source = mesh_name
    return eye, f"{mesh_name} + {ann_name}"
