"""Model applications (section 5.3): resampling and transfer to another eye."""

import numpy as np

from lashgen.eye import Morphology, build_eye_region, default_eye
from lashgen.model import default_params, place_on_eye, sample_lashes


def test_transfer_keeps_parameters_and_moves_roots_onto_the_new_eye():
    a = default_eye()
    b = build_eye_region(Morphology(fissure_width=24.0, fissure_height=8.5, canthal_tilt=9.0, side="right"))
    lashes = sample_lashes(default_params(), a, 2)
    moved = place_on_eye(lashes, b)
    for f in ("u", "v", "length", "curvature", "yaw", "pitch", "roll", "thickness", "albedo"):
        assert np.allclose(getattr(moved, f), getattr(lashes, f)), f
    for lid in ("upper", "lower"):
        sel = moved.lid_mask(lid)
        _, _, dist = b.implantation_area(lid).closest(moved.roots[sel])
        assert dist.max() < 1e-9  # on the new eye's implantation surface
    assert np.abs(moved.roots - lashes.roots).max() > 2.0  # and not where they were
    # the shape relative to the local frame is unchanged (lash geometry follows the eye)
    pa, _ = lashes.curves(8)
    pb, _ = moved.curves(8)
    la = np.einsum("nji,nsj->nsi", lashes.frames, pa - lashes.roots[:, None])
    lb = np.einsum("nji,nsj->nsi", moved.frames, pb - moved.roots[:, None])
    assert np.allclose(la, lb, atol=1e-9)


def test_transfer_equals_sampling_on_the_new_eye_with_the_same_seed():
    b = build_eye_region(Morphology(fissure_width=29.0))
    direct = sample_lashes(default_params(), b, 9)
    moved = place_on_eye(sample_lashes(default_params(), default_eye(), 9), b)
    assert np.allclose(direct.roots, moved.roots) and np.allclose(direct.frames, moved.frames)


def test_resampling_keeps_the_look_but_not_the_lashes():
    p = default_params()
    sets = [sample_lashes(p, None, s) for s in range(6)]
    means = np.array([s.length[s.lid_mask("upper")].mean() for s in sets])
    assert means.std() < 0.1  # same look: the mean upper length varies by < 0.1 mm
    assert len({round(float(s.roots[0, 0]), 6) for s in sets}) == 6  # different lashes
