"""Lighting and camera rigs, kept as data under ``scenes/rigs/`` (JSON).

    {"version": 1, "name": "...", "target": [x, y, z],
     "lights": [{"name", "type": "rectangle", "position", "size": [w, h], "radiance",
                 "colour_temperature" (K), "target" (optional, default: the rig target)},
                {"name", "type": "environment", "top", "bottom", "colour_temperature"}],
     "cameras": [{"name", "position", "target", "up", "fov" (deg), "aperture_radius" (mm),
                  "focus": "target" | distance in mm}]}

Positions are mm in the eye frame (eyeball centre at the origin). ``rig NAME`` looks in
the package's scenes/rigs; a path to a JSON file works too.
"""

from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from lashgen.errors import LashgenError
from lashgen.fileio import read_json
from lashgen.camera import Camera, look_at


@dataclass
class Rig:
    name: str
    target: np.ndarray
    lights: list = field(default_factory=list)
    cameras: list = field(default_factory=list)  # raw camera dicts (see cameras())

    def cameras_at(self, width, height, *, names=None):
        """Camera objects at a resolution; ``names`` selects a subset in rig order."""
        out = []
        for c in self.cameras:
            if names is not None and c["name"] not in names:
                continue
            target = np.asarray(c.get("target", self.target), dtype=float)
            pos = np.asarray(c["position"], dtype=float)
            focus = c.get("focus", "target")
            dist = float(np.linalg.norm(target - pos)) if focus == "target" else float(focus)
            out.append(Camera(int(width), int(height), float(c["fov"]), look_at(pos, target, c.get("up", [0, 1, 0])),
                              float(c.get("aperture_radius", 0.0)), dist, c["name"]))
        if names is not None and len(out) != len(names):
            missing = sorted(set(names) - {c["name"] for c in self.cameras})
            raise LashgenError(f"rig {self.name}: no camera named {missing[0]!r}")
        return out


def rigs_dir():
    """The rigs folder: inside the installed package (lashgen.scenes), or the checkout's
    top-level scenes/ when running from source."""
    try:
        return Path(str(resources.files("lashgen.scenes").joinpath("rigs")))
    except ModuleNotFoundError:
        return Path(__file__).resolve().parents[2] / "scenes" / "rigs"


def rig_path(name):
    p = Path(name)
    if p.suffix == ".json":
        if not p.exists():
            raise LashgenError(f"{p}: rig file not found")
        return p
    path = rigs_dir() / f"{name}.json"
    if not path.is_file():
        avail = sorted(x.stem for x in rigs_dir().glob("*.json"))
        raise LashgenError(f"rig {name!r}: not found (built-in rigs: {', '.join(avail)}; or give a .json path)")
    return path


def load_rig(name):
    path = rig_path(name)
    d = read_json(path, what="rig file")
    if not isinstance(d, dict) or d.get("version") != 1:
        raise LashgenError(f"{path}: version: must be 1")
    for i, light in enumerate(d.get("lights", [])):
        if light.get("type") not in ("rectangle", "environment"):
            raise LashgenError(f"{path}: lights[{i}].type: {light.get('type')!r} is not rectangle or environment")
        if light["type"] == "rectangle":
            for key in ("position", "size", "radiance"):
                if key not in light:
                    raise LashgenError(f"{path}: lights[{i}].{key}: missing")
    for i, cam in enumerate(d.get("cameras", [])):
        for key in ("name", "position", "fov"):
            if key not in cam:
                raise LashgenError(f"{path}: cameras[{i}].{key}: missing")
    return Rig(d.get("name", path.stem), np.asarray(d.get("target", [0, 0, 10]), dtype=float),
               list(d.get("lights", [])), list(d.get("cameras", [])))
