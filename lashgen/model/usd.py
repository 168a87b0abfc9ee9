"""Strands (and an eye region's meshes) as a USD stage, for DCC tools (Blender, Houdini,
Unreal). Needs ``usd-core`` (the ``usd`` extra); plain numpy otherwise.

Layout of a stage lashgen writes (units mm: ``metersPerUnit`` 0.001, ``upAxis`` Y, the
eye frame's +y up, +z out of the face):

    /Lashgen                     Xform, the default prim
      /Lashgen/Lashes/upper      BasisCurves, type linear, one curve per lash, root first
      /Lashgen/Lashes/lower      BasisCurves
      /Lashgen/Eye/<mesh>        Mesh per eye-region piece (skin, sclera, cornea, ...)

Each BasisCurves prim has per-vertex ``widths`` (lash diameter, mm), ``primvars:eyelid``
(int, uniform: 0 upper, 1 lower), ``primvars:displayColor`` (linear RGB: the lash albedo
per vertex, or a dark brown when the strands carry no colour) and, when the strands carry
melanin, ``primvars:eumelanin`` and ``primvars:pheomelanin`` per vertex. Linear curves
pass exactly through the strands' points, so nothing is lost to a spline fit.
"""

from pathlib import Path

import numpy as np

from lashgen.errors import LashgenError
from lashgen.validate import points_mm

EYELIDS = ("upper", "lower")
USD_SUFFIXES = (".usd", ".usda", ".usdc")
METERS_PER_UNIT = 0.001  # stage units are mm
DEFAULT_LASH_COLOUR = (0.05, 0.035, 0.025)  # linear RGB, dark brown
# display colours (linear RGB) of the eye region's materials
MATERIAL_COLOURS = {
    "skin": (0.45, 0.28, 0.20), "sclera": (0.80, 0.76, 0.72), "conjunctiva": (0.60, 0.32, 0.30),
    "iris": (0.20, 0.10, 0.05), "pupil": (0.01, 0.01, 0.01), "cornea": (0.90, 0.90, 0.90),
    "tear": (0.55, 0.30, 0.27),
}


def _pxr(path):
    try:
        from pxr import Gf, Sdf, Usd, UsdGeom, Vt  # noqa: F401
    except ImportError:
        raise LashgenError(f"{path}: USD needs usd-core (pip install usd-core, or lashgen[usd])") from None
    import pxr

    return pxr


def _safe_name(name):
    out = "".join(c if c.isalnum() or c == "_" else "_" for c in str(name))
    return out if out and not out[0].isdigit() else f"_{out}"


def write_usd(strands, path, *, meshes=None, metadata=None):
    """Write strands (and optionally eye-region meshes) as a USD stage, atomically.

    Parameters
    ----------
    strands : Strands, points in mm
    path : .usd / .usdc (binary crate) or .usda (text)
    meshes : dict name -> Mesh-like (vertices (n, 3) mm, faces (m, 3) int, material str,
        optional uv (n, 2)), or None
    metadata : dict of JSON-like values stored in the layer's customLayerData["lashgen"]
    """
    path = Path(path)
    if path.suffix.lower() not in USD_SUFFIXES:
        raise LashgenError(f"{path}: a USD file ends in {', '.join(USD_SUFFIXES)}")
    pxr = _pxr(path)
    Gf, Sdf, Usd, UsdGeom, Vt = pxr.Gf, pxr.Sdf, pxr.Usd, pxr.UsdGeom, pxr.Vt
    tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
    stage = Usd.Stage.CreateNew(str(tmp))
    UsdGeom.SetStageMetersPerUnit(stage, METERS_PER_UNIT)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    root = UsdGeom.Xform.Define(stage, "/Lashgen")
    stage.SetDefaultPrim(root.GetPrim())
    layer_data = {"units": "mm", "writer": "lashgen"}
    if metadata:
        layer_data.update(metadata)
    stage.GetRootLayer().customLayerData = {"lashgen": layer_data}
    UsdGeom.Scope.Define(stage, "/Lashgen/Lashes")
    for code, lid in enumerate(EYELIDS):
        lashes = strands.by_lid(lid)
        if not lashes:
            continue
        curves = UsdGeom.BasisCurves.Define(stage, f"/Lashgen/Lashes/{lid}")
        counts = np.array([len(s.points) for s in lashes], dtype=np.int32)
        pts = np.concatenate([np.asarray(s.points, dtype=np.float64) for s in lashes])
        curves.CreateTypeAttr(UsdGeom.Tokens.linear)
        curves.CreateWrapAttr(UsdGeom.Tokens.nonperiodic)
        curves.CreateCurveVertexCountsAttr(Vt.IntArray.FromNumpy(counts))
        curves.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(pts.astype(np.float32)))
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        curves.CreateExtentAttr(Vt.Vec3fArray([Gf.Vec3f(*map(float, lo)), Gf.Vec3f(*map(float, hi))]))
        if all(s.radius is not None for s in lashes):
            widths = 2.0 * np.concatenate([np.asarray(s.radius, dtype=np.float64) for s in lashes])
            curves.CreateWidthsAttr(Vt.FloatArray.FromNumpy(widths.astype(np.float32)))
            curves.SetWidthsInterpolation(UsdGeom.Tokens.vertex)
        api = UsdGeom.PrimvarsAPI(curves)
        eyelid = api.CreatePrimvar("eyelid", Sdf.ValueTypeNames.IntArray, UsdGeom.Tokens.uniform)
        eyelid.Set(Vt.IntArray.FromNumpy(np.full(len(lashes), code, dtype=np.int32)))
        if all(s.albedo is not None for s in lashes):
            colour = np.concatenate([np.asarray(s.albedo, dtype=np.float64) for s in lashes])
            display = curves.CreateDisplayColorPrimvar(UsdGeom.Tokens.vertex)
            display.Set(Vt.Vec3fArray.FromNumpy(colour.astype(np.float32)))
        else:
            display = curves.CreateDisplayColorPrimvar(UsdGeom.Tokens.constant)
            display.Set(Vt.Vec3fArray([Gf.Vec3f(*DEFAULT_LASH_COLOUR)]))
        if all(s.melanin is not None for s in lashes):
            mel = np.concatenate([np.asarray(s.melanin, dtype=np.float64) for s in lashes])
            for k, name in enumerate(("eumelanin", "pheomelanin")):
                pv = api.CreatePrimvar(name, Sdf.ValueTypeNames.FloatArray, UsdGeom.Tokens.vertex)
                pv.Set(Vt.FloatArray.FromNumpy(mel[:, k].astype(np.float32)))
    if meshes:
        UsdGeom.Xform.Define(stage, "/Lashgen/Eye")
        for name, mesh in meshes.items():
            _define_mesh(pxr, stage, f"/Lashgen/Eye/{_safe_name(name)}", mesh)
    stage.GetRootLayer().Save()
    del stage
    tmp.replace(path)
    return path


def _define_mesh(pxr, stage, prim_path, mesh):
    Gf, Sdf, UsdGeom, Vt = pxr.Gf, pxr.Sdf, pxr.UsdGeom, pxr.Vt
    verts = np.asarray(mesh.vertices, dtype=np.float32)
    faces = np.asarray(mesh.faces, dtype=np.int32)
    m = UsdGeom.Mesh.Define(stage, prim_path)
    m.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(verts))
    m.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(faces), 3, dtype=np.int32)))
    m.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(faces.ravel()))
    m.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    m.CreateOrientationAttr(UsdGeom.Tokens.rightHanded)
    lo, hi = verts.min(axis=0), verts.max(axis=0)
    m.CreateExtentAttr(Vt.Vec3fArray([Gf.Vec3f(*map(float, lo)), Gf.Vec3f(*map(float, hi))]))
    material = getattr(mesh, "material", "skin")
    colour = MATERIAL_COLOURS.get(material, MATERIAL_COLOURS["skin"])
    m.CreateDisplayColorPrimvar(UsdGeom.Tokens.constant).Set(Vt.Vec3fArray([Gf.Vec3f(*colour)]))
    if material == "cornea":
        m.CreateDisplayOpacityPrimvar(UsdGeom.Tokens.constant).Set(Vt.FloatArray([0.15]))
    uv = getattr(mesh, "uv", None)
    if uv is not None:
        st = UsdGeom.PrimvarsAPI(m).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.vertex)
        st.Set(Vt.Vec2fArray.FromNumpy(np.asarray(uv, dtype=np.float32)))
    m.GetPrim().CreateAttribute("lashgen:material", Sdf.ValueTypeNames.Token).Set(material)
    return m


def read_usd(path):
    """Strands from the BasisCurves (and Curves) prims of a USD stage, in mm.

    The eyelid of each curve is its ``primvars:eyelid`` value where present, else
    'lower' when the prim's name contains 'lower', else 'upper'. Radius = widths / 2 (per
    vertex widths only); albedo from a per-vertex displayColor; melanin from per-vertex
    ``primvars:eumelanin`` / ``primvars:pheomelanin``.
    """
    from lashgen.model.strands import Strand, Strands

    path = Path(path)
    pxr = _pxr(path)
    Usd, UsdGeom = pxr.Usd, pxr.UsdGeom
    try:
        stage = Usd.Stage.Open(str(path))
    except Exception as e:  # pxr raises its own Tf.ErrorException on files it cannot parse
        first = " ".join(str(e).split())
        reason = first.rsplit(" : ", 1)[-1].strip("' ")[:160]
        raise LashgenError(f"{path}: not a USD file usd-core can read ({reason})") from None
    if stage is None:
        raise LashgenError(f"{path}: cannot open USD stage")
    scale = UsdGeom.GetStageMetersPerUnit(stage) * 1000.0  # to mm
    out = []
    for prim in stage.Traverse():
        if not prim.IsA(UsdGeom.Curves):
            continue
        curves = UsdGeom.Curves(prim)
        raw = curves.GetPointsAttr().Get()
        if raw is None:
            continue
        pts = points_mm(np.asarray(raw, dtype=np.float64).reshape(-1, 3) * scale, f"{path}: {prim.GetPath()}.points")
        counts = np.asarray(curves.GetCurveVertexCountsAttr().Get() or [], dtype=int)
        if (counts < 1).any() or counts.sum() != len(pts):
            raise LashgenError(f"{path}: {prim.GetPath()}: curveVertexCounts add up to {counts.sum()}, "
                               f"not the {len(pts)} points")
        widths = curves.GetWidthsAttr().Get()
        widths = None if widths is None else np.asarray(widths, dtype=np.float64) * scale
        if widths is not None and not (np.isfinite(widths).all() and (widths > 0).all()):
            widths = None  # unusable widths: geometry only
        api = UsdGeom.PrimvarsAPI(prim)
        fallback = 1 if "lower" in prim.GetName().lower() else 0
        lid_codes = np.full(len(counts), fallback)
        pv = api.GetPrimvar("eyelid")
        if pv and pv.Get() is not None and len(pv.Get()) == len(counts):
            lid_codes = np.clip(np.asarray(pv.Get(), dtype=int), 0, 1)
        colour = _vertex_primvar(api.GetPrimvar("displayColor"), len(pts))
        eu = _vertex_primvar(api.GetPrimvar("eumelanin"), len(pts))
        pheo = _vertex_primvar(api.GetPrimvar("pheomelanin"), len(pts))
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
        for i, (s, c) in enumerate(zip(starts, counts)):
            sl = slice(s, s + c)
            r = widths[sl] / 2.0 if widths is not None and len(widths) == len(pts) else None
            mel = np.stack([eu[sl], pheo[sl]], axis=1) if eu is not None and pheo is not None else None
            out.append(Strand(EYELIDS[int(lid_codes[i])], pts[sl], r,
                              None if colour is None else np.clip(colour[sl], 0.0, 1.0), mel))
    return Strands(out)


def _vertex_primvar(pv, n):
    if not pv or pv.GetInterpolation() not in ("vertex", "varying"):
        return None
    value = pv.Get()
    if value is None or len(value) != n:
        return None
    return np.asarray(value, dtype=np.float64)
