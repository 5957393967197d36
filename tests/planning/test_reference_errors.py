"""planning.reference_errors: err_mean_reference against scikit-learn's GP means, its laws
(zero at the reference, symmetric, linear in the readings), the signed biases, the centralised
GP."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel

from rmipp.planning.gp import Hyperparameters, condition, fit_hyperparameters
from rmipp.planning.reference_errors import (
    centralised_gp,
    err_mean_reference,
    hyperparameter_bias,
)


def _data(seed: int = 0, k: int = 40):
    rng = np.random.default_rng(seed)
    x = rng.uniform(0, 10, (k, 2))
    y = np.sin(x[:, 0]) + np.cos(0.7 * x[:, 1]) + 0.05 * rng.standard_normal(k)
    cells = np.stack(np.meshgrid(np.arange(10) + 0.5, np.arange(10) + 0.5), -1).reshape(-1, 2)
    return x, y, cells


def _sklearn_mean(x, y, signal, length, noise, cells):
    kernel = ConstantKernel(signal**2, "fixed") * RBF(length, "fixed")
    gp = GaussianProcessRegressor(kernel, alpha=noise**2, optimizer=None, normalize_y=False)
    return gp.fit(x, y).predict(cells)


def test_zero_when_the_robots_hyperparameters_are_the_reference():
    x, y, cells = _data()
    hyper = Hyperparameters(1.2, 2.5, 0.1)
    assert err_mean_reference(x, y, hyper, 1.2, 2.5, cells) == 0.0


@pytest.mark.parametrize(("robot", "ref"), [((1.0, 2.0), (1.3, 3.5)), ((0.6, 4.0), (1.5, 1.0))])
def test_matches_scikit_learn(robot, ref):
    x, y, cells = _data(1)
    noise = 0.1
    expected = np.mean(np.abs(_sklearn_mean(x, y, *robot, noise, cells)
                              - _sklearn_mean(x, y, *ref, noise, cells)))
    got = err_mean_reference(x, y, Hyperparameters(*robot, noise), *ref, cells)
    assert got == pytest.approx(expected, rel=1e-8)
    assert got > 0


@settings(max_examples=30, deadline=None)
@given(st.floats(0.3, 2.0), st.floats(0.5, 5.0), st.floats(0.3, 2.0), st.floats(0.5, 5.0),
       st.floats(-3.0, 3.0).filter(lambda c: abs(c) > 1e-3))
def test_symmetric_and_linear_in_the_readings(s1, l1, s2, l2, c):
    x, y, cells = _data(2, 25)
    a = err_mean_reference(x, y, Hyperparameters(s1, l1, 0.1), s2, l2, cells)
    b = err_mean_reference(x, y, Hyperparameters(s2, l2, 0.1), s1, l1, cells)
    assert a == pytest.approx(b, rel=1e-9, abs=1e-12)
    scaled = err_mean_reference(x, c * y, Hyperparameters(s1, l1, 0.1), s2, l2, cells)
    assert scaled == pytest.approx(abs(c) * a, rel=1e-7, abs=1e-12)


def test_the_noise_is_the_robots_own():
    x, y, cells = _data(3)
    hyper = Hyperparameters(1.0, 2.0, 0.3)
    expected = np.mean(np.abs(condition(x, y, hyper).mean(cells)
                              - condition(x, y, Hyperparameters(1.4, 3.0, 0.3)).mean(cells)))
    assert err_mean_reference(x, y, hyper, 1.4, 3.0, cells) == pytest.approx(expected)


def test_biases_are_signed():
    h = Hyperparameters(0.8, 4.5, 0.1)
    assert hyperparameter_bias(h, 1.0, 3.0) == pytest.approx((-0.2, 1.5))
    signal, length = hyperparameter_bias(h, 0.5, 5.0)
    assert signal > 0
    assert length < 0


def test_the_centralised_gp_is_the_fit_of_the_pooled_readings():
    x, y, cells = _data(4, 60)
    start = Hyperparameters(1.0, 3.0, 0.1)
    posterior, hyper = centralised_gp(x, y, start, fit_noise=False,
                                      rng=np.random.default_rng(0))
    ref = fit_hyperparameters(x, y, initial=start, restarts=0, fit_noise=False,
                              seed=np.random.default_rng(0))
    assert hyper == ref.hyper
    np.testing.assert_array_equal(posterior.mean(cells), condition(x, y, ref.hyper).mean(cells))
    # the fit raises the likelihood above the start's
    assert posterior.log_marginal_likelihood() >= condition(x, y, start).log_marginal_likelihood()
