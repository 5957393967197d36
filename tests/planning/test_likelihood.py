"""Tests of planning.likelihood: the Hessian and the lockstep projected Newton optimiser.

Oracles: central finite differences of the analytic gradient for the Hessian, the per-point
factor-based evaluation for the per-round batch, closed-form maxima of quadratics (inside and
outside the box, the KKT conditions on its faces) and scipy's L-BFGS-B on the Rosenbrock
function for the optimiser.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize, rosen, rosen_der, rosen_hess

from rmipp.planning.gp import Hyperparameters, se_kernel
from rmipp.planning.likelihood import log_marginal_likelihood
from rmipp.planning.likelihood.optimiser import (
    Status,
    maximise_lockstep,
    newton_direction,
    projected_gradient,
)


def sample_field(seed: int, n: int, hyper: Hyperparameters, side: float = 10.0):
    rng = np.random.default_rng(seed)
    x = rng.uniform(0.0, side, size=(n, 2))
    k = se_kernel(x, None, hyper.signal, hyper.length) + hyper.noise**2 * np.eye(n)
    return x, np.linalg.cholesky(k) @ rng.standard_normal(n)


# --------------------------------------------------------------------------- Hessian


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    s=st.floats(0.3, 5.0),
    length=st.floats(0.3, 6.0),
    noise=st.floats(0.05, 1.0),
    fit_noise=st.booleans(),
)
def test_hessian_equals_finite_differences_of_the_gradient(seed, s, length, noise, fit_noise):
    x, y = sample_field(seed, 40, Hyperparameters(1.5, 2.0, 0.2))
    hyper = Hyperparameters(s, length, noise)
    value, grad, hess = log_marginal_likelihood(x, y, hyper, hessian=True, fit_noise=fit_noise)
    assert value == pytest.approx(log_marginal_likelihood(x, y, hyper), abs=1e-12)
    theta = np.log(hyper.as_array())
    p = 3 if fit_noise else 2
    fd = np.zeros((p, p))
    h = 1e-5
    for j in range(p):
        e = np.zeros(3)
        e[j] = h
        _, up = log_marginal_likelihood(x, y, Hyperparameters.from_array(np.exp(theta + e)),
                                        gradient=True, fit_noise=fit_noise)
        _, down = log_marginal_likelihood(x, y, Hyperparameters.from_array(np.exp(theta - e)),
                                          gradient=True, fit_noise=fit_noise)
        fd[:, j] = (up - down) / (2 * h)
    np.testing.assert_allclose(hess, hess.T, rtol=0, atol=1e-9 * max(1.0, np.abs(hess).max()))
    np.testing.assert_allclose(hess, fd, rtol=1e-5, atol=1e-6 * max(1.0, np.abs(fd).max()))
    np.testing.assert_allclose(
        grad, log_marginal_likelihood(x, y, hyper, gradient=True, fit_noise=fit_noise)[1],
        rtol=1e-12, atol=1e-10)


def test_empty_data_has_zero_derivatives():
    value, grad, hess = log_marginal_likelihood(np.zeros((0, 2)), [], Hyperparameters(1, 1),
                                                hessian=True, fit_noise=False)
    assert value == 0.0
    np.testing.assert_array_equal(grad, np.zeros(2))
    np.testing.assert_array_equal(hess, np.zeros((2, 2)))


# --------------------------------------------------------------------------- optimiser


def quadratic(centre, curvature):
    """f(x) = -1/2 (x - c)^T A (x - c) with its derivatives, as values/derivatives callbacks."""
    c = np.asarray(centre, float)
    a = np.asarray(curvature, float)
    calls = []

    def values(points):
        calls.append(len(points))
        diff = points - c
        return -0.5 * np.einsum("mi,ij,mj->m", diff, a, diff), list(points)

    def derivatives(point):
        return -a @ (point - c), -a

    return values, derivatives, calls


def test_quadratic_maximum_inside_the_box_in_one_newton_step():
    a = np.array([[3.0, 1.0], [1.0, 2.0]])
    values, derivatives, calls = quadratic([0.3, -0.2], a)
    starts = np.array([[1.0, 1.0], [-1.5, 0.5], [1.9, -1.9]])
    out = maximise_lockstep(starts, np.array([-2.0, -2.0]), np.array([2.0, 2.0]), values,
                            derivatives)
    best = max(out, key=lambda o: o.value)
    np.testing.assert_allclose(best.point, [0.3, -0.2], atol=1e-12)
    assert best.status is Status.CONVERGED
    # every start lands on the maximum with its first Newton step; the others merge into it
    assert [o.steps for o in out] == [1, 1, 1]
    assert sorted(o.status for o in out) == sorted(
        [Status.CONVERGED, Status.MERGED, Status.MERGED])
    # lockstep: the first call evaluates every start, later ones only the running starts
    assert calls[0] == 3
    assert all(c <= 3 for c in calls)
    assert len(calls) <= 3


def test_maximum_outside_the_box_ends_on_its_face_with_the_kkt_conditions():
    a = np.array([[2.0, 0.5], [0.5, 1.0]])
    values, derivatives, _ = quadratic([3.0, -0.5], a)
    lower, upper = np.array([-1.0, -1.0]), np.array([1.0, 1.0])
    out = maximise_lockstep(np.array([[0.0, 0.0], [-0.9, 0.9]]), lower, upper, values,
                            derivatives)
    best = max(out, key=lambda o: o.value)
    # on the face x0 = 1 the maximum in x1 solves a11 (x1 - c1) + a10 (x0 - c0) = 0
    expected = [1.0, -0.5 - 0.5 * (1.0 - 3.0) / 1.0]
    np.testing.assert_allclose(best.point, expected, atol=1e-10)
    assert best.status is Status.CONVERGED
    np.testing.assert_allclose(projected_gradient(best.point, best.gradient, lower, upper), 0.0,
                               atol=1e-9)
    assert best.gradient[0] > 0.0  # pushes out of the box: held by the bound


def test_rosenbrock_against_scipy_lbfgsb():
    """A curved valley with an indefinite Hessian away from it: every start reaches the
    maximum of -rosen, as scipy's L-BFGS-B does, inside a box that does not bind."""

    def values(points):
        return np.array([-rosen(p) for p in points]), list(points)

    def derivatives(point):
        return -rosen_der(point), -rosen_hess(point)

    lower, upper = np.array([-3.0, -3.0]), np.array([3.0, 3.0])
    starts = np.array([[-1.2, 1.0], [2.5, -2.0], [0.0, 2.9], [-2.9, -2.9]])
    out = maximise_lockstep(starts, lower, upper, values, derivatives, max_rounds=400,
                            merge_radius=0.0, converged_radius=0.0)
    for start, outcome in zip(starts, out, strict=True):
        ref = minimize(rosen, start, jac=rosen_der, method="L-BFGS-B",
                       bounds=list(zip(lower, upper, strict=True)))
        assert outcome.status is Status.CONVERGED
        np.testing.assert_allclose(outcome.point, ref.x, atol=1e-4)
        np.testing.assert_allclose(outcome.point, [1.0, 1.0], atol=1e-6)


def test_a_start_that_cannot_be_evaluated_fails_alone():
    def values(points):
        return np.array([-math.inf if p[0] > 0.5 else -float(p @ p) for p in points]), list(
            points)

    def derivatives(point):
        return -2.0 * point, -2.0 * np.eye(2)

    out = maximise_lockstep(np.array([[0.9, 0.0], [0.3, -0.4]]), np.array([-1.0, -1.0]),
                            np.array([1.0, 1.0]), values, derivatives)
    assert out[0].status is Status.FAILED
    assert out[0].value == -math.inf
    assert out[1].status is Status.CONVERGED
    np.testing.assert_allclose(out[1].point, 0.0, atol=1e-12)


def test_newton_direction_at_a_saddle_ascends_to_the_radius():
    # f = x^2 - y^2 at (0.1, 0.2): the Hessian diag(2, -2) is indefinite
    point, grad, hess = [0.1, 0.2], [0.2, -0.4], [[2.0, 0.0], [0.0, -2.0]]
    d, predicted, exact = newton_direction(point, grad, hess, [-1.0, -1.0], [1.0, 1.0], 0.5)
    assert not exact
    assert np.dot(grad, d) > 0.0
    assert predicted > 0.0
    assert max(abs(v) for v in d) == pytest.approx(0.5)
    # a concave model whose maximum lies within the radius: the exact Newton step
    d, _, exact = newton_direction([0.0, 0.0], [1.0, 0.5], [[-2.0, 0.0], [0.0, -1.0]],
                                   [-1.0, -1.0], [1.0, 1.0], 2.0)
    assert exact
    np.testing.assert_allclose(d, [0.5, 0.5])


def test_newton_direction_holds_a_coordinate_pushed_against_its_bound():
    d, _, _ = newton_direction([1.0, 0.0], [3.0, 0.5], [[-1.0, 0.9], [0.9, -1.0]],
                               [-1.0, -1.0], [1.0, 1.0], 2.0)
    assert d[0] == 0.0
    assert d[1] == pytest.approx(0.5)  # the Newton step of the free block alone


def test_projected_gradient_is_zero_exactly_at_kkt_points():
    lower, upper = np.array([0.0, 0.0]), np.array([1.0, 1.0])
    # at the lower bound a negative gradient (ascent would leave the box) is dropped,
    # a positive one (ascent moves inside) kept; the mirror image at the upper bound
    np.testing.assert_array_equal(
        projected_gradient(np.array([0.0, 1.0]), np.array([-2.0, 3.0]), lower, upper), [0, 0])
    np.testing.assert_array_equal(
        projected_gradient(np.array([0.0, 1.0]), np.array([2.0, -3.0]), lower, upper), [2, -3])
    stack = projected_gradient(np.array([[0.5, 0.0], [1.0, 0.5]]),
                               np.array([[1.0, -1.0], [1.0, -1.0]]), lower, upper)
    np.testing.assert_array_equal(stack, [[1.0, 0.0], [0.0, -1.0]])
