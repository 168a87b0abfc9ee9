import numpy as np
import pytest
from scipy import integrate

from lashgen.model import profiles


def test_evaluate_hits_control_points_and_is_linear_between():
    c = np.array([0.0, 1.0, 4.0, 9.0, 16.0, 25.0])
    assert np.allclose(profiles.evaluate(c, profiles.KNOTS), c)
    assert profiles.evaluate(c, np.array([0.1]))[0] == pytest.approx(0.5)
    assert profiles.evaluate(c, np.array([-1.0, 2.0])).tolist() == [0.0, 25.0]


def test_integral_is_exact_for_piecewise_linear():
    c = np.array([1.0, 3.0, 2.0, 5.0, 0.0, 4.0])
    ref, _ = integrate.quad(lambda x: profiles.evaluate(c, np.array([x]))[0], 0, 1, points=profiles.KNOTS, limit=200)
    assert profiles.integral(c) == pytest.approx(ref, rel=1e-10)


def test_inverse_cdf_inverts_the_density_cdf():
    d = np.array([0.2, 1.0, 3.0, 0.0, 2.0, 0.5])
    x = np.linspace(0, 1, 4001)
    pdf = profiles.evaluate(d, x)
    cdf = np.concatenate([[0], np.cumsum((pdf[1:] + pdf[:-1]) / 2 * np.diff(x))])
    cdf /= cdf[-1]
    q = np.linspace(0.001, 0.999, 300)
    assert np.allclose(profiles.inverse_cdf(d, q), np.interp(q, cdf, x), atol=2e-4)


def test_fit_control_points_recovers_a_profile():
    rng = np.random.default_rng(1)
    c = np.array([2.0, 4.0, 3.0, 5.0, 6.0, 1.0])
    x = rng.random(3000)
    y = profiles.evaluate(c, x) + rng.normal(0, 0.1, len(x))
    assert np.allclose(profiles.fit_control_points(x, y), c, atol=0.03)
