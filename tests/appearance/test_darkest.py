"""The diffuse model's final albedo: highlights dropped, noise not turned into a dark bias."""

import numpy as np

from lashgen.appearance.fit import darkest_views_albedo


def test_darkest_views_drop_highlights_and_average_noise():
    rng = np.random.default_rng(3)
    views, n = 12, 200
    true = rng.uniform(0.05, 0.3, (n, 1, 1)) * np.ones((n, 6, 3))
    fitted = true[None] + rng.normal(0, 0.02, (views, n, 6, 3))
    fitted[:4] += 0.2  # four views with a highlight on every lash
    seen = np.ones((views, n), bool)
    est = darkest_views_albedo(fitted, seen)
    err = est.mean(axis=(1, 2)) - true.mean(axis=(1, 2))
    assert abs(np.median(err)) < 0.015  # no highlight, little selection bias
    per_cp_min = np.where(seen[:, :, None, None], fitted, np.inf).min(axis=0)
    assert abs(np.median(per_cp_min.mean(axis=(1, 2)) - true.mean(axis=(1, 2)))) > 2 * abs(np.median(err))


def test_lashes_no_view_sees_keep_the_default():
    fitted = np.full((3, 2, 6, 3), 0.05)
    seen = np.array([[True, False]] * 3)
    est = darkest_views_albedo(fitted, seen, default=0.1)
    assert np.allclose(est[0], 0.05) and np.allclose(est[1], 0.1)
