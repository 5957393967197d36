"""The ``[field]`` and ``[knowledge]`` tables: the unknown field and the robots' prior
knowledge of it."""

from typing import TYPE_CHECKING

from rmipp.sim.mission.scenario.values import (
    boolean,
    choice,
    free_text,
    integer,
    optional,
    real,
    span,
    table,
    vector,
)

if TYPE_CHECKING:
    import numpy as np


@table
class FieldConfig:
    """The ``[field]`` table: the ground-truth field, a GP sample (paper eq. 3) or a raster.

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
    source : str or None
        ``"gp"`` (or absent, the default): a GP sample with ``signal`` and ``length``.
        ``"raster"``: the field read from ``file`` (:mod:`rmipp.sim.physics.raster`), cropped,
        standardised to ``mean`` and ``std``, stretched over the world and interpolated; the
        robots' errors are scored against the full-field maximum-likelihood fit.
    file : str or None
        The raster (``.npy``, ``.npz``, ``.csv``, ``.tif`` with tifffile): an absolute path, or
        relative to the scenario file's folder, or to the shipped scenarios' folder.
    array : str or None
        The array's name in an ``.npz`` holding several.
    crop : (int, int, int, int) or None
        ``[row, col, rows, cols]``: the window of the raster to use. Default: all of it.
    crop_shape : (int, int) or None
        ``[rows, cols]``: a window of this shape at a corner drawn per seed (from the field
        stream), so that every seed sees another piece of the raster. Not with ``crop``.
    mean, std : float or None
        Mean and standard deviation the window is standardised to. Defaults 0 and 1.
    interpolation : str or None
        ``"linear"`` (default) or ``"cubic"`` between the raster's cell centres.
    """

    signal: span(real(0.0, lo_open=True)) = (0.5, 1.5)
    length: span(real(0.0, lo_open=True)) = (2.0, 5.0)
    noise: real(0.0) = 0.05
    features: integer(1) = 3000
    source: optional(choice("gp", "raster")) = None
    file: optional(free_text) = None
    array: optional(free_text) = None
    crop: optional(vector(4, integer(0), "integers >= 0 [row, col, rows, cols]")) = None
    crop_shape: optional(vector(2, integer(2), "integers >= 2 [rows, cols]")) = None
    mean: optional(real()) = None
    std: optional(real(0.0, lo_open=True)) = None
    interpolation: optional(choice("linear", "cubic")) = None

    @property
    def is_raster(self) -> bool:
        """The field is read from a raster file (``source = "raster"``)."""
        return self.source == "raster"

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
