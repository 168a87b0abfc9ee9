import numpy as np
import pytest

from lashgen.eye import default_eye
from lashgen.model import Strands, default_params, read_strands, sample_lashes, write_strands

pxr = pytest.importorskip("pxr", reason="usd-core is not installed (pip install usd-core)")


@pytest.fixture(scope="module")
def strands():
    return Strands.from_lashset(sample_lashes(default_params(), default_eye(), 3), samples=12)


@pytest.mark.parametrize("suffix", [".usda", ".usdc"])
def test_usd_round_trip_keeps_points_radii_colour_and_lids(strands, tmp_path, suffix):
    path = tmp_path / f"lashes{suffix}"
    write_strands(strands, path, meshes=default_eye().meshes)
    back = read_strands(path)
    assert len(back) == len(strands)
    # upper prim first, then lower: the same order as the source (upper lashes first)
    for a, b in zip(strands.lashes, back.lashes):
        assert a.eyelid == b.eyelid
        np.testing.assert_allclose(b.points, a.points, atol=1e-5)  # float32 in the file
        np.testing.assert_allclose(b.radius, a.radius, rtol=1e-6)
        np.testing.assert_allclose(b.albedo, a.albedo, atol=1e-6)
        np.testing.assert_allclose(b.melanin, a.melanin, rtol=1e-6)


def test_usd_stage_layout_units_and_primvars(strands, tmp_path):
    from pxr import Usd, UsdGeom

    path = tmp_path / "lashes.usda"
    eye = default_eye()
    write_strands(strands, path, meshes=eye.meshes)
    stage = Usd.Stage.Open(str(path))
    assert UsdGeom.GetStageMetersPerUnit(stage) == pytest.approx(0.001)
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.y
    assert stage.GetDefaultPrim().GetPath() == "/Lashgen"
    for code, lid in enumerate(("upper", "lower")):
        curves = UsdGeom.BasisCurves(stage.GetPrimAtPath(f"/Lashgen/Lashes/{lid}"))
        n = len(strands.by_lid(lid))
        assert curves.GetTypeAttr().Get() == "linear"
        assert list(curves.GetCurveVertexCountsAttr().Get()) == [12] * n
        assert curves.GetWidthsInterpolation() == "vertex"
        eyelid = UsdGeom.PrimvarsAPI(curves).GetPrimvar("eyelid")
        assert eyelid.GetInterpolation() == "uniform" and set(eyelid.Get()) == {code}
        assert curves.GetDisplayColorPrimvar().GetInterpolation() == "vertex"
    skin = UsdGeom.Mesh(stage.GetPrimAtPath("/Lashgen/Eye/skin"))
    assert len(skin.GetPointsAttr().Get()) == len(eye.meshes["skin"].vertices)
    assert len(skin.GetFaceVertexCountsAttr().Get()) == len(eye.meshes["skin"].faces)


def test_geometry_only_strands_get_a_constant_colour_and_no_widths(strands, tmp_path):
    from pxr import Usd, UsdGeom

    path = tmp_path / "bare.usd"
    write_strands(strands.without_appearance(), path)
    stage = Usd.Stage.Open(str(path))
    curves = UsdGeom.BasisCurves(stage.GetPrimAtPath("/Lashgen/Lashes/upper"))
    assert curves.GetWidthsAttr().Get() is None
    assert curves.GetDisplayColorPrimvar().GetInterpolation() == "constant"
    back = read_strands(path)
    assert back.lashes[0].radius is None and back.lashes[0].albedo is None
