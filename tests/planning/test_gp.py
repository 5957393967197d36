"""Tests of planning.gp against independent oracles.

Oracles: a brute-force kernel loop, numpy.linalg.solve / slogdet references for the posterior and
the likelihood, central finite differences for the gradient, scikit-learn's
GaussianProcessRegressor for the likelihood and the fitted optimum, and recovery of known
hyperparameters from GP samples.
"""

from __future__ import annotations

import logging
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmipp.planning.gp import (
    DEFAULT_BOUNDS,
    FitResult,
    Hyperparameters,
    condition,
    fit_hyperparameters,
    log_marginal_likelihood,
    se_kernel,
)


def sample_field(seed: int, n: int, hyper: Hyperparameters, side: float = 20.0):
    """n noisy readings of a zero-mean SE GP at uniform points of a side x side square."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(0.0, side, size=(n, 2))
    d2 = ((x[:, None, :] - x[None, :, :]) ** 2).sum(-1)
    k = hyper.signal**2 * np.exp(-d2 / (2 * hyper.length**2)) + hyper.noise**2 * np.eye(n)
    y = np.linalg.cholesky(k) @ rng.standard_normal(n)
    return x, y


def dense_reference(x, y, xs, hyper):
    """Posterior by explicit dense solves (paper eqs. 1-2), the textbook form."""
    def kern(a, b):
        d2 = ((a[:, None, :] - b[None, :, :]) ** 2).sum(-1)
        return hyper.signal**2 * np.exp(-d2 / (2 * hyper.length**2))

    kaa = kern(x, x) + hyper.noise**2 * np.eye(len(x))
    ksa = kern(xs, x)
    mean = ksa @ np.linalg.solve(kaa, y)
    cov = kern(xs, xs) - ksa @ np.linalg.solve(kaa, ksa.T)
    return mean, cov


# --------------------------------------------------------------------------- Hyperparameters


@pytest.mark.parametrize("field", ["signal", "length", "noise"])
@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, math.inf, "abc"])
def test_hyperparameters_reject_bad_values(field, bad):
    values = {"signal": 1.0, "length": 2.0, "noise": 0.1, field: bad}
    with pytest.raises(ValueError, match=rf"Hyperparameters\.{field}=.*positive finite"):
        Hyperparameters(**values)


def test_hyperparameters_helpers():
    h = Hyperparameters(2.0, 3.0, 0.05)
    np.testing.assert_array_equal(h.as_array(), [2.0, 3.0, 0.05])
    assert Hyperparameters.from_array(h.as_array()) == h
    assert h.replace(length=4.0) == Hyperparameters(2.0, 4.0, 0.05)
    with pytest.raises(ValueError, match="length"):
        h.replace(length=-1.0)
    with pytest.raises(ValueError, match=r"expected \(3,\)"):
        Hyperparameters.from_array([1.0, 2.0])
    assert Hyperparameters(1, 2).noise > 0


# --------------------------------------------------------------------------- kernel


def test_se_kernel_matches_loop():
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(7, 2)) * 3, rng.normal(size=(5, 2)) * 3
    k = se_kernel(a, b, 1.7, 2.3)
    ref = np.array(
        [[1.7**2 * math.exp(-np.sum((u - v) ** 2) / (2 * 2.3**2)) for v in b] for u in a]
    )
    np.testing.assert_allclose(k, ref, rtol=1e-13)
    kaa = se_kernel(a, None, 1.7, 2.3)
    np.testing.assert_array_equal(kaa, kaa.T)
    np.testing.assert_array_equal(np.diag(kaa), np.full(7, 1.7**2))
    assert np.all(np.linalg.eigvalsh(kaa) > -1e-12)


def test_se_kernel_validates():
    with pytest.raises(ValueError, match=r"shape \(3,\).*\(k, 2\)"):
        se_kernel(np.zeros(3), np.zeros((2, 2)), 1.0, 1.0)
    with pytest.raises(ValueError, match="columns"):
        se_kernel(np.zeros((2, 2)), np.zeros((2, 3)), 1.0, 1.0)
    with pytest.raises(ValueError, match="length=0"):
        se_kernel(np.zeros((2, 2)), None, 1.0, 0.0)
    assert se_kernel(np.zeros((0, 2)), np.zeros((3, 2)), 1.0, 1.0).shape == (0, 3)


# --------------------------------------------------------------------------- posterior


def test_posterior_interpolates_noiseless_data():
    rng = np.random.default_rng(1)
    x = rng.uniform(0, 10, size=(25, 2))
    y = np.sin(x[:, 0]) + np.cos(0.5 * x[:, 1])
    post = condition(x, y, Hyperparameters(1.0, 1.5, 1e-6))
    np.testing.assert_allclose(post.mean(x), y, atol=1e-6)
    np.testing.assert_allclose(post.variance(x), 0.0, atol=1e-8)


def test_posterior_equals_dense_solve_reference():
    rng = np.random.default_rng(2)
    hyper = Hyperparameters(1.3, 2.2, 0.2)
    x = rng.uniform(0, 10, size=(40, 2))
    y = rng.normal(size=40)
    xs = rng.uniform(-2, 12, size=(15, 2))
    mean_ref, cov_ref = dense_reference(x, y, xs, hyper)
    post = condition(x, y, hyper)
    np.testing.assert_allclose(post.mean(xs), mean_ref, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(post.variance(xs), np.diag(cov_ref), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(post.covariance(xs), cov_ref, rtol=1e-9, atol=1e-12)
    mean, var = post.predict(xs)
    np.testing.assert_allclose(mean, mean_ref, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(var, np.diag(cov_ref), rtol=1e-9, atol=1e-12)
    _, var_noisy = post.predict(xs, include_noise=True)
    np.testing.assert_allclose(var_noisy - var, hyper.noise**2, rtol=1e-12)
    np.testing.assert_allclose(post.predict(xs, return_var=False), mean_ref, rtol=1e-10)


def test_empty_data_gives_prior():
    hyper = Hyperparameters(2.0, 1.0, 0.1)
    post = condition(np.zeros((0, 2)), [], hyper)
    xs = np.array([[0.0, 0.0], [1.0, 0.0]])
    np.testing.assert_array_equal(post.mean(xs), 0.0)
    np.testing.assert_array_equal(post.variance(xs), 4.0)
    np.testing.assert_allclose(post.covariance(xs), se_kernel(xs, None, 2.0, 1.0))
    assert post.log_marginal_likelihood() == 0.0


def test_duplicate_points_with_tiny_noise_are_handled_by_jitter():
    x = np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 1.0]])
    post = condition(x, [1.0, 1.0, 0.5], Hyperparameters(1.0, 50.0, 1e-9))
    assert np.all(np.isfinite(post.predict(np.array([[0.5, 0.5]]))[0]))
    assert post.jitter >= 0.0


def test_condition_validates():
    with pytest.raises(ValueError, match="3 values for 2 points"):
        condition(np.zeros((2, 2)), [1.0, 2.0, 3.0], Hyperparameters(1, 1))
    with pytest.raises(ValueError, match="NaN or infinite"):
        condition(np.zeros((2, 2)), [1.0, math.nan], Hyperparameters(1, 1))
    post = condition(np.array([[0.0, 0.0], [1.0, 0.0]]), [1.0, 2.0], Hyperparameters(1, 1))
    with pytest.raises(ValueError, match="columns"):
        post.mean(np.zeros((1, 3)))


# --------------------------------------------------------------------------- likelihood


def test_log_marginal_likelihood_equals_dense_formula():
    x, y = sample_field(3, 50, Hyperparameters(1.0, 2.0, 0.1), side=10.0)
    hyper = Hyperparameters(0.8, 1.5, 0.2)
    d2 = ((x[:, None] - x[None]) ** 2).sum(-1)
    k = 0.8**2 * np.exp(-d2 / (2 * 1.5**2)) + 0.04 * np.eye(50)
    _, logdet = np.linalg.slogdet(k)
    ref = -0.5 * y @ np.linalg.solve(k, y) - 0.5 * logdet - 25 * math.log(2 * math.pi)
    assert log_marginal_likelihood(x, y, hyper) == pytest.approx(ref, abs=1e-9)
    assert condition(x, y, hyper).log_marginal_likelihood() == pytest.approx(ref, abs=1e-9)


@pytest.mark.parametrize(
    ("s", "length", "noise"), [(2.0, 3.0, 0.05), (0.5, 1.0, 0.3), (5.0, 8.0, 0.5)]
)
def test_log_marginal_likelihood_matches_sklearn(s, length, noise):
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import RBF, WhiteKernel
    from sklearn.gaussian_process.kernels import ConstantKernel as C

    x, y = sample_field(4, 120, Hyperparameters(2.0, 3.0, 0.1))
    alpha = 1e-12  # sklearn's diagonal term; the white kernel carries the rest of noise^2
    kernel = C(s**2, "fixed") * RBF(length, "fixed") + WhiteKernel(noise**2 - alpha, "fixed")
    gpr = GaussianProcessRegressor(kernel, alpha=alpha, optimizer=None, normalize_y=False)
    gpr.fit(x, y)
    ours = log_marginal_likelihood(x, y, Hyperparameters(s, length, noise))
    assert ours == pytest.approx(gpr.log_marginal_likelihood_value_, abs=1e-8)


def central_difference(x, y, hyper, fit_noise, h=1e-5):
    theta = np.log(hyper.as_array())
    out = []
    for j in range(3 if fit_noise else 2):
        e = np.zeros(3)
        e[j] = h
        up = log_marginal_likelihood(x, y, Hyperparameters.from_array(np.exp(theta + e)))
        down = log_marginal_likelihood(x, y, Hyperparameters.from_array(np.exp(theta - e)))
        out.append((up - down) / (2 * h))
    return np.array(out)


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    s=st.floats(0.3, 5.0),
    length=st.floats(0.3, 6.0),
    noise=st.floats(0.05, 1.0),
    fit_noise=st.booleans(),
)
def test_gradient_equals_finite_differences(seed, s, length, noise, fit_noise):
    x, y = sample_field(seed, 40, Hyperparameters(1.5, 2.0, 0.2), side=10.0)
    hyper = Hyperparameters(s, length, noise)
    _, grad = log_marginal_likelihood(x, y, hyper, gradient=True, fit_noise=fit_noise)
    fd = central_difference(x, y, hyper, fit_noise)
    assert grad.shape == fd.shape
    scale = max(1.0, float(np.max(np.abs(fd))))
    np.testing.assert_allclose(grad, fd, rtol=1e-5, atol=1e-6 * scale)


def test_gradient_of_empty_data_is_zero():
    empty = np.zeros((0, 2))
    value, grad = log_marginal_likelihood(empty, [], Hyperparameters(1, 1), gradient=True)
    assert value == 0.0
    np.testing.assert_array_equal(grad, np.zeros(3))


# --------------------------------------------------------------------------- fitting


def test_fit_recovers_known_hyperparameters():
    # 400 points of a GP with s=2, l=3 on a 20 x 20 m square, noise 0.05 (kept fixed). This is
    # one realisation: across realisations the ML signal estimate spreads by about 14 % (one
    # standard deviation, see the slow test below; the square holds few independent patches),
    # the length scale by about 3 %.
    truth = Hyperparameters(2.0, 3.0, 0.05)
    x, y = sample_field(1, 400, truth)
    fit = fit_hyperparameters(x, y, initial=Hyperparameters(1.0, 1.0, 0.05), seed=0)
    assert not fit.fallback
    assert fit.converged
    assert fit.hyper.signal == pytest.approx(2.0, rel=0.15)
    assert fit.hyper.length == pytest.approx(3.0, rel=0.15)
    assert fit.hyper.noise == 0.05
    assert fit.log_likelihood == pytest.approx(log_marginal_likelihood(x, y, fit.hyper), abs=1e-9)


@pytest.mark.slow
def test_fit_recovery_over_many_realisations():
    # The ML estimator is close to unbiased here: the mean over 10 realisations has a standard
    # error of about 0.14 * 2 / sqrt(10) = 0.09 for the signal.
    truth = Hyperparameters(2.0, 3.0, 0.05)
    signals, lengths = [], []
    for seed in range(10):
        x, y = sample_field(100 + seed, 400, truth)
        fit = fit_hyperparameters(x, y, initial=Hyperparameters(1.0, 1.0, 0.05), seed=seed)
        assert fit.converged
        signals.append(fit.hyper.signal)
        lengths.append(fit.hyper.length)
    assert np.mean(signals) == pytest.approx(2.0, rel=0.10)
    assert np.mean(lengths) == pytest.approx(3.0, rel=0.03)
    np.testing.assert_allclose(lengths, 3.0, rtol=0.15)


def test_fit_estimates_noise_when_asked():
    truth = Hyperparameters(1.0, 2.0, 0.3)
    x, y = sample_field(5, 200, truth, side=12.0)
    fit = fit_hyperparameters(x, y, initial=Hyperparameters(1.0, 1.0, 1.0), fit_noise=True, seed=1)
    assert fit.hyper.noise == pytest.approx(0.3, rel=0.2)
    assert fit.hyper.length == pytest.approx(2.0, rel=0.2)


def test_fit_raises_the_likelihood_and_is_deterministic():
    x, y = sample_field(6, 80, Hyperparameters(1.5, 2.5, 0.1), side=12.0)
    start = Hyperparameters(0.3, 0.5, 0.1)
    fit = fit_hyperparameters(x, y, initial=start, restarts=2, seed=7)
    assert fit.log_likelihood > log_marginal_likelihood(x, y, start) + 1.0
    again = fit_hyperparameters(x, y, initial=start, restarts=2, seed=7)
    assert again == fit
    assert fit.n_restarts == 2
    assert isinstance(fit, FitResult)


def test_fit_is_at_least_as_good_as_sklearn():
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import RBF, WhiteKernel
    from sklearn.gaussian_process.kernels import ConstantKernel as C

    noise = 0.1
    x, y = sample_field(8, 80, Hyperparameters(1.5, 2.5, noise), side=12.0)
    (slo, shi), (llo, lhi) = DEFAULT_BOUNDS["signal"], DEFAULT_BOUNDS["length"]
    kernel = C(1.0, (slo**2, shi**2)) * RBF(1.0, (llo, lhi)) + WhiteKernel(
        noise**2 - 1e-12, "fixed"
    )
    gpr = GaussianProcessRegressor(kernel, alpha=1e-12, n_restarts_optimizer=1, random_state=0)
    gpr.fit(x, y)
    fit = fit_hyperparameters(x, y, initial=Hyperparameters(1.0, 1.0, noise), restarts=1, seed=0)
    assert fit.log_likelihood >= gpr.log_marginal_likelihood_value_ - 1e-6
    params = gpr.kernel_.get_params()
    assert fit.hyper.signal == pytest.approx(math.sqrt(params["k1__k1__constant_value"]), rel=1e-3)
    assert fit.hyper.length == pytest.approx(params["k1__k2__length_scale"], rel=1e-3)


def test_fit_respects_bounds_and_clips_warm_start():
    x, y = sample_field(9, 60, Hyperparameters(1.5, 2.5, 0.1), side=12.0)
    bounds = {"length": (0.5, 1.0)}
    fit = fit_hyperparameters(
        x, y, initial=Hyperparameters(1.0, 30.0, 0.1), bounds=bounds, restarts=1, seed=0
    )
    assert 0.5 <= fit.hyper.length <= 1.0 + 1e-12
    assert fit.hyper.length == pytest.approx(1.0)  # the likelihood wants more than the box allows


@pytest.mark.parametrize(
    ("x", "y", "reason"),
    [
        (np.array([[1.0, 2.0]]), np.array([0.5]), "1 observations, fewer than 5"),
        (np.zeros((0, 2)), np.zeros(0), "0 observations"),
        (
            np.arange(20.0).reshape(10, 2),
            np.r_[np.ones(9), math.nan],
            "non-finite",
        ),
    ],
)
def test_fit_falls_back_with_a_warning(caplog, x, y, reason):
    prior = Hyperparameters(1.2, 3.4, 0.05)
    with caplog.at_level(logging.WARNING, logger="rmipp.planning.gp"):
        fit = fit_hyperparameters(x, y, initial=prior, seed=0)
    assert fit.fallback
    assert not fit.converged
    assert fit.hyper == prior
    assert reason in fit.message
    warnings = [r for r in caplog.records if r.levelno == logging.WARNING]
    assert any("fell back" in r.getMessage() for r in warnings)


def test_fit_default_prior_when_no_initial():
    fit = fit_hyperparameters(np.zeros((1, 2)), [1.0])
    assert fit.fallback
    assert fit.hyper == Hyperparameters(1.0, 1.0)


def test_fit_validates_arguments():
    x, y = sample_field(10, 10, Hyperparameters(1, 1, 0.1), side=5.0)
    with pytest.raises(ValueError, match="restarts=-1"):
        fit_hyperparameters(x, y, restarts=-1)
    with pytest.raises(ValueError, match="bounds key 'foo'"):
        fit_hyperparameters(x, y, bounds={"foo": (1, 2)})
    with pytest.raises(ValueError, match=r"bounds\['length'\].*0 < low <= high"):
        fit_hyperparameters(x, y, bounds={"length": (2.0, 1.0)})
    with pytest.raises(ValueError, match="4 values for 10 points"):
        fit_hyperparameters(x, y[:4])


def test_stationary_is_the_projected_gradient_test() -> None:
    """The fallback convergence test of a fit whose line search ended abnormally: the
    gradient projected on the box (components pushing out of an active bound dropped) is at
    most 1e-5 max(1, |f|) (the KKT conditions of a box-constrained optimum)."""
    from scipy.optimize import OptimizeResult

    from rmipp.planning.likelihood import _stationary

    bounds = np.log(np.array([[0.1, 10.0], [0.1, 10.0], [1e-3, 1.0]]))
    inside = np.zeros(3)

    def res(x, jac, fun):
        return OptimizeResult(x=np.asarray(x, float), jac=np.asarray(jac, float), fun=fun)

    assert _stationary(res(inside, [1e-6, -1e-6, 0.0], 0.5), bounds)
    assert not _stationary(res(inside, [1e-3, 0.0, 0.0], 0.5), bounds)
    # the tolerance scales with |f|: 1e-2 is small against f = 1e4 (tolerance 0.1)
    assert _stationary(res(inside, [1e-2, 0.0, 0.0], -1e4), bounds)
    assert not _stationary(res(inside, [0.2, 0.0, 0.0], -1e4), bounds)
    # at the lower bound a positive gradient (descent would leave the box) does not count,
    # a negative one (descent moves inside) does
    at_low = bounds[:, 0].copy()
    assert _stationary(res(at_low, [5.0, 5.0, 5.0], 0.5), bounds)
    assert not _stationary(res(at_low, [-5.0, 0.0, 0.0], 0.5), bounds)
    at_high = bounds[:, 1].copy()
    assert _stationary(res(at_high, [-5.0, -5.0, -5.0], 0.5), bounds)
    assert not _stationary(res(at_high, [5.0, 0.0, 0.0], 0.5), bounds)
