"""Transfer of fitted lashes to another eye and resampling (lashgen/estimate/transfer.py)."""

import numpy as np
import pytest

from lashgen.eye import Morphology, build_eye_region
from lashgen.estimate.lashfit import fit_strands
from lashgen.estimate.setparams import estimate_params
from lashgen.estimate.transfer import lashes_from_fit, resample_sets, transfer_lashes
from lashgen.model import Strands, sample_lashes
from lashgen.model.profiles import integral


@pytest.fixture(scope="module")
def other_eye():
    return build_eye_region(Morphology(fissure_width=31.0, fissure_height=11.0, canthal_tilt=9.0, side="right"))


@pytest.fixture(scope="module")
def fit(eye, lashes):
    return fit_strands(Strands.from_lashset(lashes, samples=16), eye)


def test_fitted_lashes_regenerate_the_strands(eye, lashes, fit):
    again = lashes_from_fit(fit, eye)
    a, _ = lashes.curves(16)
    b, _ = again.curves(16)
    assert np.abs(a - b).max() < 1e-5
    assert np.allclose(again.thickness, lashes.thickness, atol=2e-4)


def test_transfer_keeps_each_lash_and_roots_it_on_the_new_eye(other_eye, lashes, fit):
    moved = transfer_lashes(fit, other_eye)
    assert len(moved) == len(lashes)
    for name in ("length", "curvature", "yaw", "pitch", "roll"):
        assert np.allclose(getattr(moved, name), getattr(lashes, name), atol=1e-4)
    assert np.allclose(moved.u, lashes.u, atol=1e-5)
    for i, lid in enumerate(("upper", "lower")):
        sel = moved.eyelid == i
        _, _, d = other_eye.implantation_area(lid).closest(moved.roots[sel])
        assert d.max() < 1e-6
    pts, _ = moved.curves(8)
    assert (pts[:, -1, 0] * pts[:, 0, 0] > 0).mean() > 0.5  # a right eye: mirrored, still a lid
    a, _ = lashes.curves(8)
    assert np.abs(pts[:, :, 0].mean() + a[:, :, 0].mean()) < 5.0  # roughly mirrored in x


def test_geometry_only_fit_gets_the_prior_appearance(eye, lashes, params):
    bare = fit_strands(Strands.from_lashset(lashes, appearance=False), eye)
    moved = lashes_from_fit(bare, eye)
    assert np.allclose(moved.thickness[moved.eyelid == 0], params.upper.mean[6])


def test_resampling_draws_new_sets_with_the_same_statistics(eye, fit):
    est, _ = estimate_params(fit)
    sets = resample_sets(est, eye, [1, 2, 3])
    assert [s for s, _ in sets] == [1, 2, 3]
    counts = {len(x) for _, x in sets}
    assert counts == {int(round(integral(est.upper.density))) + int(round(integral(est.lower.density)))}
    a, b = sets[0][1], sets[1][1]
    assert not np.allclose(a.length, b.length)
    assert abs(np.median(a.length) - np.median(b.length)) < 0.5
