"""Loading eye regions: the built-in default, a morphology file, or a user's registered
eye-region mesh (OBJ / PLY / anything trimesh reads) with a small annotation file.

Annotation (JSON, next to the mesh as ``<mesh stem>.lashgen.json`` or passed directly):

    {"version": 1,
     "mesh": "scan.obj",              # relative to the annotation file (optional when
                                      # the annotation sits next to the mesh)
     "units_to_mm": 1.0,              # scale from mesh units to mm (default 1)
     "eyeball_center": [x, y, z],     # in mesh units
     "eyeball_radius": 12.0,          # mm (optional, default 12): adds an eyeball
     "gaze": [0, 0, 1],               # optional, eyeball's optical axis
     "upper": {"vertices": [i, ...], "uv": [[u, v], ...]},
     "lower": {"vertices": [i, ...], "uv": [[u, v], ...]}}

Per lid, ``vertices`` lists the mesh vertices of the implantation area and ``uv`` their
(u, v): u in [0, 1] from the inner to the outer corner, v in mm from the eyeball surface.
The area's faces are the mesh faces whose three vertices are all listed.
"""

from pathlib import Path

import numpy as np

from lashgen.errors import LashgenError
from lashgen.validate import MAX_COORDINATE_MM, number, numbers
from lashgen.eye.implantation import ImplantationArea
from lashgen.eye.morphology import Morphology
from lashgen.eye.region import EyeRegion, Mesh, globe_meshes, build_eye_region, default_eye, LIDS
from lashgen.fileio import read_json

MESH_SUFFIXES = (".obj", ".ply", ".stl", ".off", ".glb", ".gltf")


def load_eye(spec=None, *, detail=2):
    """Eye region from a CLI ``--eye`` value.

    spec : None (built-in default), a Morphology, a morphology JSON file, an annotation
        JSON file (with a "mesh" field), or a mesh file with ``<stem>.lashgen.json``
        beside it.
    """
    if spec is None:
        return default_eye(detail)
    if isinstance(spec, Morphology):
        return build_eye_region(spec, detail=detail)
    if isinstance(spec, EyeRegion):
        return spec
    path = Path(spec)
    if path.suffix.lower() in MESH_SUFFIXES:
        ann = path.with_name(path.stem + ".lashgen.json")
        if not ann.exists():
            raise LashgenError(f"{path}: registered mesh needs an annotation file {ann.name} beside it "
                               f"(see the README, 'Registered eye meshes')")
        return load_registered_eye(ann, mesh_path=path)
    data = read_json(path, what="eye file")
    if isinstance(data, dict) and "mesh" in data:
        return load_registered_eye(path)
    return build_eye_region(Morphology.from_dict(data, source=path), detail=detail)


def _field(data, name, source, kind):
    if name not in data:
        raise LashgenError(f"{source}: {name}: missing ({kind})")
    return data[name]


def load_registered_eye(annotation_path, *, mesh_path=None):
    """EyeRegion from a registered mesh and its annotation (see module docstring)."""
    import trimesh

    src = Path(annotation_path)
    ann = read_json(src, what="eye annotation")
    if not isinstance(ann, dict):
        raise LashgenError(f"{src}: an eye annotation holds a JSON object")
    if ann.get("version", 1) != 1:
        raise LashgenError(f"{src}: version: {ann.get('version')!r} is not supported (expected 1)")
    if mesh_path is None:
        mesh_path = src.parent / _field(ann, "mesh", src, "path of the eye-region mesh")
    mesh_path = Path(mesh_path)
    if not mesh_path.exists():
        raise LashgenError(f"{src}: mesh: file {mesh_path} not found")
    try:
        tm = trimesh.load(mesh_path, force="mesh", process=False)
    except Exception as e:  # trimesh raises many types on bad files
        raise LashgenError(f"{mesh_path}: cannot read mesh ({type(e).__name__}: {e})") from None
    verts = np.asarray(tm.vertices, dtype=np.float64)
    faces = np.asarray(tm.faces, dtype=np.int64)
    if len(verts) == 0 or len(faces) == 0:
        raise LashgenError(f"{mesh_path}: mesh has no triangles")
    scale = number(ann.get("units_to_mm", 1.0), f"{src}: units_to_mm", lo=1e-6, hi=1e6)
    verts = verts * scale
    if not np.isfinite(verts).all() or np.abs(verts).max() > MAX_COORDINATE_MM:
        raise LashgenError(f"{mesh_path}: vertex coordinates are non-finite or beyond +-{MAX_COORDINATE_MM:g} mm "
                           f"(check units_to_mm in {src.name})")
    center = numbers(_field(ann, "eyeball_center", src, "[x, y, z] in mesh units"), f"{src}: eyeball_center",
                     shape=(3,), expected="three numbers [x, y, z]") * scale
    radius = number(ann.get("eyeball_radius", 12.0), f"{src}: eyeball_radius", lo=5.0, hi=20.0, unit="mm")
    areas = {}
    for lid in LIDS:
        entry = _field(ann, lid, src, "implantation area: {vertices, uv}")
        if not isinstance(entry, dict):
            raise LashgenError(f"{src}: {lid}: must be an object with 'vertices' and 'uv'")
        idx = numbers(_field(entry, "vertices", f"{src}: {lid}", "vertex indices"), f"{src}: {lid}.vertices",
                      shape=(None,), expected="a list of >= 3 vertex indices")
        uv = numbers(_field(entry, "uv", f"{src}: {lid}", "[[u, v], ...]"), f"{src}: {lid}.uv",
                     shape=(None, 2), expected="one [u, v] per listed vertex")
        if len(idx) < 3 or not (idx == np.round(idx)).all():
            raise LashgenError(f"{src}: {lid}.vertices: must be a list of >= 3 vertex indices")
        idx = idx.astype(np.int64)
        if idx.min() < 0 or idx.max() >= len(verts):
            raise LashgenError(f"{src}: {lid}.vertices: indices must be in [0, {len(verts) - 1}]")
        if uv.shape != (len(idx), 2):
            raise LashgenError(f"{src}: {lid}.uv: must hold one [u, v] per listed vertex "
                               f"({len(idx)}), got shape {uv.shape}")
        remap = np.full(len(verts), -1)
        remap[idx] = np.arange(len(idx))
        sub = remap[faces]
        keep = (sub >= 0).all(axis=1)
        if not keep.any():
            raise LashgenError(f"{src}: {lid}.vertices: no mesh face has all three vertices listed")
        try:
            areas[lid] = ImplantationArea(verts[idx], sub[keep], uv, center, name=f"{src}: {lid}")
        except LashgenError as e:
            raise LashgenError(str(e)) from None
    meshes = {"skin": Mesh("skin", verts, faces, None, "skin")}
    if ann.get("eyeball_radius") is not None:
        gaze = numbers(ann.get("gaze", [0, 0, 1]), f"{src}: gaze", shape=(3,), expected="[x, y, z]")
        if np.linalg.norm(gaze) == 0:
            raise LashgenError(f"{src}: gaze: must be a non-zero [x, y, z]")
        m = Morphology(eyeball_radius=radius) if 10.5 <= radius <= 13.5 else Morphology()
        rot = _rotation_z_to(gaze / np.linalg.norm(gaze))
        mat = np.eye(4)
        mat[:3, :3] = rot * (radius / m.eyeball_radius)
        mat[:3, 3] = center
        for name, mesh in globe_meshes(m, 2).items():
            meshes[name] = mesh.transformed(mat)
    return EyeRegion(meshes=meshes, implantation=areas, eyeball_center=center, eyeball_radius=radius,
                     morphology=None, source=str(mesh_path))


def _rotation_z_to(d):
    """Rotation matrix taking +z to unit vector d."""
    z = np.array([0.0, 0.0, 1.0])
    v = np.cross(z, d)
    c = float(z @ d)
    if np.linalg.norm(v) < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + vx + vx @ vx / (1 + c)


def obj_text(meshes):
    """Wavefront OBJ of several meshes (one object each, vertex order kept), mm."""
    out, base, vt_base = ["# lashgen eye region, units mm"], 1, 1
    for name, mesh in meshes.items():
        out.append(f"o {name}")
        out.extend(f"v {x:.7g} {y:.7g} {z:.7g}" for x, y, z in mesh.vertices)
        if mesh.uv is not None:
            out.extend(f"vt {u:.6g} {v:.6g}" for u, v in mesh.uv)
            f, ft = mesh.faces + base, mesh.faces + vt_base
            out.extend(f"f {a}/{ta} {b}/{tb} {c}/{tc}" for (a, b, c), (ta, tb, tc) in zip(f, ft))
            vt_base += len(mesh.uv)
        else:
            out.extend(f"f {a} {b} {c}" for a, b, c in mesh.faces + base)
        base += len(mesh.vertices)
    return "\n".join(out) + "\n"


def write_eye_mesh(region, path):
    """Write every mesh of an eye region into one OBJ file (one object per mesh)."""
    from lashgen.fileio import atomic_write_text

    atomic_write_text(path, obj_text(region.meshes))


def export_registered(region, path):
    """Write the region's skin as a registered mesh (OBJ) plus its annotation
    ``<stem>.lashgen.json``, so that ``load_eye(path)`` reads it back."""
    from lashgen.fileio import atomic_write_text, write_json

    path = Path(path)
    if not region.implantation_vertices:
        raise LashgenError("this eye region has no implantation vertices in its skin mesh to export")
    atomic_write_text(path, obj_text({"skin": region.meshes["skin"]}))
    ann = {"version": 1, "mesh": path.name, "units_to_mm": 1.0,
           "eyeball_center": [float(x) for x in region.eyeball_center],
           "eyeball_radius": float(region.eyeball_radius)}
    for lid in LIDS:
        ids = np.asarray(region.implantation_vertices[lid])
        ann[lid] = {"vertices": [int(i) for i in ids],
                    "uv": [[float(f"{a:.7g}"), float(f"{b:.7g}")] for a, b in region.implantation[lid].uv]}
    ann_path = path.with_name(path.stem + ".lashgen.json")
    write_json(ann_path, ann, indent=None)
    return ann_path
