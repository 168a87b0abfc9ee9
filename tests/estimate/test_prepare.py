"""Strand preparation: root end, eyelid, point picking and the strands that are skipped
(lashgen/estimate/prepare.py)."""

import numpy as np
import pytest

from lashgen.errors import LashgenError
from lashgen.estimate.prepare import pick_points, prepare_strands
from lashgen.model import Strand, Strands


def test_pick_points_keeps_input_points_evenly_spread():
    # two polylines: a dense straight one (41 points over 4 mm) and a 3-point one
    a = np.column_stack([np.zeros(41), np.zeros(41), np.linspace(0, 4, 41)])
    b = np.array([[0.0, 0, 0], [1, 0, 0], [1, 2, 0]])
    idx, w, total = pick_points(np.concatenate([a, b]), [41, 3], 9)
    assert np.allclose(total, [4.0, 3.0])
    flat = np.concatenate([a, b])
    # every picked point is an input point, ends included, 0.5 mm apart on the dense one
    assert idx[0, 0] == 0 and idx[0, -1] == 40 and np.allclose(np.diff(flat[idx[0], 2]), 0.5)
    assert idx[1, 0] == 41 and idx[1, -1] == 43
    # the short strand repeats its points, with weight 0 on repeats
    assert w[0].sum() == 9 and w[1].sum() == 3
    assert set(idx[1][w[1] > 0]) == {41, 42, 43}


def test_reversed_strands_are_turned_root_first(eye, lashes):
    st = Strands.from_lashset(lashes, samples=12, appearance=False)
    rev = Strands([Strand(s.eyelid, s.points[::-1]) if i % 3 == 0 else s for i, s in enumerate(st.lashes)])
    a, b = prepare_strands(st, eye), prepare_strands(rev, eye)
    assert not a.flipped.any()
    assert np.array_equal(b.flipped, np.arange(len(st)) % 3 == 0)
    assert np.allclose(a.points, b.points)  # same points, root first, after flipping
    assert np.allclose(a.points[:, 0], lashes.roots) and (a.root_gap < 1e-6).all()


def test_appearance_follows_the_flip(eye, lashes):
    st = Strands.from_lashset(lashes.subset(np.arange(6)), samples=8)
    rev = Strands([Strand(s.eyelid, s.points[::-1], s.radius[::-1], s.albedo[::-1], s.melanin[::-1])
                   for s in st.lashes])
    a, b = prepare_strands(st, eye), prepare_strands(rev, eye)
    assert np.allclose(a.radius, b.radius) and np.allclose(a.albedo, b.albedo) and np.allclose(a.melanin, b.melanin)
    assert (np.diff(a.radius[:, np.nonzero(a.weight[0])[0]], axis=1) <= 1e-12).all()  # tapering root -> tip


def test_wrong_or_missing_lid_labels(eye, lashes):
    st = Strands.from_lashset(lashes, samples=8, appearance=False)
    wrong = Strands([Strand("upper", s.points) for s in st.lashes])  # e.g. an OBJ without lid names
    lower = lashes.eyelid == 1
    auto = prepare_strands(wrong, eye)
    assert np.array_equal(auto.eyelid, lashes.eyelid)
    assert sorted(auto.relabelled) == sorted(np.nonzero(lower)[0].tolist())
    kept = prepare_strands(wrong, eye, lids="file")
    assert (kept.eyelid == 0).all() and not kept.relabelled
    assert np.array_equal(prepare_strands(wrong, eye, lids="nearest").eyelid, lashes.eyelid)


def test_bad_strands_are_skipped_with_a_reason(eye, lashes):
    st = Strands.from_lashset(lashes.subset(np.arange(5)), samples=8, appearance=False)
    good = st.lashes
    nan = good[1].points.copy()
    nan[3, 1] = np.nan
    far = good[2].points + np.array([0.0, 0.0, 40.0])
    bad = [good[0], Strand("upper", nan), Strand("upper", far), Strand("upper", good[3].points[:1]),
           Strand("lower", np.repeat(good[4].points[:1], 4, axis=0)), Strand("upper", np.zeros((0, 3)))]
    p = prepare_strands(Strands(bad), eye)
    assert p.index.tolist() == [0]
    reasons = dict(p.skipped)
    assert "non-finite" in reasons[1] and "limit 2 mm" in reasons[2]
    assert "at least 2" in reasons[3] and "zero length" in reasons[4] and "at least 2" in reasons[5]
    assert all("\n" not in r for r in reasons.values())


def test_empty_strand_set_is_an_error(eye):
    with pytest.raises(LashgenError, match="no strands to fit"):
        prepare_strands(Strands([]), eye, source="x.json")
