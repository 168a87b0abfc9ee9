"""Pinhole / thin-lens camera model matching Mitsuba's ``perspective`` and ``thinlens``
sensors, in numpy (projection, intrinsics, extrinsics).

Conventions
- Mitsuba: ``to_world`` maps camera space (x left, y up, z forward) to the world; the
  horizontal field of view ``fov`` (deg) spans the image width.
- Exported (OpenCV) convention: camera x right, y down, z forward; ``K`` is
  [[f, 0, cx], [0, f, cy], [0, 0, 1]] in pixels with continuous pixel coordinates whose
  origin is the top-left corner of the top-left pixel (pixel centres at +0.5);
  ``world_to_camera`` = [R | t] with x_cam = R x_world + t.
"""

from dataclasses import dataclass

import numpy as np

from lashgen.errors import LashgenError


def look_at(origin, target, up):
    """Camera-to-world 4x4 as Mitsuba's look_at builds it (columns left, up, forward)."""
    origin, target, up = (np.asarray(a, dtype=np.float64) for a in (origin, target, up))
    d = target - origin
    if np.linalg.norm(d) == 0:
        raise LashgenError("camera: origin and target coincide")
    d /= np.linalg.norm(d)
    left = np.cross(up, d)
    if np.linalg.norm(left) < 1e-9:
        raise LashgenError("camera: 'up' is parallel to the viewing direction")
    left /= np.linalg.norm(left)
    new_up = np.cross(d, left)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = left, new_up, d, origin
    return m


@dataclass
class Camera:
    """A thin-lens camera. Units: mm, degrees, pixels.

    to_world (4, 4) camera-to-world (Mitsuba convention); fov horizontal, deg;
    aperture_radius mm (0: pinhole); focus_distance mm along the view axis.
    """

    width: int
    height: int
    fov: float
    to_world: np.ndarray
    aperture_radius: float = 0.0
    focus_distance: float = 100.0
    name: str = "camera"

    def __post_init__(self):
        self.to_world = np.asarray(self.to_world, dtype=np.float64)
        if not (0.1 < self.fov < 170):
            raise LashgenError(f"camera {self.name}: fov {self.fov} is outside (0.1, 170) deg")
        if self.width < 1 or self.height < 1:
            raise LashgenError(f"camera {self.name}: resolution {self.width}x{self.height} must be positive")

    @property
    def origin(self):
        return self.to_world[:3, 3].copy()

    @property
    def forward(self):
        return self.to_world[:3, 2].copy()

    @property
    def focal_px(self):
        return self.width / (2.0 * np.tan(np.radians(self.fov) / 2.0))

    def intrinsics(self):
        """OpenCV K (3, 3)."""
        f = self.focal_px
        return np.array([[f, 0.0, self.width / 2.0], [0.0, f, self.height / 2.0], [0.0, 0.0, 1.0]])

    def world_to_camera(self):
        """OpenCV extrinsics (3, 4): x_cam (right, down, forward) = R x + t."""
        inv = np.linalg.inv(self.to_world)
        flip = np.diag([-1.0, -1.0, 1.0])  # Mitsuba (left, up, fwd) -> OpenCV (right, down, fwd)
        r = flip @ inv[:3, :3]
        t = flip @ inv[:3, 3]
        return np.concatenate([r, t[:, None]], axis=1)

    def project(self, points):
        """Pixel coordinates and depth (distance along the view axis) of world points.

        points : (..., 3) mm -> pixels (..., 2), depth (..., ) mm
        """
        p = np.asarray(points, dtype=np.float64)
        rt = self.world_to_camera()
        c = p @ rt[:, :3].T + rt[:, 3]
        z = c[..., 2]
        safe = np.where(np.abs(z) > 1e-12, z, 1e-12)
        f = self.focal_px
        uv = np.stack([f * c[..., 0] / safe + self.width / 2.0, f * c[..., 1] / safe + self.height / 2.0], axis=-1)
        return uv, z

    def blur_radius_px(self, depth):
        """Radius in pixels of the defocus blur disc of points at ``depth`` (mm)."""
        depth = np.asarray(depth, dtype=np.float64)
        # object-space blur diameter at the focus plane = 2 a |z - d| / z, scaled to pixels
        coc = self.aperture_radius * np.abs(depth - self.focus_distance) / np.maximum(depth, 1e-9)
        return coc * self.focal_px / self.focus_distance

    def mm_per_px(self, depth):
        return np.asarray(depth, dtype=np.float64) / self.focal_px

    def to_dict(self):
        return {"name": self.name, "width": int(self.width), "height": int(self.height), "fov": float(self.fov),
                "aperture_radius": float(self.aperture_radius), "focus_distance": float(self.focus_distance),
                "to_world": self.to_world.tolist(), "K": self.intrinsics().tolist(),
                "world_to_camera": self.world_to_camera().tolist()}

    @classmethod
    def from_dict(cls, d, *, source="camera"):
        try:
            return cls(width=int(d["width"]), height=int(d["height"]), fov=float(d["fov"]),
                       to_world=np.asarray(d["to_world"], dtype=np.float64),
                       aperture_radius=float(d.get("aperture_radius", 0.0)),
                       focus_distance=float(d.get("focus_distance", 100.0)), name=str(d.get("name", "camera")))
        except KeyError as e:
            raise LashgenError(f"{source}: missing field {e.args[0]!r} (need width, height, fov, to_world)") from None
        except (TypeError, ValueError) as e:
            raise LashgenError(f"{source}: malformed camera ({e})") from None

    def view(self):
        """The keywords ``frustum_distances`` and ``in_frustum`` take: origin, target (one mm
        ahead), up (mm), fov (deg), aspect (width / height)."""
        return {"origin": self.origin, "target": self.origin + self.forward, "up": self.to_world[:3, 1].copy(),
                "fov": float(self.fov), "aspect": self.width / self.height}

    def resized(self, width, height):
        """The same camera at another resolution (same fov)."""
        return Camera(int(width), int(height), self.fov, self.to_world.copy(), self.aperture_radius,
                      self.focus_distance, self.name)


def frustum_distances(points, *, origin, target, up, fov, aspect):
    """Signed distances (mm) of points from the five planes bounding a pinhole camera's view:
    the plane through the centre of projection facing forward, and the four side planes
    through the image's edges. Positive outside a plane, <= 0 on its inner side; a point
    is in view iff all five are <= 0.

    Parameters
    ----------
    points : (..., 3) float, mm
    origin, target, up : (3,) float, mm: the camera as ``look_at`` takes it
    fov : float, deg, horizontal (Mitsuba's ``fov_axis`` x), in (0, 180)
    aspect : float, image width / height, > 0

    Returns
    -------
    (..., 5) float, mm: forward, left, right, bottom, top
    """
    p = np.asarray(points, dtype=np.float64)
    if p.shape[-1:] != (3,):
        raise ValueError(f"frustum_distances: points must have shape (..., 3), got {p.shape}")
    if not 0 < fov < 180:
        raise ValueError(f"frustum_distances: fov {fov} is outside (0, 180) deg")
    if not aspect > 0:
        raise ValueError(f"frustum_distances: aspect {aspect} must be > 0")
    m = look_at(origin, target, up)
    c = (p - m[:3, 3]) @ m[:3, :3]  # camera space: left, up, forward
    tx = np.tan(np.radians(fov) / 2.0)
    ty = tx / aspect
    # a side plane |x| = z tan(half-angle) has unit normal (+-1, 0, -tan) / sqrt(1 + tan^2)
    sx, sy = np.hypot(1.0, tx), np.hypot(1.0, ty)
    x, y, z = c[..., 0], c[..., 1], c[..., 2]
    return np.stack([-z, (x - z * tx) / sx, (-x - z * tx) / sx, (-y - z * ty) / sy, (y - z * ty) / sy], axis=-1)


def in_frustum(points, margin=0.0, *, origin, target, up, fov, aspect):
    """Whether a ball of radius ``margin`` around each point reaches into a pinhole
    camera's view. Conservative: True for every ball that does, and for some that miss it
    near the frustum's edges, where two side planes meet (at about 90 deg: their centres
    lie up to sqrt(2) margins off the view) and near its apex.

    A thin lens of radius a sees, at depths nearer than twice its focus distance, only
    points within a of its pinhole frustum: add a to the margin.

    points : (..., 3) float, mm; margin : float or (...,) float, mm, >= 0
    camera as in ``frustum_distances``. Returns (...,) bool.
    """
    margin = np.asarray(margin, dtype=np.float64)
    if (margin < 0).any():
        raise ValueError(f"in_frustum: margin must be >= 0, got min {margin.min()}")
    d = frustum_distances(points, origin=origin, target=target, up=up, fov=fov, aspect=aspect)
    return (d <= margin[..., None]).all(axis=-1)
