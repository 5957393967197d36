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


# --------------------------------------------------------------------------- fits vs sklearn


def sklearn_fit(x, y, noise, restarts, seed):
    import warnings

    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import RBF, WhiteKernel
    from sklearn.gaussian_process.kernels import ConstantKernel as C

    (slo, shi), (llo, lhi) = DEFAULT_BOUNDS["signal"], DEFAULT_BOUNDS["length"]
    kernel = C(1.0, (slo**2, shi**2)) * RBF(1.0, (llo, lhi)) + WhiteKernel(
        noise**2 - 1e-12, "fixed"
    )
    gpr = GaussianProcessRegressor(kernel, alpha=1e-12, n_restarts_optimizer=restarts,
                                   random_state=seed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # scikit-learn warns on optima near its bounds
        gpr.fit(x, y)
    return gpr.log_marginal_likelihood_value_


@settings(max_examples=12, deadline=None, derandomize=True)
@given(
    seed=st.integers(0, 10_000),
    n=st.integers(15, 130),
    log_s=st.floats(-1.0, 1.5),
    log_l=st.floats(-1.0, 2.0),
    log_noise=st.floats(-3.0, -0.5),
    side=st.floats(5.0, 30.0),
    restarts=st.integers(0, 2),
)
def test_fit_is_at_least_as_good_as_sklearn_on_random_fields(seed, n, log_s, log_l, log_noise,
                                                             side, restarts):
    """Random GP fields of 15-130 readings (the restarts of fits of 40 readings or more are
    screened on a third of them): the lockstep Newton fit reaches scikit-learn's likelihood
    with the same number of starts (a warm start at (1, 1) plus ``restarts``).

    Both are local searches from different random starts, so on a field with several maxima
    either may find the better one: over 200 such fields (1-2 restarts) the fit ended below
    scikit-learn's on 1 (by 0.05 of 62 nats: the screening subset cannot see a maximum at
    l = 0.3 m), the previous L-BFGS-B fit on 6 (by up to 30 nats). The examples are fixed
    (derandomized) so that the suite does not fail at random on such a field."""
    noise = math.exp(log_noise)
    x, y = sample_field(seed, n, Hyperparameters(math.exp(log_s), math.exp(log_l), noise), side)
    fit = fit_hyperparameters(x, y, initial=Hyperparameters(1.0, 1.0, noise), restarts=restarts,
                              seed=seed)
    assert fit.log_likelihood >= sklearn_fit(x, y, noise, restarts, seed) - 1e-6
    assert fit.log_likelihood == pytest.approx(log_marginal_likelihood(x, y, fit.hyper),
                                               abs=1e-9)


def test_screened_restarts_find_what_full_restarts_find(monkeypatch):
    """Screening the restarts on a third of the readings ends at the optimum that running
    every start on all of them finds, with fewer full-data evaluations."""
    import rmipp.planning.likelihood.evaluation as evaluation
    from rmipp.planning.likelihood import fit as fit_module

    counts = []
    original = evaluation.factorise

    def counting(d2, *args):
        counts.append(d2.shape[0])
        return original(d2, *args)

    monkeypatch.setattr(evaluation, "factorise", counting)
    for seed in range(4):
        x, y = sample_field(20 + seed, 120, Hyperparameters(1.5, 2.5, 0.1), side=15.0)
        start = Hyperparameters(1.0, 1.0, 0.1)
        counts.clear()
        screened = fit_hyperparameters(x, y, initial=start, restarts=3, seed=seed)
        screened_full = counts.count(120)
        with monkeypatch.context() as m:
            m.setattr(fit_module, "SCREEN_MIN_POINTS", 10_000)
            counts.clear()
            full = fit_hyperparameters(x, y, initial=start, restarts=3, seed=seed)
            assert set(counts) == {120}
        assert screened.log_likelihood >= full.log_likelihood - 1e-8
        assert screened.hyper.length == pytest.approx(full.hyper.length, rel=1e-5)
        assert screened_full < len(counts)


# --------------------------------------------------------------------------- fits on a bound


def paper_grid_field(seed: int):
    """A GP(1, 2) sample, noise 0.05, at the 625 cell centres of the paper's 25 x 25 m world."""
    from rmipp.planning.grid import Grid

    x = Grid(25, 25, 1.0).centres
    return x, sample_field_at(x, seed, Hyperparameters(1.0, 2.0, 0.05))


def sample_field_at(x, seed, hyper):
    rng = np.random.default_rng(seed)
    k = se_kernel(x, None, hyper.signal, hyper.length) + hyper.noise**2 * np.eye(len(x))
    return np.linalg.cholesky(k) @ rng.standard_normal(len(x))


@pytest.mark.parametrize("seed", [1, 7, 8])
def test_fit_started_at_a_long_length_does_not_end_on_the_lower_bound(seed):
    """Issue 27's case: started at l = 6 m, the L-BFGS-B fit of these fields (2 restarts)
    stopped at l = 0.02 m, the lower bound, with log likelihood -850 to -920 and reported
    convergence (9 of seeds 0-19, these three among them). The maximum is near the truth."""
    x, y = paper_grid_field(seed)
    fit = fit_hyperparameters(x, y, initial=Hyperparameters(1.0, 6.0, 0.05), restarts=2,
                              seed=seed)
    truth_lml = log_marginal_likelihood(x, y, Hyperparameters(1.0, 2.0, 0.05))
    assert fit.converged
    assert not fit.on_bound
    assert fit.log_likelihood >= truth_lml
    assert 1.6 < fit.hyper.length < 2.5


@pytest.mark.slow
def test_no_fit_of_the_twenty_fields_ends_on_a_bound():
    for seed in range(20):
        x, y = paper_grid_field(seed)
        fit = fit_hyperparameters(x, y, initial=Hyperparameters(1.0, 6.0, 0.05), restarts=2,
                                  seed=seed)
        assert not fit.on_bound, seed
        assert 1.6 < fit.hyper.length < 2.5, seed


def test_a_fit_stuck_on_the_plateau_is_restarted_from_the_prior_and_the_data(caplog):
    """Started on the lower length bound, where no two readings correlate and the likelihood
    is flat in l, Newton cannot leave; the fit notices and restarts from ``prior`` and from the
    variogram's length."""
    from rmipp.planning.grid import Grid

    x = Grid(12, 12, 1.0).centres  # readings 1 m apart: at l = 0.02 m K is diagonal
    y = sample_field_at(x, 11, Hyperparameters(1.0, 2.0, 0.05))
    stuck = Hyperparameters(1.0, DEFAULT_BOUNDS["length"][0], 0.05)
    with caplog.at_level(logging.INFO, logger="rmipp.planning.gp"):
        fit = fit_hyperparameters(x, y, initial=stuck, restarts=0,
                                  prior=Hyperparameters(1.0, 3.0, 0.05))
    assert not fit.on_bound
    assert "restarted from the prior and the data's scale" in fit.message
    assert fit.hyper.length == pytest.approx(2.0, rel=0.2)
    assert fit.log_likelihood > log_marginal_likelihood(x, y, stuck) + 100.0
    assert any("ended on a bound" in r.getMessage() for r in caplog.records)


def test_a_maximum_beyond_the_box_is_reported_on_bound():
    x, y = sample_field(9, 60, Hyperparameters(1.5, 2.5, 0.1), side=12.0)
    fit = fit_hyperparameters(x, y, initial=Hyperparameters(1.0, 0.7, 0.1),
                              bounds={"length": (0.5, 1.0)}, restarts=1, seed=0)
    assert fit.on_bound
    assert fit.hyper.length == pytest.approx(1.0)
    assert "still on a bound" in fit.message
    inside = fit_hyperparameters(x, y, initial=Hyperparameters(1.0, 0.7, 0.1), restarts=1,
                                 seed=0)
    assert not inside.on_bound
    assert "restarted" not in inside.message


def test_white_noise_readings_end_on_the_plateau_and_say_so():
    rng = np.random.default_rng(3)
    x = rng.uniform(0.0, 20.0, size=(80, 2))
    y = rng.normal(0.0, 1.3, size=80)
    fit = fit_hyperparameters(x, y, initial=Hyperparameters(1.0, 2.0, 0.1), restarts=2, seed=0)
    assert fit.on_bound
    assert "still on a bound" in fit.message
    assert fit.hyper.length == pytest.approx(DEFAULT_BOUNDS["length"][0])
    # nearly the white-noise model, whose s^2 + noise^2 is the mean square of the readings (the
    # closest of the random points still correlate a little at l = 0.02 m)
    assert fit.hyper.signal**2 + 0.01 == pytest.approx(float(np.mean(y**2)), rel=1e-3)


def test_variogram_length_of_sampled_fields_and_degenerate_data():
    from rmipp.planning.gp import squared_distances
    from rmipp.planning.likelihood.fit import variogram_length

    for length in (1.0, 2.0, 4.0):
        x, y = paper_grid_field(0) if length == 2.0 else (None, None)
        if x is None:
            from rmipp.planning.grid import Grid

            x = Grid(25, 25, 1.0).centres
            y = sample_field_at(x, 5, Hyperparameters(1.0, length, 0.05))
        estimate = variogram_length(squared_distances(x), y, 0.05)
        assert estimate == pytest.approx(length, rel=0.35)
    d2 = squared_distances(np.zeros((5, 2)))
    assert variogram_length(d2, np.arange(5.0), 0.1) is None  # one location
    x = np.random.default_rng(0).uniform(0, 5, (30, 2))
    assert variogram_length(squared_distances(x), np.full(30, 2.0), 0.1) is None  # no variance
