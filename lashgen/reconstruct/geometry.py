"""Camera rays, projections and map sampling shared by the reconstruction stages.

Pixel coordinates are :mod:`lashgen.camera`'s continuous ones (origin at the top-left
corner of the top-left pixel, pixel centres at +0.5). Maps are stored cropped to a view's
region of interest: :class:`ViewMaps` keeps the crop's offset."""

from dataclasses import dataclass

import cv2
import numpy as np


def camera_centre(camera):
    """(3,) mm."""
    return camera.origin


def pixel_rays(camera, uv):
    """Unit world directions of the rays through pixels. uv (..., 2) px -> (..., 3)."""
    uv = np.asarray(uv, dtype=np.float64)
    k = camera.intrinsics()
    rt = camera.world_to_camera()
    x = np.stack([(uv[..., 0] - k[0, 2]) / k[0, 0], (uv[..., 1] - k[1, 2]) / k[1, 1], np.ones(uv.shape[:-1])], -1)
    d = x @ rt[:, :3]  # R^T x
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def points_at_depth(camera, uv, depth):
    """World points on the rays through ``uv`` at view-axis depth ``depth`` (mm).
    uv (..., 2), depth broadcastable to (...) -> (..., 3)."""
    uv = np.asarray(uv, dtype=np.float64)
    k = camera.intrinsics()
    rt = camera.world_to_camera()
    x = np.stack([(uv[..., 0] - k[0, 2]) / k[0, 0], (uv[..., 1] - k[1, 2]) / k[1, 1], np.ones(uv.shape[:-1])], -1)
    c = x * np.asarray(depth, dtype=np.float64)[..., None]
    return (c - rt[:, 3]) @ rt[:, :3]


def plane_normals(camera, uv, direction):
    """Unit normals of the planes through the camera centre that contain the image line
    through ``uv`` with 2D direction ``direction``. uv, direction (..., 2) -> (..., 3)."""
    a = pixel_rays(camera, uv)
    b = pixel_rays(camera, np.asarray(uv) + 4.0 * np.asarray(direction))
    n = np.cross(a, b)
    return n / np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-12)


def projected_directions(camera, points, directions, *, step=0.05):  # camera: Camera or ViewMaps
    """Unit 2D image directions of 3D directions at points. (..., 3) -> (..., 2)."""
    uv0, _ = camera.project(points)
    uv1, _ = camera.project(np.asarray(points) + step * np.asarray(directions))
    d = uv1 - uv0
    return d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-12)


@dataclass
class ViewMaps:
    """One view's maps on its region of interest: probability (h, w) float32 in [0, 1],
    orientation theta (h, w) float32 rad in [0, pi) (image direction (cos, sin), v down),
    orientation confidence (h, w) float32 in [0, 1]; (x0, y0) the crop's offset in the
    full image."""

    name: str
    camera: object
    prob: np.ndarray
    x0: int = 0
    y0: int = 0
    theta: np.ndarray | None = None
    conf: np.ndarray | None = None
    source: str = ""

    def project(self, points):
        """Pixel coordinates (..., 2) and view-axis depth (...) of world points (..., 3),
        as Camera.project, with the projection matrix computed once."""
        P = getattr(self, "_P", None)
        if P is None:
            P = self._P = self.camera.intrinsics() @ self.camera.world_to_camera()
        uvw = np.asarray(points, dtype=np.float64) @ P[:, :3].T + P[:, 3]
        z = uvw[..., 2]
        return uvw[..., :2] / np.where(np.abs(z) > 1e-12, z, 1e-12)[..., None], z

    def sample(self, which, uv, *, nearest=False):
        """Bilinear samples of map ``which`` ('prob', 'theta' ... or an array of the
        crop's shape) at full-image pixel coordinates uv (..., 2); 0 outside."""
        m = getattr(self, which) if isinstance(which, str) else which
        return sample_map(m, np.asarray(uv) - (self.x0, self.y0), nearest=nearest)


def sample_map(m, uv, *, nearest=False):
    """Bilinear (or nearest) samples of a (h, w) float32 map at continuous pixel
    coordinates uv (..., 2); 0 outside the map."""
    uv = np.asarray(uv, dtype=np.float32)
    shape = uv.shape[:-1]
    flat = uv.reshape(-1, 2) - np.float32(0.5)
    n = len(flat)
    if n == 0:
        return np.zeros(shape, np.float32)
    # cv2.remap takes maps of at most 32767 columns: lay the points out as rows
    cols = min(n, 16384)
    pad = (-n) % cols
    if pad:
        flat = np.concatenate([flat, np.full((pad, 2), -10, np.float32)])
    out = cv2.remap(np.ascontiguousarray(m, dtype=np.float32), flat.reshape(-1, cols, 2), None,
                    cv2.INTER_NEAREST if nearest else cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                    borderValue=0)
    return out.ravel()[:n].reshape(shape)


def sample_prob_views(views, points, *, share=1.0):
    """Robust mean over views of the probability maps at world points (..., 3): per point
    the mean of the best ``share`` of the views (at least one); a point behind a camera
    counts 0 there. Returns (...) float32 and the per-view values (n_views, ...)."""
    pts = np.asarray(points, dtype=np.float64)
    vals = np.zeros((len(views),) + pts.shape[:-1], np.float32)
    for i, v in enumerate(views):
        uv, z = v.project(pts)
        vals[i] = np.where(z > 0, v.sample("prob", uv), 0.0)
    return robust_mean(vals, share), vals


def robust_mean(vals, share):
    """Mean of the largest ``share`` of vals along axis 0 (at least one)."""
    n = vals.shape[0]
    m = max(1, int(round(share * n)))
    if m >= n:
        return vals.mean(axis=0)
    part = -np.partition(-vals, m - 1, axis=0)[:m]
    return part.mean(axis=0)
