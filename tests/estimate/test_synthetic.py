"""Synthetic defective strands used by the tests and the benchmark
(lashgen/estimate/synthetic.py)."""

import numpy as np

from lashgen.estimate.synthetic import arc_points, defective_strands


def test_clean_strands_are_the_model_lashes(lashes):
    st, length = defective_strands(lashes, 0, samples=16)
    pts, _ = lashes.curves(16)
    assert np.allclose(np.stack([s.points for s in st.lashes]), pts) and np.allclose(length, lashes.length)


def test_defects(lashes):
    sub = lashes.subset(np.arange(20))
    pts, t0 = arc_points(sub, np.zeros(20), sub.length, 50)
    cut, _ = defective_strands(sub, 0, samples=50, gap=0.3)
    seg = np.linalg.norm(np.diff(pts, axis=1), axis=2).sum(axis=1)
    first = np.stack([s.points[0] for s in cut.lashes])
    # the strand starts 0.3 mm up the arc: its chord from the root is just under 0.3 mm
    d = np.linalg.norm(first - sub.roots, axis=1)
    assert ((d > 0.29) & (d <= 0.3 + 1e-9)).all() and np.allclose(seg, sub.length, rtol=1e-3)
    shift, _ = defective_strands(sub, 0, samples=50, gap=0.3, gap_mode="shift")
    assert np.allclose(np.stack([s.points for s in shift.lashes]), pts + 0.3 * t0[:, None])
    short, length = defective_strands(sub, 0, samples=50, cut=0.3, reverse=True)
    assert np.allclose(length, 0.7 * sub.length)
    assert np.allclose(short.lashes[1].points[-1], sub.roots[1])  # odd strands stored tip first
    noisy, _ = defective_strands(sub, 5, samples=50, noise=0.05)
    dev = np.stack([s.points for s in noisy.lashes]) - pts
    assert abs(dev.std() - 0.05) < 0.005
