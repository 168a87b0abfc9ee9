import numpy as np

from lashgen.eye import default_eye
from lashgen.model import default_params, sample_lashes
from lashgen.reconstruct import filters
from lashgen.reconstruct.settings import ReconstructSettings
from tests.reconstruct.helpers import rig_cameras, synthetic_maps


def _true_lashes(n=6):
    region = default_eye()
    lashes = sample_lashes(default_params(), region, 5)
    pts, _ = lashes.curves(16)
    pick = np.linspace(0, len(pts) - 1, n).astype(int)
    return region, pts[pick], lashes.eyelid[pick]


def test_roots_and_lids_come_from_the_implantation_areas():
    region, pts, lid = _true_lashes()
    flipped = [p[::-1] if i % 2 else p for i, p in enumerate(pts)]
    lines, lids, rootd = filters.orient_to_roots(flipped, region.implantation)
    for ln, p in zip(lines, pts):
        assert np.allclose(ln[0], p[0])
    assert lids == [("upper", "lower")[i] for i in lid]
    assert rootd.max() < 0.5


def test_ends_grow_back_through_the_maps():
    region, pts, _ = _true_lashes(4)
    s = ReconstructSettings()
    maps = synthetic_maps(rig_cameras(512, 384), list(pts), settings=s)
    cut = [p[3:12] for p in pts]  # roots and tips missing
    grown, added = filters.extend_ends(cut, maps, s)
    assert added > 0
    for g, p in zip(grown, pts):
        full, cut_len = filters.polyline_length(p), filters.polyline_length(p[3:12])
        assert filters.polyline_length(g) > cut_len + 0.3 * (full - cut_len)
        assert filters.polyline_length(g) < 1.15 * full


def test_the_shorter_of_two_duplicates_goes():
    a = np.linspace([0, 0, 0], [0, 6.0, 0], 20)
    b = np.linspace([0.05, 1, 0], [0.05, 4.0, 0], 10)  # 0.05 mm beside a, shorter
    c = np.linspace([1.0, 0, 0], [1.0, 6.0, 0], 20)  # 1 mm away: kept
    assert filters.remove_duplicates([a, b, c], threshold=0.1) == [0, 2]
