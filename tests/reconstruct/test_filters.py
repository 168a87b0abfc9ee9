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


def test_end_directions_point_outwards():
    line = np.linspace([0, 0, 0], [0, 3.0, 0], 16)
    ends, dirs = filters.end_directions([line])
    assert np.allclose(ends[0], [[0, 0, 0], [0, 3, 0]])
    assert np.allclose(dirs[0], [[0, -1, 0], [0, 1, 0]])


def test_fragments_of_one_lash_join_in_order_and_others_stay_apart():
    lash = np.linspace([0, 0, 0], [0, 6.0, 0], 61)  # 0.1 mm spacing
    pieces = [lash[0:15], lash[18:35][::-1], lash[38:61]]  # 0.4 mm gaps, the middle one reversed
    beside = np.linspace([0.6, 0, 0], [0.6, 3.0, 0], 16)  # parallel, 0.6 mm away
    across = np.linspace([-1.0, 1.6, 0], [-0.05, 1.6, 0], 10)  # ends at the first gap, at right angles
    out, joins = filters.link_fragments(pieces + [beside, across], max_gap=0.5, max_angle_deg=20)
    assert joins == 2
    lengths = sorted(filters.polyline_length(x) for x in out)
    assert len(out) == 3
    whole = max(out, key=filters.polyline_length)
    assert np.allclose(sorted([whole[0, 1], whole[-1, 1]]), [0, 6.0])
    assert np.all(np.abs(np.diff(whole[:, 1])) < 0.45)  # no piece skipped
    assert np.all(np.diff(whole[:, 1]) * np.sign(whole[-1, 1] - whole[0, 1]) > 0)
    assert lengths[0] < 1.0 and 2.9 < lengths[1] < 3.1


def test_root_ends_stop_at_the_lid():
    region, pts, _ = _true_lashes(4)
    s = ReconstructSettings()
    # the maps show each lash continued 1.5 mm past its root, straight on (into the lid)
    back = [np.concatenate([p[0] + (p[0] - p[1]) / np.linalg.norm(p[0] - p[1]) * np.linspace(1.5, 0.1, 8)[:, None],
                            p]) for p in pts]
    maps = synthetic_maps(rig_cameras(512, 384), back, settings=s)
    cut = [p[4:] for p in pts]  # root part missing, ordered root -> tip
    free, _ = filters.extend_ends(cut, maps, ReconstructSettings(root_stop=0), areas=region.implantation)
    stop, _ = filters.extend_ends(cut, maps, s, areas=region.implantation)
    d_free = filters.area_distance(region.implantation, np.array([g[0] for g in free]))
    d_stop = filters.area_distance(region.implantation, np.array([g[0] for g in stop]))
    err_free = np.linalg.norm(np.array([g[0] for g in free]) - pts[:, 0], axis=1)
    err_stop = np.linalg.norm(np.array([g[0] for g in stop]) - pts[:, 0], axis=1)
    # measured: free roots 0.17-0.78 mm off the lid, stopped ones 0.01-0.05 mm, within 0.07 mm of the true roots
    assert np.all(err_free > 1.0) and np.all(d_free > 0.1)  # ran on along the drawn continuation
    assert np.all(d_stop < 0.1) and np.all(err_stop < 0.15)


def test_short_fragments_seed_whole_lashes_through_the_maps():
    region, pts, _ = _true_lashes(4)
    maps = synthetic_maps(rig_cameras(512, 384), list(pts), settings=ReconstructSettings())
    frags = [p[6:10] for p in pts]  # the middle of each lash, 1-2 mm
    assert all(1.0 <= filters.polyline_length(f) < 2.0 for f in frags)
    paper = ReconstructSettings(min_seed_length_mm=2.0)
    lines, _, counts = filters.apply_filters(frags, region.implantation, maps, paper)
    assert lines == [] and counts["too_short"] == 4
    lines, lids, counts = filters.apply_filters(frags, region.implantation, maps, ReconstructSettings())
    assert len(lines) == 4 and counts["too_short"] == 0
    for ln, p in zip(sorted(lines, key=lambda x: x[0][0]), sorted(pts, key=lambda x: x[0][0])):
        assert filters.polyline_length(ln) > 0.8 * filters.polyline_length(p)
        assert np.linalg.norm(ln[0] - p[0]) < 0.4


def test_tips_grow_on_through_fainter_maps():
    region, pts, _ = _true_lashes(4)
    s = ReconstructSettings()
    cams = rig_cameras(512, 384)
    body = synthetic_maps(cams, [p[:10] for p in pts], settings=s)
    tips = synthetic_maps(cams, [p[9:] for p in pts], settings=s)
    for b, t in zip(body, tips):  # the tips' maps at 0.4: a tapering lash
        b.prob = np.maximum(b.prob, 0.4 * t.prob)
    cut = [p[2:8] for p in pts]
    at_04, _ = filters.extend_ends(cut, body, ReconstructSettings(extend_tip_threshold=0.4), areas=region.implantation)
    at_03, _ = filters.extend_ends(cut, body, s, areas=region.implantation)
    # measured: 0.14-0.25 mm grown past the bright part at 0.4; at 0.3 70-100 % of the tip on
    # three of the four lashes of the default eye and 19 % on the fourth (its tip's map thins
    # below 0.3 where the lash turns across the views)
    gained = []
    for a, b, p in zip(at_04, at_03, pts):
        tip_len = filters.polyline_length(p[9:])
        assert filters.polyline_length(a) < filters.polyline_length(p[:10]) + 0.3 * tip_len
        assert filters.polyline_length(b) > filters.polyline_length(a)
        gained.append((filters.polyline_length(b) - filters.polyline_length(p[:10])) / tip_len)
    assert np.median(gained) > 0.6 and sum(g > 0.6 for g in gained) >= 3
