"""Tests of the ground-truth field and the sensor (sim/field.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from rmipp.sim.physics.field import FalseDataInjection, GaussianField, Sensor, resolve_rng

SIGNAL = 1.7
LENGTH = 3.0


def se(d: np.ndarray, signal: float = SIGNAL, length: float = LENGTH) -> np.ndarray:
    """Paper eq. 3, written out independently of the module."""
    return signal**2 * np.exp(-(d**2) / (2.0 * length**2))


def test_empirical_covariance_matches_kernel_across_seeds():
    # Fixed pairs at several distances, evaluated on many independent fields.
    origin = np.array([2.0, -1.0])
    direction = np.array([0.6, 0.8])
    distances = np.array([0.0, 0.5, 1.5, 3.0, 4.5, 6.0, 9.0])
    points = np.vstack([origin, origin + distances[1:, None] * direction])
    n_fields = 1500
    values = np.array(
        [GaussianField(SIGNAL, LENGTH, seed=1000 + i).value(points) for i in range(n_fields)]
    )
    # The mean is known (zero): E[f(x) f(y)] estimated by the mean product.
    products = values[:, 0:1] * values
    empirical = products.mean(axis=0)
    expected = se(distances)
    # For a zero-mean Gaussian pair, Var[f(x) f(y)] = K(x,x) K(y,y) + K(x,y)^2.
    stderr = np.sqrt((SIGNAL**4 + expected**2) / n_fields)
    assert np.all(np.abs(empirical - expected) < 4.0 * stderr), (empirical, expected, stderr)
    # Marginal variance at every point ~ s^2 (mean over fields of f^2).
    marginal = (values**2).mean(axis=0)
    assert np.all(np.abs(marginal - SIGNAL**2) < 4.0 * SIGNAL**2 * math.sqrt(2.0 / n_fields))
    # The mean is zero within sampling error.
    assert np.all(np.abs(values.mean(axis=0)) < 4.0 * SIGNAL / math.sqrt(n_fields))


def test_marginal_is_gaussian():
    n_fields = 1500
    x = np.array([[0.3, 0.7]])
    z = np.array([GaussianField(SIGNAL, LENGTH, seed=s).value(x)[0] for s in range(n_fields)])
    assert stats.kstest(z / SIGNAL, "norm").pvalue > 1e-3


def test_feature_kernel_error_within_documented_bound():
    n_features = 3000
    field = GaussianField(SIGNAL, LENGTH, seed=7, n_features=n_features)
    rng = np.random.default_rng(3)
    a = rng.uniform(-10, 10, (40, 2))
    b = rng.uniform(-10, 10, (40, 2))
    d = np.linalg.norm(a[:, None, :] - b[None, :, :], axis=-1)
    error = field.feature_kernel(a, b) - se(d)
    r = np.exp(-(d**2) / LENGTH**2)
    std = SIGNAL**2 * np.sqrt((1.0 + r**2 / 2.0 - r) / n_features)
    # 1600 pairs: the largest standardised error of (nearly) Gaussian errors stays below 5.
    assert np.max(np.abs(error) / std) < 5.0
    # and the bound is tight enough to mean something: the errors are not all tiny.
    assert np.max(np.abs(error) / std) > 1.0
    # at zero distance the feature kernel is the variance of this field given its features
    diag = field.feature_kernel(a[:5], a[:5]).diagonal()
    assert np.all(np.abs(diag - SIGNAL**2) < 5.0 * SIGNAL**2 / math.sqrt(2 * n_features))


def test_same_seed_same_field_and_different_seed_differs():
    pts = np.random.default_rng(0).uniform(0, 25, (50, 2))
    one = GaussianField(SIGNAL, LENGTH, seed=42).value(pts)
    two = GaussianField(SIGNAL, LENGTH, seed=42).value(pts)
    assert np.array_equal(one, two)
    other = GaussianField(SIGNAL, LENGTH, seed=43).value(pts)
    assert not np.allclose(one, other)
    three = GaussianField(SIGNAL, LENGTH, rng=np.random.default_rng(42)).value(pts)
    assert np.array_equal(one, three)


def test_value_is_pointwise_and_smooth():
    field = GaussianField(SIGNAL, LENGTH, seed=5)
    # More points than one evaluation chunk: each point's value does not depend on its batch.
    pts = np.random.default_rng(1).uniform(0, 25, (5000, 2))
    batch = field.value(pts)
    singles = np.array([field.value(p)[0] for p in pts[::997]])
    np.testing.assert_allclose(batch[::997], singles, rtol=0, atol=1e-12)
    # Continuity: a millimetre step changes the value by about |grad| * 1e-3.
    step = field.value(pts[:100] + np.array([1e-3, 0.0])) - batch[:100]
    assert np.max(np.abs(step)) < 1e-2 * SIGNAL


def test_on_grid_equals_value_at_centres():
    field = GaussianField(SIGNAL, LENGTH, seed=9)
    xs, ys = np.meshgrid(np.arange(5) + 0.5, np.arange(4) + 0.5)
    centres = np.column_stack([xs.ravel(), ys.ravel()])

    class HasCentres:
        pass

    grid = HasCentres()
    grid.centres = centres
    np.testing.assert_array_equal(field.on_grid(centres), field.value(centres))
    np.testing.assert_array_equal(field.on_grid(grid), field.value(centres))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"signal": 0.0, "length": 1.0}, "signal"),
        ({"signal": 1.0, "length": -2.0}, "length"),
        ({"signal": float("nan"), "length": 1.0}, "signal"),
        ({"signal": 1.0, "length": 1.0, "n_features": 0}, "n_features"),
        ({"signal": 1.0, "length": 1.0, "n_features": 2.5}, "n_features"),
        ({"signal": 1.0, "length": 1.0, "seed": 1, "rng": np.random.default_rng(1)}, "not both"),
    ],
)
def test_field_validation(kwargs, match):
    with pytest.raises(ValueError, match=match):
        GaussianField(**kwargs)


def test_points_shape_validation():
    field = GaussianField(1.0, 1.0, seed=0, n_features=10)
    with pytest.raises(ValueError, match=r"shape \(k, 2\)"):
        field.value(np.zeros((4, 3)))
    with pytest.raises(ValueError, match="finite"):
        field.value([[0.0, np.inf]])


def test_sensor_noise_std_and_true_position():
    field = GaussianField(SIGNAL, LENGTH, seed=11, n_features=100)
    noise = 0.3
    sensor = Sensor(field, noise, seed=2)
    pts = np.random.default_rng(4).uniform(0, 25, (20000, 2))
    residual = sensor.measure(pts) - field.value(pts)
    n = len(residual)
    assert abs(residual.mean()) < 4.0 * noise / math.sqrt(n)
    # stderr of a sample standard deviation of Gaussian data: sigma / sqrt(2 (n - 1)).
    assert abs(residual.std(ddof=1) - noise) < 4.0 * noise / math.sqrt(2 * (n - 1))
    # noiseless sensor returns the field exactly
    exact = Sensor(field, 0.0, seed=2).measure(pts[:10])
    np.testing.assert_array_equal(exact, field.value(pts[:10]))


def test_sensor_is_seeded():
    field = GaussianField(SIGNAL, LENGTH, seed=11)
    pts = np.zeros((5, 2))
    a = Sensor(field, 0.5, rng=np.random.default_rng(8)).measure(pts)
    b = Sensor(field, 0.5, rng=np.random.default_rng(8)).measure(pts)
    assert np.array_equal(a, b)


@pytest.mark.parametrize("bad", [-0.1, float("nan"), "x"])
def test_sensor_validation(bad):
    with pytest.raises(ValueError, match="noise_std"):
        Sensor(GaussianField(1.0, 1.0, seed=0, n_features=10), bad, seed=0)


def test_false_data_injection_offsets_are_uniform():
    low, high = 2.0, 5.0
    attack = FalseDataInjection(low, high, seed=3)
    values = np.random.default_rng(5).normal(size=(100, 200))
    corrupted = attack.corrupt(values)
    assert corrupted.shape == values.shape
    offset = (corrupted - values).ravel()
    n = offset.size
    assert offset.min() >= low
    assert offset.max() <= high
    # mean (a + b) / 2, standard deviation (b - a) / sqrt(12)
    assert abs(offset.mean() - (low + high) / 2) < 4.0 * (high - low) / math.sqrt(12 * n)
    assert abs(offset.std() - (high - low) / math.sqrt(12)) < 0.02 * (high - low)
    assert stats.kstest(offset, "uniform", args=(low, high - low)).pvalue > 1e-3


def test_false_data_injection_constant_bias_and_validation():
    attack = FalseDataInjection(1.5, 1.5, seed=0)
    np.testing.assert_allclose(attack.corrupt([0.0, 1.0]), [1.5, 2.5])
    with pytest.raises(ValueError, match="low <= high"):
        FalseDataInjection(3.0, 1.0, seed=0)
    with pytest.raises(ValueError, match="finite"):
        FalseDataInjection(0.0, float("inf"), seed=0)


def test_resolve_rng_validation():
    with pytest.raises(ValueError, match="Generator"):
        resolve_rng(rng=np.random.RandomState(0))
    with pytest.raises(ValueError, match="seed"):
        resolve_rng(seed=1.5)
