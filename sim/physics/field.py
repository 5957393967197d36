"""Ground-truth environmental field and the robots' sensor.

The unknown process the robots explore is a sample of a zero-mean Gaussian process with the
squared-exponential covariance of the paper (eq. 3),
``K(u, v) = s_k^2 exp(-|u - v|^2 / (2 l_k^2))``, defined at every continuous point of the plane so
that a robot measures the field at its *true* position, not at a grid cell.

Sampling method
---------------
:class:`GaussianField` draws the sample with random Fourier features (Rahimi & Recht, "Random
features for large-scale kernel machines", NIPS 2007). By Bochner's theorem the SE kernel is the
Fourier transform of the Gaussian density ``N(0, I / l_k^2)``; with ``D`` frequencies
``w_i ~ N(0, I / l_k^2)``, phases ``b_i ~ U(0, 2 pi)`` and weights ``a_i ~ N(0, 1)``,

    f(x) = s_k sqrt(2 / D) sum_i a_i cos(w_i . x + b_i)

has mean zero and covariance ``E[f(x) f(y)] = s_k^2 E[cos(w . (x - y))] = K(x, y)`` *exactly*
(the expectation is over the whole draw). The approximation lies elsewhere:

* Given the frequencies and phases, ``f`` is exactly Gaussian with covariance
  ``K_D(x, y) = s_k^2 (2 / D) sum_i cos(w_i . x + b_i) cos(w_i . y + b_i)``, a Monte Carlo
  estimate of ``K``. The error ``K_D - K`` has mean zero and standard deviation
  ``s_k^2 sqrt((1 + r^2 / 2 - r) / D)`` with ``r = exp(-d^2 / l_k^2)`` at distance ``d``:
  ``s_k^2 / sqrt(2 D)`` at ``d = 0`` rising to ``s_k^2 / sqrt(D)`` far apart; with the default
  ``D = 3000`` this is at most ``0.018 s_k^2``. The
  :meth:`GaussianField.feature_kernel` method exposes ``K_D`` so that tests can check the bound.
* Over the whole draw the field is a Gaussian scale mixture (non-Gaussian of order ``1 / D``;
  excess kurtosis ``3 Var(K_D(x, x)) / s_k^4``, about ``1.5 / D``).

The alternative, an exact GP sample on a fine grid interpolated in between, costs a Cholesky
factorisation of the fine grid (``O(M^3)``) and is only exact at the grid nodes; the features are
exact in covariance everywhere, cost ``O(k D)`` per evaluation of ``k`` points and make the field a
smooth function of position.

The sensor (:class:`Sensor`) adds Gaussian noise to the value at the true position; the attack
model of the paper (section III-A, ``m^a = m + epsilon``) is :class:`FalseDataInjection`, and
:class:`SmoothBiasInjection` is a stealthier one beside it: a bias that varies smoothly over the
plane, a GP sample itself, shared by colluding attackers.
"""

from __future__ import annotations

import logging
import math
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rmipp.sim.physics.geometry import as_points

__all__ = [
    "DEFAULT_FEATURES",
    "FalseDataInjection",
    "GaussianField",
    "Injection",
    "ScalarField",
    "Sensor",
    "SmoothBiasInjection",
    "resolve_rng",
]

log = logging.getLogger(__name__)

class ScalarField(Protocol):
    """A ground-truth field a robot can measure: its value at ``(k, 2)`` points, shape ``(k,)``.

    :class:`GaussianField` (a GP sample, paper eq. 3) and
    :class:`~rmipp.sim.physics.raster.RasterField` (a raster from data) are the two.
    """

    def value(self, points: ArrayLike) -> NDArray[np.float64]:
        """The field at ``points`` (k, 2)."""
        ...


#: Default number of random Fourier features of a :class:`GaussianField`.
DEFAULT_FEATURES = 3000

# Points evaluated per chunk, to bound the (chunk, D) work array to a few tens of MB.
_CHUNK = 2048


def resolve_rng(
    seed: int | None = None, rng: np.random.Generator | None = None
) -> np.random.Generator:
    """Return the generator to use given either a ``seed`` or an ``rng`` (not both).

    Parameters
    ----------
    seed : int or None
        Seed for :func:`numpy.random.default_rng` when ``rng`` is not given.
    rng : numpy.random.Generator or None
        A generator to use as is.
    """
    if rng is not None:
        if seed is not None:
            raise ValueError(f"give either seed ({seed!r}) or rng, not both")
        if not isinstance(rng, np.random.Generator):
            raise ValueError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        return rng
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int | np.integer)):
        raise ValueError(f"seed must be an int or None, got {seed!r}")
    return np.random.default_rng(seed)


def _positive(name: str, value: Any) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a positive number, got {value!r}") from None
    if not math.isfinite(v) or v <= 0.0:
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return v


class GaussianField:
    """A seeded sample of a zero-mean SE Gaussian process on the plane (paper eq. 3).

    Parameters
    ----------
    signal : float
        Signal scale ``s_k`` (the field's marginal standard deviation), > 0.
    length : float
        Length scale ``l_k`` in metres, > 0.
    seed : int or None
        Seed of the sample; the same seed gives the same field, bit for bit.
    rng : numpy.random.Generator or None
        Alternative to ``seed``.
    n_features : int
        Number ``D`` of random Fourier features (Rahimi & Recht 2007); the covariance of one
        field deviates from the kernel by about ``signal**2 / sqrt(D)`` (see the module notes).

    Notes
    -----
    Evaluating ``k`` points costs ``O(k D)`` time and is vectorised in chunks.
    """

    def __init__(
        self,
        signal: float,
        length: float,
        *,
        seed: int | None = None,
        rng: np.random.Generator | None = None,
        n_features: int = DEFAULT_FEATURES,
    ) -> None:
        self.signal = _positive("signal", signal)
        self.length = _positive("length", length)
        if isinstance(n_features, bool) or not isinstance(n_features, int | np.integer):
            raise ValueError(f"n_features must be a positive int, got {n_features!r}")
        if n_features < 1:
            raise ValueError(f"n_features must be a positive int, got {n_features!r}")
        self.n_features = int(n_features)
        gen = resolve_rng(seed, rng)
        self._frequencies = gen.standard_normal((self.n_features, 2)) / self.length
        self._phases = gen.uniform(0.0, 2.0 * math.pi, self.n_features)
        self._weights = gen.standard_normal(self.n_features)
        self._scale = self.signal * math.sqrt(2.0 / self.n_features)

    def __repr__(self) -> str:
        return (
            f"GaussianField(signal={self.signal!r}, length={self.length!r}, "
            f"n_features={self.n_features})"
        )

    def _features(self, pts: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.cos(pts @ self._frequencies.T + self._phases)

    def value(self, points: ArrayLike) -> NDArray[np.float64]:
        """Field value at continuous positions.

        Parameters
        ----------
        points : array_like, shape (k, 2)
            Positions in metres (a single (2,) point is accepted).

        Returns
        -------
        numpy.ndarray, shape (k,)
        """
        pts = as_points(points)
        out = np.empty(len(pts))
        for start in range(0, len(pts), _CHUNK):
            chunk = pts[start : start + _CHUNK]
            out[start : start + len(chunk)] = self._features(chunk) @ self._weights
        return out * self._scale

    def on_grid(self, centres: ArrayLike) -> NDArray[np.float64]:
        """Field value at grid-cell centres (the ground truth behind the paper's err(y)).

        Parameters
        ----------
        centres : array_like, shape (N, 2), or an object with a ``centres`` attribute
            Cell centres in metres.
        """
        if hasattr(centres, "centres"):
            centres = centres.centres
        return self.value(as_points(centres, "centres"))

    def feature_kernel(self, a: ArrayLike, b: ArrayLike) -> NDArray[np.float64]:
        """Covariance of this sample given its frequencies and phases, ``K_D(a, b)``.

        This is the kernel the field is exactly Gaussian under once the features are fixed; it
        approaches the SE kernel ``signal**2 exp(-|a - b|^2 / (2 length**2))`` as ``D`` grows
        (Rahimi & Recht 2007).

        Returns
        -------
        numpy.ndarray, shape (len(a), len(b))
        """
        fa = self._features(as_points(a, "a"))
        fb = self._features(as_points(b, "b"))
        return (self._scale**2) * (fa @ fb.T)


class Sensor:
    """Noisy point sensor: the field at the true position plus Gaussian noise.

    Parameters
    ----------
    field : ScalarField
        Ground truth (anything with ``value(points) -> (k,)``).
    noise_std : float
        Standard deviation of the additive Gaussian measurement noise, >= 0. It plays the role of
        the GP noise hyperparameter the robots learn (Rasmussen & Williams 2006, eq. 2.20).
    rng : numpy.random.Generator or None
        Noise stream (give this robot its own, e.g. from ``SeedSequence(seed).spawn``).
    seed : int or None
        Alternative to ``rng``.
    """

    def __init__(
        self,
        field: ScalarField,
        noise_std: float,
        rng: np.random.Generator | None = None,
        *,
        seed: int | None = None,
    ) -> None:
        try:
            std = float(noise_std)
        except (TypeError, ValueError):
            raise ValueError(f"noise_std must be a number >= 0, got {noise_std!r}") from None
        if not math.isfinite(std) or std < 0.0:
            raise ValueError(f"noise_std must be a finite number >= 0, got {noise_std!r}")
        if not callable(getattr(field, "value", None)):
            raise ValueError(f"field must have a value(points) method, got {type(field).__name__}")
        self.field = field
        self.noise_std = std
        self._rng = resolve_rng(seed, rng)

    def measure(self, true_points: ArrayLike) -> NDArray[np.float64]:
        """Measurements ``m = f(x_true) + eta``, ``eta ~ N(0, noise_std^2)``, one per point.

        Parameters
        ----------
        true_points : array_like, shape (k, 2)
            The robot's true positions at the measurement instants (not its estimate).
        """
        pts = as_points(true_points, "true_points")
        values = np.asarray(self.field.value(pts), dtype=float)
        if self.noise_std > 0.0:
            values = values + self._rng.normal(0.0, self.noise_std, len(pts))
        return values


class FalseDataInjection:
    """False-data-injection attack on a compromised robot's sensor (paper section III-A).

    Each measurement is replaced by ``m_i^{k,a} = m_i^k + epsilon_i`` with an independent offset
    ``epsilon_i ~ U(low, high)`` (the paper's simulations draw epsilon from a uniform
    distribution, Section IV).

    Parameters
    ----------
    low, high : float
        Bounds of the uniform offset, ``low <= high`` (``low == high`` is a constant bias).
    rng : numpy.random.Generator or None
        Attack stream.
    seed : int or None
        Alternative to ``rng``.
    """

    def __init__(
        self,
        low: float,
        high: float,
        rng: np.random.Generator | None = None,
        *,
        seed: int | None = None,
    ) -> None:
        lo, hi = float(low), float(high)
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise ValueError(f"attack bounds must be finite, got low={low!r}, high={high!r}")
        if lo > hi:
            raise ValueError(f"attack bounds need low <= high, got low={low!r} > high={high!r}")
        self.low = lo
        self.high = hi
        self._rng = resolve_rng(seed, rng)

    def corrupt(self, values: ArrayLike, positions: ArrayLike | None = None) -> NDArray[np.float64]:
        """Return ``values + epsilon`` with ``epsilon ~ U(low, high)`` drawn per element
        (``positions``, where the readings were taken, do not matter to this attack)."""
        v = np.asarray(values, dtype=float)
        return v + self._rng.uniform(self.low, self.high, v.shape)


class SmoothBiasInjection:
    """A smooth, GP-shaped bias shared by colluding attackers (beyond the paper's U(a, b)).

    Each reading at position ``x`` is replaced by ``m^a = m + c + g(x)``: ``c ~ U(low, high)``
    is drawn once, and ``g`` is one sample of a zero-mean SE Gaussian process with signal scale
    ``signal`` and length scale ``length`` (a :class:`GaussianField`). One instance serves every
    attacker of a run, so the colluders report the same smooth distortion wherever they go:
    unlike independent offsets it does not show as extra noise between nearby readings, and
    readings of different attackers agree with each other.

    Parameters
    ----------
    low, high : float
        Bounds of the constant part ``c`` (``low == high``: fixed; ``0``: no constant part).
    signal, length : float
        Signal scale and length scale (m) of the smooth part ``g``, both > 0.
    rng : numpy.random.Generator or None
        The attack's stream (``c`` is drawn first, then ``g``).
    seed : int or None
        Alternative to ``rng``.
    n_features : int
        Random Fourier features of ``g`` (:class:`GaussianField`).
    """

    def __init__(
        self,
        low: float,
        high: float,
        signal: float,
        length: float,
        rng: np.random.Generator | None = None,
        *,
        seed: int | None = None,
        n_features: int = DEFAULT_FEATURES,
    ) -> None:
        lo, hi = float(low), float(high)
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise ValueError(f"attack bounds must be finite, got low={low!r}, high={high!r}")
        if lo > hi:
            raise ValueError(f"attack bounds need low <= high, got low={low!r} > high={high!r}")
        gen = resolve_rng(seed, rng)
        self.low, self.high = lo, hi
        self.offset = lo if lo == hi else float(gen.uniform(lo, hi))
        self.bias = GaussianField(signal, length, rng=gen, n_features=n_features)

    def __repr__(self) -> str:
        return (f"SmoothBiasInjection(offset={self.offset!r}, signal={self.bias.signal!r}, "
                f"length={self.bias.length!r})")

    def offsets(self, positions: ArrayLike) -> NDArray[np.float64]:
        """The bias ``c + g(x)`` at ``positions`` (k, 2)."""
        return self.offset + self.bias.value(positions)

    def corrupt(self, values: ArrayLike, positions: ArrayLike | None = None) -> NDArray[np.float64]:
        """Return ``values + c + g(positions)``; the positions are the true ones where the
        readings were taken (the attacker knows where it is).

        Raises
        ------
        ValueError
            Without ``positions``, or when they do not match ``values``.
        """
        v = np.asarray(values, dtype=float)
        if positions is None:
            raise ValueError("a smooth bias needs the positions of the readings, got None")
        pts = as_points(positions, "positions")
        if v.shape != (len(pts),):
            raise ValueError(f"values {v.shape} and positions {pts.shape} do not match; "
                             "expected (k,) and (k, 2)")
        return v + self.offsets(pts)


#: An attacker's false-data injection: the paper's independent offsets or a shared smooth bias.
Injection = FalseDataInjection | SmoothBiasInjection
