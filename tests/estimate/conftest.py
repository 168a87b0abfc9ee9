"""Shared fixtures of the model-fitting tests: the default eye and person, and a few
sampled lash sets (built once per session; the fit and estimation are fast)."""

import numpy as np
import pytest

from lashgen.eye import default_eye
from lashgen.model import default_params, default_prior, sample_lashes


@pytest.fixture(scope="session")
def eye():
    return default_eye()


@pytest.fixture(scope="session")
def params():
    return default_params()


@pytest.fixture(scope="session")
def lashes(eye, params):
    """The default person's lash set, seed 0 (~215 lashes)."""
    return sample_lashes(params, eye, 0)


@pytest.fixture(scope="session")
def people():
    """The default person and two random ones (section 4.3 needs more than the average)."""
    prior = default_prior()
    return [default_params(), prior.random_person(11), prior.random_person(12)]


def interior(lashes, index=None):
    """Lashes away from the lid corners (u in (0.03, 0.97)): the model's base frames flip
    in the outer ~2 % of u (see docs/fit-model.md), so parameters there are compared by
    geometry only."""
    u = lashes.u if index is None else lashes.u[index]
    return (u > 0.03) & (u < 0.97)


def angle_diff(a, b):
    return (np.asarray(a) - np.asarray(b) + 180.0) % 360.0 - 180.0
