import numpy as np
import pytest

from lashgen.model import Strand, Strands
from lashgen.reconstruct.score import score_strands


def _fan(n=10, length=6.0, lid="upper", y=0.0):
    out = []
    for i in range(n):
        a = np.radians(-30 + 60 * i / max(n - 1, 1))
        root = np.array([i * 1.0, y, 0.0])
        tip = root + length * np.array([np.sin(a) * 0.2, np.cos(a), 0.3])
        out.append(Strand(lid, np.linspace(root, tip, 16)))
    return out


def test_identical_strands_score_one():
    t = Strands(_fan() + _fan(4, 4.0, "lower", y=-10.0))
    s = score_strands(t, t)
    for res in s["thresholds"].values():
        for part in ("overall", "upper", "lower"):
            assert res[part]["f1"] == pytest.approx(1.0)
    assert s["thresholds"]["0.2mm_20deg"]["strand_consistency"] == pytest.approx(1.0)
    assert s["lash_recovery"] == 1.0 and s["root_error_mm"]["mean"] == pytest.approx(0.0)
    assert s["length_ratio"]["mean"] == pytest.approx(1.0)


def test_a_shift_between_the_thresholds_fails_the_tight_one_only():
    t = Strands(_fan())
    r = Strands([Strand(s.eyelid, s.points + [0.0, 0.0, 0.15]) for s in t.lashes])
    s = score_strands(r, t)
    assert s["thresholds"]["0.1mm_10deg"]["overall"]["f1"] < 0.05
    assert s["thresholds"]["0.2mm_20deg"]["overall"]["f1"] > 0.99
    assert s["lash_recovery"] == 1.0 and s["root_error_mm"]["mean"] == pytest.approx(0.15, abs=1e-6)


def test_fragmented_lashes_lose_consistency_and_recovery_not_precision():
    t = Strands(_fan())
    halves = []
    for s in t.lashes:
        halves += [Strand(s.eyelid, s.points[:8]), Strand(s.eyelid, s.points[7:])]
    s = score_strands(Strands(halves), t)
    assert s["thresholds"]["0.2mm_20deg"]["overall"]["precision"] == pytest.approx(1.0)
    assert 0.45 < s["thresholds"]["0.2mm_20deg"]["strand_consistency"] < 0.6
    assert s["lash_recovery"] == 0.0


def test_wrong_directions_do_not_match():
    t = Strands(_fan(1))
    p = t.lashes[0].points
    # the same points crossed by short perpendicular strands
    cross = [Strand("upper", np.array([q - [0.1, 0, 0], q + [0.1, 0, 0]])) for q in p]
    s = score_strands(Strands(cross), t)
    assert s["thresholds"]["0.2mm_20deg"]["overall"]["f1"] < 0.1
