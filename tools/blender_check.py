"""Check that Blender imports lashgen's USD export faithfully.

Blender as a Python module (``bpy`` on PyPI) needs Python 3.13, so this script makes a
separate virtual environment with it (once; later runs reuse it), then:

1. samples the lashes of a parameter file (default: the default person) and writes them as
   ``lashes.usd`` (with the eye region) and as a strands JSON, from the same samples;
2. imports ``lashes.usd`` into an empty Blender scene (``bpy.ops.wm.usd_import``, default
   options) and dumps every imported curves object: curve sizes, point positions (object
   and world space), radii and the ``eyelid`` attribute;
3. compares them with the sampled strands (what was written): number of curves per lid, points per curve,
   positions within 1e-4 mm (object space in mm, and world space after Blender's Y-up to
   Z-up turn and mm -> m scale), radius = USD width / 2 against the strands' radius, and
   the eye meshes' vertex counts.

    python tools/blender_check.py [--venv DIR] [--python python3.13] [--params P] [--seed N]

Exit status 0 when every check passes. Network use: pip installs bpy from PyPI once.
"""

import argparse
import glob
import json
import os
from pathlib import Path
import shutil
import subprocess
import sys
import tempfile

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

TOLERANCE_MM = 1e-4

BLENDER_SCRIPT = r'''
import json, sys
import bpy

usd, out = sys.argv[-2], sys.argv[-1]
bpy.ops.wm.read_factory_settings(use_empty=True)
result = bpy.ops.wm.usd_import(filepath=usd)
dump = {"blender": bpy.app.version_string, "result": sorted(result), "curves": {}, "meshes": {}}
for o in bpy.data.objects:
    if o.type == "CURVES":
        d = o.data
        n = len(d.points)
        local = [0.0] * (3 * n)
        d.attributes["position"].data.foreach_get("vector", local)
        radius = [0.0] * n
        if "radius" in d.attributes:
            d.attributes["radius"].data.foreach_get("value", radius)
        mw = o.matrix_world
        world = []
        for i in range(n):
            p = mw @ __import__("mathutils").Vector(local[3 * i:3 * i + 3])
            world.extend(p[:])
        eyelid = None
        if "eyelid" in d.attributes:
            a = d.attributes["eyelid"]
            eyelid = [int(x.value) for x in a.data]
        dump["curves"][o.name] = {"sizes": [c.points_length for c in d.curves], "local": local, "world": world,
                                  "radius": radius, "eyelid": eyelid,
                                  "attributes": sorted(a.name for a in d.attributes)}
    elif o.type == "MESH":
        dump["meshes"][o.name] = {"vertices": len(o.data.vertices), "polygons": len(o.data.polygons)}
with open(out, "w") as f:
    json.dump(dump, f)
'''


def find_python313():
    """A Python 3.13 interpreter: on PATH, or one of pyenv's installed versions."""
    for name in ("python3.13",):
        p = shutil.which(name)
        if p:
            return p
    roots = [os.environ.get("PYENV_ROOT"), os.path.expanduser("~/.pyenv"), "/root/.pyenv"]
    for root in filter(None, roots):
        found = sorted(glob.glob(os.path.join(root, "versions", "3.13*", "bin", "python3.13")), reverse=True)
        if found:
            return found[0]
    return None


def ensure_venv(venv, python):
    vpy = Path(venv) / "bin" / "python"
    if vpy.exists():
        ok = subprocess.run([str(vpy), "-c", "import bpy"], capture_output=True).returncode == 0
        if ok:
            return vpy
    if python is None:
        raise SystemExit("no Python 3.13 found (bpy needs it): install one (e.g. pyenv install 3.13) or pass --python")
    print(f"making {venv} with {python} and installing bpy (large download, once)", file=sys.stderr)
    subprocess.run([python, "-m", "venv", str(venv)], check=True)
    subprocess.run([str(vpy), "-m", "pip", "install", "--quiet", "bpy"], check=True)
    return vpy


def write_inputs(out_dir, params_path, seed, samples):
    from lashgen.eye import default_eye
    from lashgen.model import Strands, default_params, load_params, sample_lashes, write_strands

    params = default_params() if params_path is None else load_params(params_path)
    eye = default_eye()
    strands = Strands.from_lashset(sample_lashes(params, eye, seed), samples=samples)
    usd, js = Path(out_dir) / "lashes.usd", Path(out_dir) / "lashes.json"
    write_strands(strands, usd, meshes=eye.meshes)
    write_strands(strands, js)  # the same lashes as a strands file, to compare in other tools
    return usd, strands, eye


def compare(dump, strands, eye):
    """List of (check, ok, detail)."""
    checks = []
    y_up_to_z_up = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])  # Blender turns Y-up stages to Z-up
    for lid in ("upper", "lower"):
        src = strands.by_lid(lid)
        got = dump["curves"].get(lid)
        if got is None:
            checks.append((f"{lid}: curves object imported", False, "missing"))
            continue
        checks.append((f"{lid}: number of curves", len(got["sizes"]) == len(src), f"{len(got['sizes'])} vs {len(src)}"))
        sizes_ok = got["sizes"] == [len(s.points) for s in src]
        checks.append((f"{lid}: points per curve", sizes_ok, f"{sorted(set(got['sizes']))}"))
        if not sizes_ok:
            continue
        pts = np.concatenate([s.points for s in src])
        local = np.asarray(got["local"]).reshape(-1, 3)
        err = float(np.abs(local - pts).max())
        checks.append((f"{lid}: positions (object space, mm)", err <= TOLERANCE_MM, f"max error {err:.2e} mm"))
        world_mm = np.asarray(got["world"]).reshape(-1, 3) * 1000.0
        err_w = float(np.abs(world_mm - pts @ y_up_to_z_up.T).max())
        checks.append((f"{lid}: positions (world, m -> mm, Z up)", err_w <= TOLERANCE_MM, f"max error {err_w:.2e} mm"))
        radius = np.concatenate([s.radius for s in src])
        r = np.asarray(got["radius"])
        rel = float((np.abs(r - radius) / radius).max())
        checks.append((f"{lid}: radii (USD width / 2) vs the strands' radius", rel <= 1e-6,
                       f"max relative error {rel:.1e} (float32), radii {radius.min() * 1000:.1f}-"
                       f"{radius.max() * 1000:.1f} um"))
        code = 0 if lid == "upper" else 1
        lids = got["eyelid"]
        checks.append((f"{lid}: eyelid attribute", lids is not None and set(lids) == {code},
                       f"values {sorted(set(lids)) if lids else None}"))
    for name, mesh in eye.meshes.items():
        got = dump["meshes"].get(name)
        ok = got is not None and got["vertices"] == len(mesh.vertices) and got["polygons"] == len(mesh.faces)
        checks.append((f"eye mesh {name}", ok, "missing" if got is None else
                       f"{got['vertices']} vertices, {got['polygons']} faces"))
    return checks


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--venv", default=os.path.expanduser("~/.cache/lashgen/bpy-venv"),
                    help="virtual environment with bpy (made if missing; default ~/.cache/lashgen/bpy-venv)")
    ap.add_argument("--python", default=None, help="Python 3.13 to make the venv with (default: found)")
    ap.add_argument("--params", help="parameter file (default: the default person)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--samples", type=int, default=16)
    ap.add_argument("--keep", help="keep the files in this folder")
    ap.add_argument("--json", help="write the results as JSON here")
    args = ap.parse_args(argv)
    vpy = ensure_venv(args.venv, args.python or find_python313())
    out_dir = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="lashgen-blender-"))
    out_dir.mkdir(parents=True, exist_ok=True)
    usd, strands, eye = write_inputs(out_dir, args.params, args.seed, args.samples)
    script, dump_path = out_dir / "blender_import.py", out_dir / "blender_dump.json"
    script.write_text(BLENDER_SCRIPT)
    run = subprocess.run([str(vpy), str(script), str(usd), str(dump_path)], capture_output=True, text=True)
    if run.returncode != 0 or not dump_path.exists():
        print(run.stdout[-2000:], run.stderr[-2000:], file=sys.stderr)
        raise SystemExit("Blender import failed")
    dump = json.loads(dump_path.read_text())
    checks = compare(dump, strands, eye)
    print(f"Blender {dump['blender']} (bpy), usd_import {dump['result']}, file {usd}")
    for name, ok, detail in checks:
        print(f"  {'PASS' if ok else 'FAIL'}  {name}: {detail}")
    passed = sum(ok for _, ok, _ in checks)
    print(f"{passed} passed, {len(checks) - passed} failed")
    if args.json:
        Path(args.json).write_text(json.dumps({"blender": dump["blender"], "checks": [
            {"check": n, "ok": bool(o), "detail": d} for n, o, d in checks]}, indent=1) + "\n")
    if not args.keep:
        shutil.rmtree(out_dir, ignore_errors=True)
    return 0 if passed == len(checks) else 1


if __name__ == "__main__":
    sys.exit(main())
