"""Per-lash fit of the arc model (lashgen/estimate/lashfit.py): closest points on arcs, the
closed-form start, recovery of each lash's own parameters from clean and defective
strands, appearance profiles and speed.

Tolerances below are those measured by tools/bench_fit_model.py (docs/fit-model.md) with
some margin; parameters are compared on lashes away from the lid corners (see
conftest.interior), geometry on all.
"""

import time

import numpy as np
import pytest

from lashgen.errors import LashgenError
from lashgen.eye import Morphology, build_eye_region
from lashgen.estimate.lashfit import (along_lash_profiles, arc_noise, closest_arc_length, fit_lashes, fit_strands,
                                 initial_shape, model_frames, project_shape)
from lashgen.estimate.prepare import prepare_strands
from lashgen.estimate.synthetic import arc_points, defective_strands
from lashgen.model import Strands, sample_lashes
from lashgen.model.lash import arc_yz, lash_curves

from .conftest import angle_diff, interior


def fit_of(strands, eye, **kw):
    return fit_lashes(prepare_strands(strands, eye), eye, **kw)


def curve_rms(fit, lashes, eye, length=None):
    """RMS distance (mm) of each true lash (up to ``length``) to its fitted arc (exact
    closest points, frame independent)."""
    truth = lashes.subset(fit.index)
    length = truth.length if length is None else length[fit.index]
    pts, _ = arc_points(truth, np.zeros(len(truth)), length, 32)
    roots, frames = np.empty((len(fit), 3)), np.empty((len(fit), 3, 3))
    for i, lid in enumerate(("upper", "lower")):
        sel = fit.eyelid == i
        roots[sel], frames[sel] = eye.implantation_area(lid).lookup(fit.u[sel], fit.v[sel])
    m = model_frames(frames, fit.yaw, fit.pitch, fit.roll)
    q = np.matmul(pts - roots[:, None], m)
    k = np.radians(fit.curvature)
    y, z = arc_yz(closest_arc_length(q, k, fit.length), k[:, None])
    return np.sqrt((q[..., 0] ** 2 + (q[..., 1] - y) ** 2 + (q[..., 2] - z) ** 2).mean(axis=1))


def root_uv(lashes, eye):
    """(u, v) where each lash's root actually is: its sampled (u, v) clamped onto the
    implantation area (they differ where v exceeds a narrow lid corner)."""
    uv = np.empty((len(lashes), 2))
    for code, lid in enumerate(("upper", "lower")):
        sel = lashes.eyelid == code
        if sel.any():
            uv[sel] = eye.implantation_area(lid).lookup(lashes.u[sel], lashes.v[sel], return_uv=True)[2]
    return uv


def errors(fit, lashes, length=None, eye=None):
    from lashgen.eye import default_eye

    t = lashes.subset(fit.index)
    uv = root_uv(t, default_eye() if eye is None else eye)
    length = t.length if length is None else length[fit.index]
    return {"u": fit.u - uv[:, 0], "v": fit.v - uv[:, 1], "length": (fit.length - length) / length,
            "curvature": fit.curvature - t.curvature, "yaw": angle_diff(fit.yaw, t.yaw),
            "pitch": angle_diff(fit.pitch, t.pitch), "roll": angle_diff(fit.roll, t.roll),
            "turn": np.abs(t.curvature * t.length)}


def test_closest_arc_length_matches_brute_force():
    rng = np.random.default_rng(0)
    n = 40
    k = np.radians(rng.uniform(-20, 20, n))
    k[:4] = 0.0  # straight lashes too
    length = rng.uniform(3, 10, n)
    s_dense = np.linspace(0, 1, 20001)[None, :] * length[:, None]
    y, z = arc_yz(s_dense, k[:, None])
    q = rng.normal(0, 1.5, (n, 7, 3)) + np.stack([np.zeros((n, 7)), *arc_yz(rng.uniform(0, 1, (n, 7)) * length[:, None],
                                                                           k[:, None])], axis=-1)
    s = closest_arc_length(q, k, length)
    d_dense = (q[..., :1] ** 2 + (q[..., 1:2] - y[:, None]) ** 2 + (q[..., 2:3] - z[:, None]) ** 2)
    ys, zs = arc_yz(s, k[:, None])
    d_ours = q[..., 0] ** 2 + (q[..., 1] - ys) ** 2 + (q[..., 2] - zs) ** 2
    # the closed form is at least as close as the best of 20001 samples (up to their spacing)
    assert (d_ours <= d_dense.min(axis=2) + 1e-6).all()


def test_roll_outside_half_turn_becomes_the_same_arc():
    length, k, yaw, pitch, roll = (np.array([7.0, 7.0]), np.array([6.0, -4.0]), np.array([5.0, -3.0]),
                                   np.array([10.0, 2.0]), np.array([150.0, -120.0]))
    out = project_shape(length, k, yaw, pitch, roll)
    assert (np.abs(out[4]) <= 90).all() and np.allclose(out[1], -k)
    frames = np.repeat(np.eye(3)[None], 2, axis=0)
    a, _ = lash_curves(np.zeros((2, 3)), frames, length, k, yaw, pitch, roll)
    b, _ = lash_curves(np.zeros((2, 3)), frames, *out)
    assert np.allclose(a, b, atol=1e-12)


def test_closed_form_start_is_exact_on_clean_arcs(eye, lashes):
    strands = Strands.from_lashset(lashes, samples=16, appearance=False)
    prepared = prepare_strands(strands, eye)
    start = initial_shape(prepared.points, lashes.frames)  # frames at the true roots
    for name, value in zip(("length", "curvature", "yaw", "pitch", "roll"), start):
        assert np.allclose(value, getattr(lashes, name), atol=1e-8), name
    assert np.allclose(arc_noise(prepared.points, prepared.weight), 0.0, atol=1e-9)


def test_clean_strands_give_back_every_lash(eye, lashes):
    fit = fit_of(Strands.from_lashset(lashes, samples=16), eye)
    e = errors(fit, lashes)
    assert len(fit) == len(lashes) and fit.converged.all()
    # targets of the issue: length within 2 %, angles within 2 deg; measured ~1e-13
    assert np.abs(e["length"]).max() < 1e-6
    for name in ("yaw", "pitch", "roll"):
        assert np.abs(e[name]).max() < 1e-4, name
    assert np.abs(e["curvature"]).max() < 1e-4
    assert np.abs(e["u"]).max() < 1e-6 and np.abs(e["v"]).max() < 1e-5  # root on the skin
    assert fit.rms.max() < 1e-5


def test_noisy_strands(eye, lashes):
    """0.05 mm Gaussian noise on every coordinate (measured: length 0.8 % / 2.7 %, yaw
    1.0 / 3.2 deg, pitch 0.6 / 1.9 deg median / 95th percentile)."""
    strands, _ = defective_strands(lashes, 7, noise=0.05)
    fit = fit_of(strands, eye)
    inner = interior(lashes, fit.index)
    e = {k: np.abs(v[inner]) for k, v in errors(fit, lashes).items()}
    assert np.median(e["length"]) < 0.015 and np.percentile(e["length"], 95) < 0.05
    assert np.median(e["curvature"]) < 0.4 and np.percentile(e["curvature"], 95) < 1.5
    for name, med, p95 in (("yaw", 1.6, 5.0), ("pitch", 1.0, 3.0)):
        assert np.median(e[name]) < med and np.percentile(e[name], 95) < p95, name
    curled = e["turn"] >= 20.0  # roll is only defined by a visible curl
    assert np.median(e["roll"][curled]) < 3.0 and np.percentile(e["roll"][curled], 95) < 12.0
    assert np.median(e["u"]) * 32 < 0.05 and np.median(e["v"]) < 0.07
    # the residual is the noise (2 of 3 coordinates lie across the lash: 0.05 sqrt 2)
    assert np.median(fit.rms) == pytest.approx(0.05 * np.sqrt(2), rel=0.25)
    assert np.percentile(curve_rms(fit, lashes, eye), 95) < 0.06  # all lashes, corners too


@pytest.mark.parametrize("mode", ["cut", "shift"])
def test_gap_between_root_and_skin(eye, lashes, mode):
    """A 0.3 mm gap: the root part missing ('cut': the lash is recovered whole), or the
    strand moved 0.3 mm along its initial direction ('shift': the fitted lash reaches the
    skin, so it is ~0.3 mm longer and pitched ~2 deg down to meet the strand)."""
    strands, length = defective_strands(lashes, 0, gap=0.3, gap_mode=mode)
    fit = fit_of(strands, eye)
    inner = interior(lashes, fit.index)
    e = {k: np.abs(v[inner]) for k, v in errors(fit, lashes).items()}
    assert (fit.root_gap > 0.02).mean() > 0.5
    if mode == "cut":
        assert np.percentile(e["length"], 95) < 0.005 and np.percentile(e["pitch"], 95) < 0.1
        assert np.percentile(e["v"], 95) < 0.01
        assert np.percentile(curve_rms(fit, lashes, eye), 95) < 0.005
    else:
        ref = (length[fit.index] + 0.3)[inner]
        longer = (fit.length[inner] - ref) / ref
        assert np.percentile(np.abs(longer), 95) < 0.02
        assert np.median(e["pitch"]) < 3.0 and np.percentile(e["pitch"], 95) < 5.0
        assert np.percentile(e["yaw"], 95) < 1.0 and np.percentile(e["curvature"], 95) < 0.1
        assert np.percentile(e["v"], 95) < 0.1


def test_tips_cut_short(eye, lashes):
    """A strand cut 30 % short is the lash it shows: its length is what is left."""
    strands, length = defective_strands(lashes, 0, cut=0.3)
    fit = fit_of(strands, eye)
    e = errors(fit, lashes, length)
    assert np.abs(e["length"]).max() < 1e-6
    for name in ("yaw", "pitch", "roll", "curvature"):
        assert np.abs(e[name]).max() < 1e-4, name


def test_all_defects_at_once(eye, lashes):
    strands, length = defective_strands(lashes, 3, noise=0.05, gap=0.3, cut=0.2, reverse=True)
    fit = fit_of(strands, eye)
    assert fit.flipped.sum() == len(lashes) // 2
    inner = interior(lashes, fit.index)
    e = {k: np.abs(v[inner]) for k, v in errors(fit, lashes, length).items()}
    assert np.median(e["length"]) < 0.03 and np.percentile(e["length"], 95) < 0.08
    assert np.median(e["yaw"]) < 2.0 and np.percentile(e["yaw"], 95) < 6.5
    assert np.median(e["pitch"]) < 1.5 and np.percentile(e["pitch"], 95) < 5.0


def test_mirrored_right_eye(lashes, params):
    eye = build_eye_region(Morphology(side="right", fissure_width=29.0, canthal_tilt=7.0))
    right = sample_lashes(params, eye, 5)
    fit = fit_of(Strands.from_lashset(right, samples=16), eye)
    e = errors(fit, right, eye=eye)
    for name in ("length", "curvature", "yaw", "pitch", "roll"):
        assert np.abs(e[name]).max() < 1e-4, name


def test_along_lash_profiles_from_radii(eye, lashes):
    fit = fit_of(Strands.from_lashset(lashes, samples=16), eye)
    assert np.abs(fit.thickness - lashes.thickness).max() < 2e-4  # mm; radii ~0.03
    assert np.abs(fit.albedo - lashes.albedo).max() < 2e-3
    assert np.abs(fit.melanin - lashes.melanin).max() < 0.05
    bare = fit_of(Strands.from_lashset(lashes, samples=16, appearance=False), eye)
    assert bare.thickness is None and bare.albedo is None


def test_along_lash_profiles_fill_nan_rows():
    frac = np.tile(np.linspace(0, 1, 11), (3, 1))
    values = np.stack([np.full(11, 2.0), np.linspace(1, 0, 11), np.full(11, np.nan)])
    out = along_lash_profiles(frac, values)
    assert np.allclose(out[0], 2.0, atol=1e-6) and np.allclose(out[1], np.linspace(1, 0, 6), atol=1e-6)
    assert np.isnan(out[2]).all()


def test_every_strand_far_from_the_eye_is_one_clear_error(eye, lashes):
    st = Strands.from_lashset(lashes.subset(np.arange(4)), samples=8, appearance=False)
    for s in st.lashes:
        s.points = s.points * 1000.0  # metres read as mm, say
    with pytest.raises(LashgenError) as err:
        fit_strands(st, eye, source="far.json")
    msg = str(err.value)
    assert msg.startswith("far.json: none of the 4 strands") and "\n" not in msg


def test_speed_of_a_default_set(eye, lashes):
    strands, _ = defective_strands(lashes, 1, noise=0.05)
    t = time.perf_counter()
    fit = fit_of(strands, eye)
    dt = time.perf_counter() - t
    assert len(fit) == len(lashes) > 200
    assert dt < 1.0  # the budget for ~215 strands; measured ~0.15 s on one core
    assert fit.converged.mean() > 0.9


def test_standard_errors_are_calibrated(eye, params):
    """theta_sd: the spread of (fitted - true) / sd is ~1 on noisy strands (measured
    0.98-1.14 over 6 sets); clean strands have ~0 errors."""
    z = []
    for seed in range(3):
        lashes = sample_lashes(params, eye, 20 + seed)
        fit = fit_of(defective_strands(lashes, seed, noise=0.05)[0], eye)
        e = np.stack(list(errors(fit, lashes).values())[:7], axis=1)
        e[:, 2] *= lashes.length[fit.index]  # back to mm
        z.append((e / fit.theta_sd)[interior(lashes, fit.index)])
    z = np.concatenate(z)
    assert np.allclose(z.std(axis=0), 1.0, atol=0.25), z.std(axis=0)
    clean = fit_of(Strands.from_lashset(sample_lashes(params, eye, 20)), eye)
    assert np.nanmax(clean.theta_sd[:, 2:6]) < 1e-4
