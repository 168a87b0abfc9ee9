"""The capture format: one versioned reader and writer of ``capture.json`` and its views,
used by ``lashgen capture`` (writes), the appearance fit and the reconstruction (read).

A capture is a folder with ``capture.json`` (real captures in the same format work the
same way). Every view needs width, height and either fov + to_world (Mitsuba) or K +
world_to_camera (OpenCV), focus_distance, aperture_radius and an image (``image_linear``
EXR preferred, else the sRGB ``image``). Optional per view: ``image_repeat`` (a second
shot of the same view, independent noise: the photos' own noise floor) and, for synthetic
captures, ``truth_matte`` / ``truth_instances`` (the label pass's alpha matte and lash
ids). ``truth.json`` is only read by scoring code, never by a fit or a reconstruction.

Plain numpy (no renderer): camera conventions are :mod:`lashgen.camera`'s.
"""

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from lashgen.camera import Camera
from lashgen.errors import LashgenError
from lashgen.fileio import read_json, write_json
from lashgen.model.params import LASH_MODELS
from lashgen.validate import number, numbers

CAPTURE_VERSION = 1
CAPTURE_FILE = "capture.json"


@dataclass
class View:
    """One calibrated view of a capture: its camera and the files it points to (relative
    to the capture folder). ``image`` and ``repeat`` hold the photos as linear RGB
    (h, w, 3) float32 once loaded (:meth:`Capture.load_views`); ``path`` is the file the
    image came from."""

    name: str
    camera: Camera
    image_file: str | None = None
    linear_file: str | None = None
    repeat_file: str | None = None
    truth_matte_file: str | None = None
    truth_instances_file: str | None = None
    image: np.ndarray | None = field(default=None, repr=False)
    repeat: np.ndarray | None = field(default=None, repr=False)
    path: str | None = None

    def to_row(self):
        row = {"name": self.name}
        for key, value in (("image", self.image_file), ("image_linear", self.linear_file),
                           ("image_repeat", self.repeat_file), ("truth_matte", self.truth_matte_file),
                           ("truth_instances", self.truth_instances_file)):
            if value is not None:
                row[key] = value
        row.update({k: v for k, v in self.camera.to_dict().items() if k != "name"})
        return row

    @classmethod
    def from_row(cls, row, *, where, index):
        if not isinstance(row, dict):
            raise LashgenError(f"{where}: must be an object")
        name = str(row.get("name", f"view{index}"))
        camera = camera_from_row(row, where)
        camera.name = name
        files = {}
        for key, attr in (("image", "image_file"), ("image_linear", "linear_file"), ("image_repeat", "repeat_file"),
                          ("truth_matte", "truth_matte_file"), ("truth_instances", "truth_instances_file")):
            value = row.get(key)
            if value is not None and not isinstance(value, str):
                raise LashgenError(f"{where}: {key}: must be a relative file path (a string)")
            files[attr] = value
        return cls(name, camera, **files)

    def resized(self, width, height):
        """The view at another resolution: camera rescaled, loaded photos resampled."""
        import cv2

        if (width, height) == (self.camera.width, self.camera.height):
            return self

        def resize(img):
            return None if img is None else cv2.resize(img, (width, height), interpolation=cv2.INTER_AREA)

        return replace(self, camera=self.camera.resized(width, height), image=resize(self.image),
                       repeat=resize(self.repeat))


def camera_from_row(row, where):
    """A view row's Camera, from Mitsuba's fov + to_world or OpenCV's K + world_to_camera."""
    if "to_world" not in row and {"K", "world_to_camera"} <= set(row):
        # rebuild Mitsuba's to_world from OpenCV extrinsics; fov from K
        try:
            k = np.asarray(row["K"], dtype=float)
            rt = np.asarray(row["world_to_camera"], dtype=float)
        except (TypeError, ValueError):
            raise LashgenError(f"{where}: K and world_to_camera must be matrices of numbers") from None
        if k.shape != (3, 3) or rt.shape != (3, 4):
            raise LashgenError(f"{where}: K must be 3x3 and world_to_camera 3x4")
        if "width" not in row:
            raise LashgenError(f"{where}: width: missing")
        flip = np.diag([-1.0, -1.0, 1.0])
        inv = np.eye(4)
        inv[:3, :3] = flip @ rt[:, :3]
        inv[:3, 3] = flip @ rt[:, 3]
        if abs(np.linalg.det(inv[:3, :3])) < 1e-9 or k[0, 0] <= 0:
            raise LashgenError(f"{where}: world_to_camera is singular or K has no positive focal length")
        row = dict(row, to_world=np.linalg.inv(inv).tolist(),
                   fov=float(np.degrees(2 * np.arctan(float(row["width"]) / (2 * k[0, 0])))))
    for key in ("width", "height", "fov", "to_world"):
        if key not in row:
            raise LashgenError(f"{where}: {key}: missing (a view needs width, height, fov and to_world, "
                               f"or K and world_to_camera)")
    number(row["width"], f"{where}: width", lo=1, hi=65536, integer=True)
    number(row["height"], f"{where}: height", lo=1, hi=65536, integer=True)
    number(row["fov"], f"{where}: fov", lo=0.1, hi=170.0, unit="deg")
    for key, lo in (("focus_distance", 1e-3), ("aperture_radius", 0.0)):
        if key in row:
            number(row[key], f"{where}: {key}", lo=lo, hi=1e6, unit="mm")
    to_world = numbers(row["to_world"], f"{where}: to_world", shape=(4, 4), expected="a 4x4 matrix of numbers")
    if abs(np.linalg.det(to_world[:3, :3])) < 1e-9:
        raise LashgenError(f"{where}: to_world: its 3x3 part is singular")
    return Camera.from_dict(row, source=where)


@dataclass
class Capture:
    """A multi-view capture folder: its views and what the scene held (lights, eye mesh,
    lash strands, appearance constants). Read with :meth:`read`, written with
    :meth:`write` (atomically)."""

    root: Path
    views: list
    strands: str | None = "strands.json"
    eye_mesh: str | None = None
    eye_registered: str | None = None
    lights: list = field(default_factory=list)
    light_target: list | None = None
    exposure_scale: float = 1.0
    lash_model: str = "hair"
    # every appearance constant of the scene a fit must reproduce (render.scene.Look's
    # fields: skin tone, iris, texture variant, the lash BSDF's roughnesses, ...)
    look: dict = field(default_factory=dict)
    rig: str | None = None
    seed: int | None = None
    spp: int | None = None
    lashes: int | None = None
    version: int = CAPTURE_VERSION

    @property
    def file(self):
        return Path(self.root) / CAPTURE_FILE

    @property
    def truth_path(self):
        """truth.json of a synthetic capture, or None."""
        p = Path(self.root) / "truth.json"
        return p if p.is_file() else None

    def path(self, relative):
        return Path(self.root) / relative

    def view(self, name):
        for v in self.views:
            if v.name == name:
                return v
        raise LashgenError(f"{self.file}: no view named {name!r} (has {', '.join(v.name for v in self.views)})")

    def to_dict(self):
        return {"version": self.version, "units": "mm", "seed": self.seed, "rig": self.rig, "spp": self.spp,
                "lash_model": self.lash_model, "look": self.look,
                "exposure_scale": float(self.exposure_scale), "views": [v.to_row() for v in self.views],
                "strands": self.strands, "eye_mesh": self.eye_mesh, "eye_registered": self.eye_registered,
                "lights": self.lights, "light_target": self.light_target, "lashes": self.lashes}

    def write(self):
        write_json(self.file, self.to_dict())

    @classmethod
    def read(cls, root):
        root = Path(root)
        file = root / CAPTURE_FILE
        d = read_json(file, what="capture file")
        if not isinstance(d, dict):
            raise LashgenError(f"{file}: must be a JSON object")
        version = d.get("version", 1)
        if version != CAPTURE_VERSION:
            raise LashgenError(f"{file}: version: {version!r} is not supported (this lashgen reads "
                               f"{CAPTURE_VERSION})")
        rows = d.get("views")
        if not isinstance(rows, list) or not rows:
            raise LashgenError(f"{file}: views: must be a non-empty list")
        views = [View.from_row(r, where=f"{file}: views[{i}]", index=i) for i, r in enumerate(rows)]
        names = [v.name for v in views]
        if len(set(names)) != len(names):
            raise LashgenError(f"{file}: views: names must be unique")
        lash_model = d.get("lash_model", "hair")
        if lash_model not in LASH_MODELS:
            raise LashgenError(f"{file}: lash_model: {lash_model!r} is not one of {', '.join(LASH_MODELS)}")
        look = d.get("look", {})  # captures written before the field: the look's defaults
        if not isinstance(look, dict):
            raise LashgenError(f"{file}: look: must be an object")
        try:
            exposure = float(d.get("exposure_scale", 1.0))
        except (TypeError, ValueError):
            raise LashgenError(f"{file}: exposure_scale: must be a number") from None
        lights = d.get("lights", [])
        if not isinstance(lights, list):
            raise LashgenError(f"{file}: lights: must be a list")
        strands = d.get("strands", "strands.json")
        if strands is not None and not isinstance(strands, str):
            raise LashgenError(f"{file}: strands: must be a relative file path")
        return cls(root=root, views=views, strands=strands, eye_mesh=d.get("eye_mesh"),
                   eye_registered=d.get("eye_registered"), lights=lights, light_target=d.get("light_target"),
                   exposure_scale=exposure, lash_model=lash_model, look=look, rig=d.get("rig"), seed=d.get("seed"),
                   spp=d.get("spp"), lashes=d.get("lashes"), version=version)

    def select(self, names=None):
        """The views named (all when None), in the capture's order; an unknown name is an error."""
        if names is None:
            return list(self.views)
        missing = sorted(set(names) - {v.name for v in self.views})
        if missing:
            raise LashgenError(f"{self.file}: no view named {missing[0]!r}")
        return [v for v in self.views if v.name in set(names)]

    def load_views(self, names=None, *, repeats=True):
        """The views named (all when None) with their photos loaded as linear RGB."""
        return [self.load_view(v, repeats=repeats) for v in self.select(names)]

    def load_view(self, view, *, repeats=True):
        index = [v.name for v in self.views].index(view.name)
        where = f"{self.file}: views[{index}]"
        if view.linear_file and self.path(view.linear_file).exists():
            path = self.path(view.linear_file)
            img = _read_linear(path)
        elif view.image_file:
            path = self.path(view.image_file)
            if not path.exists():
                raise LashgenError(f"{where}: image: {path} not found")
            img = _read_srgb(path)
        else:
            raise LashgenError(f"{where}: no image (give image or image_linear)")
        img = _checked_size(img, view.camera, path)
        repeat = None
        if repeats and view.repeat_file:
            rpath = self.path(view.repeat_file)
            if not rpath.exists():
                raise LashgenError(f"{where}: image_repeat: {rpath} not found")
            repeat = _checked_size(_read_linear(rpath), view.camera, rpath)
        return replace(view, image=img, repeat=repeat, path=str(path))

    def truth_matte(self, view):
        """The label pass's alpha matte of a synthetic capture's view, (h, w) float in
        [0, 1], or None when the capture has none."""
        from lashgen.image import read_image

        if not view.truth_matte_file or not self.path(view.truth_matte_file).exists():
            return None
        a = read_image(self.path(view.truth_matte_file), what="truth matte")
        a = a[..., 0] if a.ndim == 3 else a
        return _checked_size(a.astype(np.float32) / np.iinfo(a.dtype).max, view.camera,
                             self.path(view.truth_matte_file))


def _read_linear(path):
    from lashgen.image import read_exr

    if Path(path).is_file() and Path(path).stat().st_size == 0:
        raise LashgenError(f"{path}: empty file (0 bytes), not an EXR photo")
    try:
        rgb = read_exr(path).get("RGB")
    except Exception as e:  # noqa: BLE001 - OpenEXR raises several kinds on damaged files
        raise LashgenError(f"{path}: cannot read EXR ({str(e).splitlines()[0] if str(e) else type(e).__name__})") \
            from None
    if rgb is None:
        raise LashgenError(f"{path}: EXR has no RGB channels")
    return np.asarray(rgb, dtype=np.float32)[..., :3]


def _read_srgb(path):
    """Linear RGB of a view's photo (PNG, JPEG, TIFF...; 8 or 16 bits; grey taken as RGB)."""
    from lashgen.image import read_image, srgb_decode

    a = read_image(path, what="photo")
    a = np.repeat(a[..., None], 3, axis=2) if a.ndim == 2 else a
    return srgb_decode(a.astype(np.float32) / np.iinfo(a.dtype).max)


def _checked_size(img, cam, path):
    if img.shape[:2] != (cam.height, cam.width):
        raise LashgenError(f"{path}: image is {img.shape[1]}x{img.shape[0]} but the view says "
                           f"{cam.width}x{cam.height}")
    return img


def strands_in_views(points, views, *, min_fraction=0.5):
    """Per view, which lashes it sees: at least ``min_fraction`` of their points inside
    the image, in front of the camera. points (n, k, 3) mm -> (n_views, n) bool."""
    seen = []
    for v in views:
        uv, z = v.camera.project(points)
        inside = (z > 0) & (uv[..., 0] >= 0) & (uv[..., 0] < v.camera.width) & (uv[..., 1] >= 0) \
            & (uv[..., 1] < v.camera.height)
        seen.append(inside.mean(axis=1) >= min_fraction)
    return np.array(seen)
