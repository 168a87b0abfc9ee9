import json

import numpy as np
import pytest

from lashgen.cli import main
from lashgen.errors import LashgenError
from lashgen.model import read_strands
from lashgen.reconstruct import maps as maps_mod
from tests.reconstruct.helpers import write_capture


@pytest.fixture(scope="module")
def capture(tmp_path_factory):
    root = tmp_path_factory.mktemp("cap")
    cap, truth = write_capture(root)
    return root, truth


def test_reconstruct_with_truth_masks_writes_strands_and_report(capture, tmp_path):
    root, truth = capture
    out = tmp_path / "strands.json"
    assert main(["reconstruct", str(root), "--out", str(out), "--masks", "truth", "--quiet",
                 "--debug", str(tmp_path / "dbg")]) == 0
    strands = read_strands(out)
    assert len(strands) >= 1
    for s in strands.lashes:
        assert s.eyelid in ("upper", "lower") and len(s.points) >= 2
    report = json.loads((tmp_path / "strands.report.json").read_text())
    assert report["masks"] == "truth"
    assert set(report["stages"]) == {"maps", "grow2d", "match3d", "grow3d", "filters"}
    assert report["scores"]["thresholds"]["0.2mm_20deg"]["overall"]["precision"] > 0.5
    assert (tmp_path / "dbg" / "cloud.png").is_file() and (tmp_path / "dbg" / "lashes.png").is_file()
    assert (tmp_path / "dbg" / "views_cam01.png").is_file()
    # score-strands reads both files
    assert main(["score-strands", str(out), str(root / "truth.json"), "--out", str(tmp_path / "s.json")]) == 0
    assert "thresholds" in json.loads((tmp_path / "s.json").read_text())


def test_builtin_masks_fall_back_to_the_hair_map(capture, tmp_path, monkeypatch):
    root, _ = capture
    monkeypatch.setattr(maps_mod, "segmenter", lambda: None)
    out = tmp_path / "b.json"
    assert main(["reconstruct", str(root), "--out", str(out), "--quiet"]) == 0
    report = json.loads((tmp_path / "b.report.json").read_text())
    assert report["masks"].startswith("builtin: Gabor hair map")


def test_hair_map_is_high_on_dark_lines():
    rng = np.random.default_rng([0, 2])
    img = np.full((64, 64, 3), 0.5, np.float32) + rng.normal(0, 0.01, (64, 64, 1)).astype(np.float32)
    img[:, 30:33] = 0.05
    m = maps_mod.hair_map(img)
    assert m[32, 31] > 0.9 and np.median(m[:, :20]) < 0.1


def _err(argv, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    return err[0]


def test_bad_inputs_are_one_line_and_damage_nothing(capture, tmp_path, capsys):
    root, _ = capture
    out = tmp_path / "keep.json"
    out.write_text("precious")
    # fewer than two views
    assert "at least two views" in _err(["reconstruct", str(root), "--out", str(out), "--masks", "truth",
                                         "--views", "cam01"], capsys)
    # a mask folder missing a view, and one with a mask of another size
    mdir = tmp_path / "masks"
    mdir.mkdir()
    from lashgen.image import write_png

    write_png(mdir / "cam01.png", np.zeros((288, 384), np.uint8))
    msg = _err(["reconstruct", str(root), "--out", str(out), "--masks", str(mdir)], capsys)
    assert "cam02.png" in msg and "not found" in msg
    write_png(mdir / "cam02.png", np.zeros((10, 10), np.uint8))
    write_png(mdir / "cam05.png", np.zeros((288, 384), np.uint8))
    msg = _err(["reconstruct", str(root), "--out", str(out), "--masks", str(mdir)], capsys)
    assert "cam02.png" in msg and "10x10" in msg
    # a capture without images / without cameras
    bad = tmp_path / "bad"
    bad.mkdir()
    d = json.loads((root / "capture.json").read_text())
    d["views"][1]["image"] = "views/missing.png"
    (bad / "capture.json").write_text(json.dumps(d))
    assert "image not found" in _err(["reconstruct", str(bad), "--out", str(out), "--masks", "truth"], capsys)
    d["views"] = []
    (bad / "capture.json").write_text(json.dumps(d))
    assert "views" in _err(["reconstruct", str(bad), "--out", str(out)], capsys)
    # a strands file that is not one
    junk = tmp_path / "junk.json"
    junk.write_text('{"hello": 1}')
    assert "junk.json" in _err(["score-strands", str(junk), str(root / "truth.json")], capsys)
    assert out.read_text() == "precious"
    assert not (tmp_path / "keep.report.json").exists()


def test_reconstruct_reads_real_capture_output(capture_output, tmp_path):
    # at 512x384, 2 spp and 3 views the few lashes found are mostly false (P 0.18 with the true
    # mattes) and the cross-view check rightly keeps none; this test is about reading the files
    settings = tmp_path / "settings.json"
    settings.write_text(json.dumps({"version": 1, "min_view_support": 0}))
    for masks in ("truth", "builtin"):
        out = tmp_path / f"{masks}.json"
        assert main(["reconstruct", str(capture_output), "--out", str(out), "--masks", masks, "--quiet",
                     "--settings", str(settings)]) == 0
        strands = read_strands(out)
        report = json.loads((tmp_path / f"{masks}.report.json").read_text())
        assert report["masks"].split(":")[0] == masks and len(strands) > 0
        assert all(s.eyelid in ("upper", "lower") and len(s.points) >= 2 for s in strands.lashes)
        # at 512x384 and 2 spp most lashes are a pixel wide and few are found; with the true mattes
        # those found lie on true ones (the built-in masks' accuracy is measured at 2048x1536 in the docs)
        if masks == "truth":
            assert report["scores"]["thresholds"]["0.2mm_20deg"]["overall"]["precision"] > 0.1
        assert main(["score-strands", str(out), str(capture_output / "truth.json"), "--out",
                     str(tmp_path / f"{masks}.scores.json")]) == 0
