"""More samples in the noisiest pixels: unbiased, only where asked, reproducible, one kernel."""

import numpy as np
import pytest

from lashgen.errors import LashgenError
from lashgen.render.labels import label_pass
from lashgen.render.extra_samples import (REFRACTIVE_SHAPES, add_samples, extra_sample_counts, lash_pixels,
                                         pixels_through, trace_pixels)


@pytest.fixture(scope="module")
def lash_px(mi, small_scene):
    scene, info, cam = small_scene
    alpha = label_pass(mi, scene, info, cam, subsamples=16).alpha
    px = lash_pixels(alpha, 0.05)
    assert 100 < len(px) < alpha.size / 2
    return px


def test_extra_samples_agree_with_the_renderers_own_pixels(mi, small_scene, lash_px):
    """The mean of 64 traced samples in a lash pixel is an estimate of the same pixel value as
    Mitsuba's own render: against a 64-spp render, it differs no more than a second 64-spp
    render with another seed does, and without bias."""
    scene = small_scene[0]
    a = np.asarray(mi.render(scene, spp=64, seed=1)).reshape(-1, 3)[lash_px]
    b = np.asarray(mi.render(scene, spp=64, seed=2)).reshape(-1, 3)[lash_px]
    sums, counts = trace_pixels(mi, scene, lash_px, 64, seed=3)
    assert (counts >= 60).all()
    ours = sums / counts[:, None]
    spread = np.sqrt(np.mean((b - a) ** 2))
    assert np.sqrt(np.mean((ours - a) ** 2)) < 1.25 * spread
    # a bias would show in the mean difference over the ~1000 pixels, far above its noise
    diff = (ours - a).mean(axis=1)
    assert abs(diff.mean()) < 4 * diff.std() / np.sqrt(len(diff))
    assert abs(diff.mean()) < 0.02 * a.mean()


def test_only_the_given_pixels_change_and_the_mean_is_weighted_by_samples(mi, small_scene, lash_px):
    scene = small_scene[0]
    base = np.asarray(mi.render(scene, spp=4, seed=1), dtype=np.float32)
    out = add_samples(mi, scene, base, 4, [(lash_px, 16)], seed=5)
    changed = np.zeros(base.shape[:2], bool).ravel()
    changed[lash_px] = True
    flat_in, flat_out = base.reshape(-1, 3), out.reshape(-1, 3)
    assert np.array_equal(flat_in[~changed], flat_out[~changed])
    sums, counts = trace_pixels(mi, scene, lash_px, 16, seed=5)  # the same seed: the same samples
    np.testing.assert_allclose(flat_out[lash_px], (4 * flat_in[lash_px] + sums) / (4 + counts)[:, None],
                               rtol=1e-5, atol=1e-7)
    # the input is not modified, and no samples leave it as it is
    assert not np.array_equal(flat_in[lash_px], flat_out[lash_px])
    assert np.array_equal(add_samples(mi, scene, base, 4, [(lash_px, 0)], seed=5), base)


def test_a_seed_gives_the_same_samples_and_another_seed_others(mi, small_scene, lash_px):
    scene = small_scene[0]
    one, _ = trace_pixels(mi, scene, lash_px[:200], 4, seed=7)
    again, _ = trace_pixels(mi, scene, lash_px[:200], 4, seed=7)
    other, _ = trace_pixels(mi, scene, lash_px[:200], 4, seed=8)
    assert np.array_equal(one, again)
    assert not np.allclose(one, other)


def test_chunks_give_the_pixels_their_own_samples(mi, small_scene, lash_px):
    """Split into launches of 64 rays, every pixel still gets its 16 samples."""
    scene = small_scene[0]
    _, counts = trace_pixels(mi, scene, lash_px[:50], 16, seed=7, chunk_rays=64)
    assert counts.shape == (50,) and (counts >= 15).all()


def test_a_sample_count_that_is_no_square_is_refused(mi, small_scene, lash_px):
    with pytest.raises(LashgenError, match=r"image.lash_spp / image.eye_spp: 10 must be a square number"):
        trace_pixels(mi, small_scene[0], lash_px, 10, seed=0)


def test_every_pixel_count_and_seed_runs_one_compiled_kernel(mi, small_scene, lash_px):
    """The extra samples of another sample (another count of pixels, another seed, another
    sample count) run the path tracer compiled for the first: nothing that differs between
    samples is compiled in (a path-tracing kernel takes ~1.5 s to compile, ~10 % of a sample)."""
    import drjit as dr

    scene = small_scene[0]

    def largest_kernel(pixels, seed, spp):
        dr.kernel_history()  # clear it
        trace_pixels(mi, scene, pixels, spp, seed=seed)
        jit = [k for k in dr.kernel_history() if k["type"] == dr.KernelType.JIT]
        return max(jit, key=lambda k: k["operation_count"])

    dr.set_flag(dr.JitFlag.KernelHistory, True)
    try:
        k1 = largest_kernel(lash_px[:300], 1, 4)
        k2 = largest_kernel(lash_px[:217], 2, 9)
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, False)
    assert k1["operation_count"] > 1000 and k1["hash"] == k2["hash"] and k2["cache_hit"]


def test_the_pixels_seen_through_the_cornea_are_the_iris_and_pupil(mi, small_scene):
    """The default eye is open: the pixels whose rays first hit the cornea form one compact
    patch (the iris, a few % of the view), inside the eye and disjoint from most lash pixels."""
    scene, info, cam = small_scene
    px = pixels_through(mi, scene, REFRACTIVE_SHAPES, seed=0)
    assert 0.005 * cam.width * cam.height < len(px) < 0.3 * cam.width * cam.height
    ys, xs = np.divmod(px, cam.width)
    assert 0.2 * cam.width < xs.mean() < 0.8 * cam.width
    # and the same cast of a shape the scene lacks finds nothing
    assert len(pixels_through(mi, scene, ("no_such_shape",), seed=0)) == 0
    # the cornea alone, with other rays: mostly the same pixels (other rays differ at the edges)
    cornea = pixels_through(mi, scene, ("eye_cornea",), seed=1)
    assert len(cornea) > 0.5 * len(px) and len(np.intersect1d(px, cornea)) > 0.9 * len(cornea)


def test_a_pixel_asked_for_by_two_groups_gets_the_larger_count():
    groups = extra_sample_counts(10, [(np.array([1, 2, 3]), 16), (np.array([3, 4]), 49), (np.array([5]), 0)])
    assert [(p.tolist(), s) for p, s in groups] == [([1, 2], 16), ([3, 4], 49)]
    assert extra_sample_counts(10, [(np.array([], np.int64), 16)]) == []
