"""The ``[field]`` and ``[knowledge]`` tables: the unknown field and the robots' prior
knowledge of it."""

from typing import TYPE_CHECKING

from rmipp.sim.mission.scenario.values import boolean, integer, real, span, table

if TYPE_CHECKING:
    import numpy as np


@table
class FieldConfig:
    """The ``[field]`` table: the ground-truth field, a GP sample (paper eq. 3).

    Attributes
    ----------
    signal : (float, float)
        Range ``(low, high)`` of the signal scale s_k drawn uniformly per seed (> 0). A single
        number fixes it. Default (0.5, 1.5).
    length : (float, float)
        Range of the length scale l_k, metres (> 0). Default (2.0, 5.0).
    noise : float
        Standard deviation of the sensor noise (>= 0). Default 0.05.
    features : int
        Number of random Fourier features of the field sample (>= 1). Default 3000.
    """

    signal: span(real(0.0, lo_open=True)) = (0.5, 1.5)
    length: span(real(0.0, lo_open=True)) = (2.0, 5.0)
    noise: real(0.0) = 0.05
    features: integer(1) = 3000

    def draw(self, rng: "np.random.Generator") -> tuple[float, float]:
        """Draw ``(signal, length)`` uniformly from the configured ranges."""
        return (_draw(self.signal, rng), _draw(self.length, rng))


def _draw(interval: tuple[float, float], rng: "np.random.Generator") -> float:
    lo, hi = interval
    return lo if lo == hi else float(rng.uniform(lo, hi))


@table
class KnowledgeConfig:
    """The ``[knowledge]`` table: what the robots know before they move.

    The paper gives the robots "random initial knowledge about the environment" (Section IV):
    here a number of noisy measurements at random free cells, shared by all robots, and an
    initial hyperparameter guess.

    Attributes
    ----------
    pilot_measurements : int
        Random initial measurements (>= 0, at most the number of free cells). Default 15.
    prior_signal, prior_length, prior_noise : float
        Initial guess of s_k, l_k (metres) and the noise standard deviation (all > 0).
        Defaults 1.0, 3.0, 0.1.
    fit_restarts : int
        Random restarts of the hyperparameter fit (>= 0). Default 2.
    fit_noise : bool
        Also fit the noise level (otherwise it stays at prior_noise). Default false.
    """

    pilot_measurements: integer(0) = 15
    prior_signal: real(0.0, lo_open=True) = 1.0
    prior_length: real(0.0, lo_open=True) = 3.0
    prior_noise: real(0.0, lo_open=True) = 0.1
    fit_restarts: integer(0) = 2
    fit_noise: boolean = False
