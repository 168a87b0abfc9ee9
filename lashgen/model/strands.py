"""The strands file: lashgen's exchange format for lash geometry.

JSON (version 1):

    {"version": 1, "units": "mm",
     "lashes": [{"eyelid": "upper" | "lower",
                 "points": [[x, y, z], ...],          # >= 1 point, root first
                 "radius": [r, ...],                  # optional, one per point, mm
                 "albedo": [[r, g, b], ...],          # optional, one per point, linear RGB
                 "melanin": [[eu, pheo], ...],        # optional, one per point
                 "params": {...}}]}                   # optional, the lash's model parameters

Also written and read as polylines with radii:
- PLY (ASCII): vertices with x, y, z, radius, strand, eyelid (0 upper, 1 lower) and edges
  joining consecutive points of a strand;
- OBJ: ``v x y z radius`` (the radius in the vertex-weight slot) and one ``l`` line per
  strand, in an object named ``upper_<i>`` or ``lower_<i>``;
- USD (with usd-core): one BasisCurves prim per eyelid, see ``lashgen.model.usd``.
"""

from dataclasses import dataclass, field
import json
from pathlib import Path

import numpy as np

from lashgen.errors import LashgenError
from lashgen.fileio import atomic_write_text, check_output_path, read_json, read_text
from lashgen.validate import MAX_COORDINATE_MM, numbers, points_mm

FORMAT_VERSION = 1
EYELIDS = ("upper", "lower")
SUFFIXES = (".json", ".ply", ".obj", ".usd", ".usda", ".usdc")


@dataclass
class Strand:
    """One lash polyline. points (k, 3) mm; radius (k,) or None; albedo (k, 3) or None;
    melanin (k, 2) or None; params dict or None."""

    eyelid: str
    points: np.ndarray
    radius: np.ndarray | None = None
    albedo: np.ndarray | None = None
    melanin: np.ndarray | None = None
    params: dict | None = None


@dataclass
class Strands:
    lashes: list = field(default_factory=list)

    def __len__(self):
        return len(self.lashes)

    def by_lid(self, lid):
        return [s for s in self.lashes if s.eyelid == lid]

    @classmethod
    def from_lashset(cls, lashes, *, samples=16, appearance=True, params=True):
        """Polylines of a LashSet; appearance adds radius, albedo and melanin per point."""
        pts, _ = lashes.curves(samples)
        radii = lashes.radii(samples)
        alb = lashes.albedos(samples) if appearance else None
        mel = lashes.melanins(samples) if appearance else None
        out = []
        for i in range(len(lashes)):
            out.append(Strand(
                eyelid=EYELIDS[int(lashes.eyelid[i])], points=pts[i], radius=radii[i] if appearance else None,
                albedo=None if alb is None else alb[i], melanin=None if mel is None else mel[i],
                params=lashes.params_of(i) if params else None))
        return cls(out)

    def without_appearance(self):
        """Geometry only: points and eyelid (what a reconstruction would give)."""
        return Strands([Strand(s.eyelid, s.points) for s in self.lashes])

    # -- JSON ----------------------------------------------------------------------------
    def to_dict(self):
        lashes = []
        for s in self.lashes:
            d = {"eyelid": s.eyelid, "points": _rows(s.points)}
            if s.radius is not None:
                d["radius"] = [float(f"{r:.6g}") for r in s.radius]
            if s.albedo is not None:
                d["albedo"] = _rows(s.albedo)
            if s.melanin is not None:
                d["melanin"] = _rows(s.melanin)
            if s.params is not None:
                d["params"] = s.params
            lashes.append(d)
        return {"version": FORMAT_VERSION, "units": "mm", "lashes": lashes}

    @classmethod
    def from_dict(cls, data, *, source="strands file"):
        if not isinstance(data, dict):
            raise LashgenError(f"{source}: a strands file holds a JSON object")
        if data.get("version") != FORMAT_VERSION:
            raise LashgenError(f"{source}: version: {data.get('version')!r} is not supported (expected 1)")
        if data.get("units", "mm") != "mm":
            raise LashgenError(f"{source}: units: {data.get('units')!r} is not supported (expected \"mm\")")
        lashes = data.get("lashes")
        if not isinstance(lashes, list):
            raise LashgenError(f"{source}: lashes: must be a list")
        out = []
        for i, d in enumerate(lashes):
            where = f"{source}: lashes[{i}]"
            if not isinstance(d, dict):
                raise LashgenError(f"{where}: must be an object")
            lid = d.get("eyelid")
            if lid not in EYELIDS:
                raise LashgenError(f"{where}.eyelid: {lid!r} is not one of upper, lower")
            pts = points_mm(d.get("points"), f"{where}.points")
            if len(pts) < 1:
                raise LashgenError(f"{where}.points: needs at least one point")
            k = len(pts)
            radius = albedo = melanin = None
            if "radius" in d:
                radius = _array(d["radius"], (k,), f"{where}.radius", f"{k} numbers (one per point)")
                if (radius <= 0).any():
                    raise LashgenError(f"{where}.radius: radii must be > 0 mm")
            if "albedo" in d:
                albedo = _array(d["albedo"], (k, 3), f"{where}.albedo", f"{k} [r, g, b] (one per point)")
                if ((albedo < 0) | (albedo > 1)).any():
                    raise LashgenError(f"{where}.albedo: values must lie in [0, 1] (linear RGB)")
            if "melanin" in d:
                melanin = _array(d["melanin"], (k, 2), f"{where}.melanin", f"{k} [eumelanin, pheomelanin]")
                if (melanin < 0).any():
                    raise LashgenError(f"{where}.melanin: concentrations must be >= 0")
            params = d.get("params")
            if params is not None and not isinstance(params, dict):
                raise LashgenError(f"{where}.params: must be an object")
            out.append(Strand(lid, pts, radius, albedo, melanin, params))
        return cls(out)


def _rows(a):
    return [[float(f"{x:.7g}") for x in row] for row in np.asarray(a)]


def _array(value, shape, where, expected):
    return numbers(value, where, shape=shape, expected=expected)


# -- PLY / OBJ polylines -----------------------------------------------------------------

def _ply_text(strands):
    lines_v, lines_e, base = [], [], 0
    for i, s in enumerate(strands.lashes):
        r = s.radius if s.radius is not None else np.zeros(len(s.points))
        lid = EYELIDS.index(s.eyelid)
        for p, rr in zip(s.points, r):
            lines_v.append(f"{p[0]:.7g} {p[1]:.7g} {p[2]:.7g} {rr:.6g} {i} {lid}")
        lines_e.extend(f"{base + j} {base + j + 1}" for j in range(len(s.points) - 1))
        base += len(s.points)
    header = ["ply", "format ascii 1.0", f"comment lashgen strands version {FORMAT_VERSION}, units mm",
              f"element vertex {len(lines_v)}", "property float x", "property float y", "property float z",
              "property float radius", "property int strand", "property uchar eyelid",
              f"element edge {len(lines_e)}", "property int vertex1", "property int vertex2", "end_header"]
    return "\n".join(header + lines_v + lines_e) + "\n"


def _obj_text(strands):
    out = [f"# lashgen strands version {FORMAT_VERSION}, units mm; v x y z radius (radius in the weight slot)"]
    base = 1
    for i, s in enumerate(strands.lashes):
        r = s.radius if s.radius is not None else np.zeros(len(s.points))
        out.append(f"o {s.eyelid}_{i}")
        out.extend(f"v {p[0]:.7g} {p[1]:.7g} {p[2]:.7g} {rr:.6g}" for p, rr in zip(s.points, r))
        out.append("l " + " ".join(str(base + j) for j in range(len(s.points))))
        base += len(s.points)
    return "\n".join(out) + "\n"


def _read_ply(path):
    lines = read_text(path, what="PLY file").splitlines()
    if not lines or lines[0].strip() != "ply":
        raise LashgenError(f"{path}: not a PLY file (first line must be 'ply')")
    if len(lines) < 2 or lines[1].split()[:2] != ["format", "ascii"]:
        raise LashgenError(f"{path}: only ASCII PLY strands are supported (as lashgen writes them)")
    elements, cur, i = [], None, 2
    while i < len(lines) and lines[i].strip() != "end_header":
        tok = lines[i].split()
        where = f"{path}: header line {i + 1}"
        if tok and tok[0] == "element":
            if len(tok) != 3 or not tok[2].isdigit():
                raise LashgenError(f"{where}: must read 'element NAME COUNT' with a non-negative integer count")
            cur = [tok[1], int(tok[2]), []]
            elements.append(cur)
        elif tok and tok[0] == "property":
            if len(tok) < 3 or cur is None:
                raise LashgenError(f"{where}: must read 'property TYPE NAME' after an element line")
            if tok[1] == "list":
                raise LashgenError(f"{path}: list properties are not supported in strand PLY files")
            cur[2].append(tok[-1])
        i += 1
    if i >= len(lines):
        raise LashgenError(f"{path}: PLY header has no end_header")
    i += 1
    data = {}
    for name, count, props in elements:
        block = lines[i:i + count]
        if len(block) < count:
            raise LashgenError(f"{path}: file ends inside element '{name}' ({len(block)} of {count} rows)")
        rows = [row.split() for row in block]
        short = next((k for k, r in enumerate(rows) if len(r) != len(props)), None)
        if short is not None:
            raise LashgenError(f"{path}: line {i + short + 1}: element '{name}' row has {len(rows[short])} "
                               f"values, the header declares {len(props)} ({' '.join(props)})")
        try:
            arr = np.array(rows, dtype=np.float64).reshape(count, len(props))
        except ValueError:
            raise LashgenError(f"{path}: element '{name}' has a non-numeric value") from None
        if not np.isfinite(arr).all():
            bad = int(np.nonzero(~np.isfinite(arr).all(axis=1))[0][0])
            raise LashgenError(f"{path}: line {i + bad + 1}: element '{name}' holds a non-finite number (NaN or inf)")
        data[name] = {p: arr[:, j] for j, p in enumerate(props)}
        i += count
    v = data.get("vertex")
    if v is None or not {"x", "y", "z"} <= set(v):
        raise LashgenError(f"{path}: PLY needs a vertex element with x, y, z")
    pts = points_mm(np.stack([v["x"], v["y"], v["z"]], axis=1), f"{path}: vertex")
    radius = v.get("radius")
    eyelid = v.get("eyelid")
    if "strand" in v:
        strand = v["strand"].astype(int)
    else:
        strand = _chains_from_edges(len(pts), data.get("edge"), path)
    out = []
    for sid in np.unique(strand):
        idx = np.nonzero(strand == sid)[0]
        lid = EYELIDS[int(eyelid[idx[0]])] if eyelid is not None and int(eyelid[idx[0]]) in (0, 1) else "upper"
        r = None if radius is None or not (radius[idx] > 0).all() else radius[idx]
        out.append(Strand(lid, pts[idx], r))
    return Strands(out)


def _chains_from_edges(n, edges, path):
    """Strand id per vertex from edge connectivity (for PLY files without 'strand')."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    if edges is None or "vertex1" not in edges:
        raise LashgenError(f"{path}: PLY needs a 'strand' vertex property or an edge element")
    a, b = edges["vertex1"].astype(int), edges["vertex2"].astype(int)
    if len(a) and (min(a.min(), b.min()) < 0 or max(a.max(), b.max()) >= n):
        raise LashgenError(f"{path}: an edge names a vertex outside 0..{n - 1}")
    g = coo_matrix((np.ones(len(a)), (a, b)), shape=(n, n))
    return connected_components(g, directed=False)[1]


def _read_obj(path):
    verts, radii, out, name = [], [], [], ""
    for ln, line in enumerate(read_text(path, what="OBJ file").splitlines(), 1):
        tok = line.split()
        if not tok or tok[0].startswith("#"):
            continue
        try:
            if tok[0] == "v":
                if len(tok) < 4:
                    raise LashgenError(f"{path}: line {ln}: 'v' needs x y z (and optionally a radius)")
                values = [float(x) for x in tok[1:5]]
                if not np.isfinite(values).all() or max(map(abs, values[:3])) > MAX_COORDINATE_MM:
                    raise LashgenError(f"{path}: line {ln}: 'v' holds a non-finite coordinate or one beyond "
                                       f"+-{MAX_COORDINATE_MM:g} mm")
                verts.append(values[:3])
                radii.append(values[3] if len(values) > 3 else 0.0)
            elif tok[0] in ("o", "g"):
                name = tok[1] if len(tok) > 1 else ""
            elif tok[0] == "l":
                idx = [int(t.split("/")[0]) for t in tok[1:]]
                idx = [i - 1 if i > 0 else len(verts) + i for i in idx]
                if not idx or min(idx) < 0 or max(idx) >= len(verts):
                    raise LashgenError(f"{path}: line {ln}: 'l' names a vertex outside 1..{len(verts)} "
                                       f"(vertices are numbered from 1, defined before use)")
                lid = "lower" if name.startswith("lower") else "upper"
                pts = np.array([verts[i] for i in idx])
                r = np.array([radii[i] for i in idx])
                out.append(Strand(lid, pts, r if (r > 0).all() else None))
        except LashgenError:
            raise
        except (ValueError, IndexError):
            raise LashgenError(f"{path}: line {ln}: malformed '{tok[0]}' statement") from None
    return Strands(out)


def read_strands(path):
    """Strands from a .json, .ply, .obj (or .usd* with usd-core) file."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        raise LashgenError(f"{path}: unknown strands format '{suffix}' (use one of {', '.join(SUFFIXES)})")
    if not path.exists():
        raise LashgenError(f"{path}: strands file not found")
    if suffix == ".json":
        return Strands.from_dict(read_json(path, what="strands file"), source=str(path))
    if suffix == ".ply":
        return _read_ply(path)
    if suffix == ".obj":
        return _read_obj(path)
    from lashgen.model.usd import read_usd

    return read_usd(path)


def write_strands(strands, path, *, meshes=None):
    """Write strands as JSON, PLY, OBJ or USD (by extension), atomically. ``meshes`` (an
    eye region's meshes) go into USD files only (see ``lashgen.model.usd``)."""
    path = check_output_path(path)
    suffix = path.suffix.lower()
    if suffix in (".usd", ".usda", ".usdc"):
        from lashgen.model.usd import write_usd

        write_usd(strands, path, meshes=meshes)
        return
    if suffix == ".json":
        text = json.dumps(strands.to_dict(), separators=(",", ":")) + "\n"
    elif suffix == ".ply":
        text = _ply_text(strands)
    elif suffix == ".obj":
        text = _obj_text(strands)
    else:
        raise LashgenError(f"{path}: cannot write strands as '{suffix}' (use {', '.join(SUFFIXES)})")
    atomic_write_text(path, text)


__all__ = ["Strand", "Strands", "read_strands", "write_strands"]
