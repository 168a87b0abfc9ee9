"""Light sources beyond the rigs' rectangles and gradient rooms (Mitsuba dicts):

- ``ring``: a ring light around the camera lens (an annulus mesh with an area emitter), whose
  reflection in the cornea is the ring-shaped catchlight of ring-lit portraits;
- ``procedural_environment``: an interior drawn by textures.environment_map (windows, lamps,
  walls) as an envmap, generated from its seed: nothing is read from disk or downloaded.

Light dicts (as rig files and synth specs hold them):
    {"type": "ring", "position", "target", "radius", "width" (mm), "radiance", "colour_temperature"}
    {"type": "procedural_environment", "seed", "strength", "colour_temperature", "windows", "lamps"}
"""

import functools

import numpy as np

from lashgen.render import textures
from lashgen.seeds import stream

RING_SEGMENTS = 96  # the annulus' facets: a 450 mm ring is smooth to 0.05 % of its radius
ENV_SIZE = (256, 512)  # latitude-longitude texels: 0.7 deg each, windows 20-70 texels wide


def ring_mesh(centre, target, radius, width, segments=RING_SEGMENTS):
    """Annulus (inner radius - width / 2 .. radius + width / 2) about ``centre`` facing
    ``target``: vertices (2 s, 3), faces (2 s, 3), front faces towards the target."""
    c, t = np.asarray(centre, float), np.asarray(target, float)
    n = (t - c) / np.linalg.norm(t - c)
    a = np.cross(n, [0.0, 1.0, 0.0] if abs(n[1]) < 0.9 else [1.0, 0.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(n, a)
    ang = np.arange(segments) * 2 * np.pi / segments
    ring = np.cos(ang)[:, None] * a + np.sin(ang)[:, None] * b
    r0, r1 = radius - width / 2, radius + width / 2
    verts = np.concatenate([c + r0 * ring, c + r1 * ring])
    i = np.arange(segments)
    j = (i + 1) % segments
    faces = np.concatenate([np.stack([i, j, j + segments], 1), np.stack([i, j + segments, i + segments], 1)])
    p = verts[faces]
    if np.einsum("ij,j->", np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), n) < 0:
        faces = faces[:, ::-1].copy()
    return verts, faces


def ring_light(mi, light, rgb, *, emitter_extra=None):
    """A ring emitter (mi.Mesh with an area emitter of radiance ``rgb``; ``emitter_extra``:
    more emitter properties, e.g. its sampling_weight)."""
    verts, faces = ring_mesh(light["position"], light["target"], float(light["radius"]), float(light["width"]))
    props = mi.Properties()
    props["emitter"] = mi.load_dict({"type": "area", **(emitter_extra or {}),
                                     "radiance": {"type": "rgb", "value": [float(x) for x in rgb]}})
    props["bsdf"] = mi.load_dict({"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.0] * 3}})
    m = mi.Mesh("ring_light", len(verts), len(faces), props=props)
    params = mi.traverse(m)
    params["vertex_positions"] = np.ravel(verts.astype(np.float32))
    params["faces"] = np.ravel(faces.astype(np.uint32))
    params.update()
    return m


@functools.lru_cache(maxsize=4)
def _environment_map(seed, windows, lamps):
    env = textures.environment_map(stream(seed, "render.environment"), size=ENV_SIZE, windows=windows, lamps=lamps)
    env.setflags(write=False)  # shared by every caller of this process
    return env


def environment_pixels(light):
    """The procedural environment's HDR (ENV_SIZE, 3), white light, of a light dict (made once
    per process and environment: power light sampling reads its mean, the envmap its pixels)."""
    return _environment_map(int(light["seed"]), int(light.get("windows", 2)), int(light.get("lamps", 3)))


def environment_mean(light):
    """Mean radiance of a procedural environment's white-light HDR (before its strength)."""
    return float(environment_pixels(light).mean())


def procedural_environment(mi, light, rgb):
    """Envmap dict of a procedural environment, tinted by ``rgb`` times its strength."""
    env = environment_pixels(light) * (np.asarray(rgb, np.float32) * float(light.get("strength", 1.0)))
    return {"type": "envmap", "bitmap": mi.Bitmap(np.ascontiguousarray(env, dtype=np.float32))}
