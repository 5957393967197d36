"""The ``[field]`` and ``[knowledge]`` tables: the unknown field and the robots' prior
knowledge of it."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rmipp.sim.mission.scenario.checks import (
    _Bool,
    _Choice,
    _Int,
    _meta,
    _Optional,
    _Range,
    _Real,
    _Text,
    _Vector,
)


@dataclass(frozen=True, slots=True)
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

    signal: tuple[float, float] = field(
        default=(0.5, 1.5), metadata=_meta(_Range(_Real(0.0, lo_open=True)))
    )
    length: tuple[float, float] = field(
        default=(2.0, 5.0), metadata=_meta(_Range(_Real(0.0, lo_open=True)))
    )
    noise: float = field(default=0.05, metadata=_meta(_Real(0.0)))
    features: int = field(default=3000, metadata=_meta(_Int(1)))
    source: str | None = field(default=None, metadata=_meta(_Optional(_Choice("gp", "raster"))))
    file: str | None = field(default=None, metadata=_meta(_Optional(_Text())))
    array: str | None = field(default=None, metadata=_meta(_Optional(_Text())))
    crop: tuple[int, int, int, int] | None = field(
        default=None,
        metadata=_meta(_Optional(_Vector(4, _Int(0), "integers >= 0 [row, col, rows, cols]"))),
    )
    crop_shape: tuple[int, int] | None = field(
        default=None, metadata=_meta(_Optional(_Vector(2, _Int(2), "integers >= 2 [rows, cols]")))
    )
    mean: float | None = field(default=None, metadata=_meta(_Optional(_Real())))
    std: float | None = field(
        default=None, metadata=_meta(_Optional(_Real(0.0, lo_open=True)))
    )
    interpolation: str | None = field(
        default=None, metadata=_meta(_Optional(_Choice("linear", "cubic")))
    )

    @property
    def is_raster(self) -> bool:
        """The field is read from a raster file (``source = "raster"``)."""
        return self.source == "raster"

    def draw(self, rng: np.random.Generator) -> tuple[float, float]:
        """Draw ``(signal, length)`` uniformly from the configured ranges."""
        return (_draw(self.signal, rng), _draw(self.length, rng))


def _draw(interval: tuple[float, float], rng: np.random.Generator) -> float:
    lo, hi = interval
    return lo if lo == hi else float(rng.uniform(lo, hi))


@dataclass(frozen=True, slots=True)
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

    pilot_measurements: int = field(default=15, metadata=_meta(_Int(0)))
    prior_signal: float = field(default=1.0, metadata=_meta(_Real(0.0, lo_open=True)))
    prior_length: float = field(default=3.0, metadata=_meta(_Real(0.0, lo_open=True)))
    prior_noise: float = field(default=0.1, metadata=_meta(_Real(0.0, lo_open=True)))
    fit_restarts: int = field(default=2, metadata=_meta(_Int(0)))
    fit_noise: bool = field(default=False, metadata=_meta(_Bool()))
