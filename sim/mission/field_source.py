"""The run's field by its source, and the hyperparameters its errors are scored against.

``[field] source = "gp"`` (the default) draws ``(s_k, l_k)`` uniformly from the configured
ranges and a :class:`~rmipp.sim.physics.field.GaussianField` with them (paper eq. 3): the
hyperparameters the robots' errors are scored against are the drawn ones. ``source = "raster"``
reads a :class:`~rmipp.sim.physics.raster.RasterField` (the window drawn per seed when
``crop_shape`` is set); a raster has no hyperparameters, so the reference is the full-field
maximum-likelihood fit of :mod:`rmipp.sim.mission.oracle` (one noisy reading at every free cell),
and the record names it (:data:`REFERENCES`). (The true field's values at the free cells, and
their cache, are :mod:`rmipp.sim.mission.truth`.)

The fit is warm-started at moment estimates of the window (:func:`moment_start`): the field's
standard deviation over the grid and the length scale whose SE correlation
``exp(-h^2 / (2 l^2))`` at one cell ``h`` equals the field's lag-one correlation. Started at the
prior length instead (3 m), the fit of c9961cd stopped on its lower bound l = 0.02 m on 2 of the
first 4 seeds of ``raster_terrain`` (log likelihood -673 against -287 at l = 1.05 m on seed 0);
from the moment start none of the first 12 did. The fit of db3853f restarts a fit that stops on a
bound and reaches the same optima from either start on those 4 seeds; the moment start stays, a
start near the optimum.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from rmipp.planning.grid import Grid
from rmipp.sim.mission.oracle import oracle_fit
from rmipp.sim.mission.scenario import Scenario
from rmipp.sim.mission.scenario.raster import raster_path
from rmipp.sim.physics.field import GaussianField, ScalarField
from rmipp.sim.physics.raster import RasterField, load_raster

__all__ = ["REFERENCES", "describe", "draw_truth", "moment_start", "raster_field", "reference_fit",
           "reference_name"]

#: What err(s_k) and err(l_k) are measured against, by field source.
REFERENCES = {"gp": "drawn", "raster": "full_field_fit"}


def reference_name(scenario: Scenario) -> str:
    """``"drawn"`` (GP fields) or ``"full_field_fit"`` (rasters): see :data:`REFERENCES`."""
    return REFERENCES["raster" if scenario.field.is_raster else "gp"]


def describe(field: ScalarField, signal: float, length: float) -> str:
    """One line on the run's field for the mission's log: its drawn ``(s_k, l_k)``, or a
    raster's window (whose reference is fitted once the grid is built)."""
    if isinstance(field, RasterField):
        return f"field raster window {list(field.crop)} (reference: the full-field fit)"
    return f"field s_k={signal:.3f} l_k={length:.3f}"


def draw_truth(
    scenario: Scenario, rng: np.random.Generator
) -> tuple[ScalarField, float, float]:
    """The field of a run and its drawn ``(s_k, l_k)`` (NaN for a raster: see
    :func:`reference_fit`), from the run's field stream ``rng``."""
    fc = scenario.field
    if not fc.is_raster:
        signal, length = fc.draw(rng)
        return GaussianField(signal, length, rng=rng, n_features=fc.features), signal, length
    return raster_field(scenario, rng), math.nan, math.nan


def raster_field(scenario: Scenario, rng: np.random.Generator) -> RasterField:
    """The scenario's raster field; with ``crop_shape`` its window's corner is drawn from
    ``rng`` uniformly over the raster."""
    fc = scenario.field
    values = load_raster(raster_path(fc.file or "", scenario.source), fc.array)
    crop = fc.crop
    if fc.crop_shape is not None:
        rows, cols = fc.crop_shape
        corner = (int(rng.integers(0, values.shape[0] - rows + 1)),
                  int(rng.integers(0, values.shape[1] - cols + 1)))
        crop = (*corner, rows, cols)
    return RasterField(
        values,
        scenario.world.size,
        mean=0.0 if fc.mean is None else fc.mean,
        std=1.0 if fc.std is None else fc.std,
        crop=crop,
        interpolation=fc.interpolation or "linear",
    )


def moment_start(values: NDArray[np.float64], cell_size: float) -> tuple[float, float]:
    """``(s, l)`` from a field on a ``(ny, nx)`` grid of cells of ``cell_size``: its standard
    deviation, and ``l = h / sqrt(-2 ln rho)`` from the lag-one correlation ``rho`` (mean of the
    x and y neighbours), the SE length scale with that correlation at ``h = cell_size``."""
    v = np.asarray(values, dtype=float)
    v = v - v.mean()
    var = float(v.var())
    if not var > 0:
        raise ValueError("a constant field has no moment estimate of (s, l)")
    rho = (np.mean(v[:, 1:] * v[:, :-1]) + np.mean(v[1:] * v[:-1])) / (2.0 * var)
    rho = float(np.clip(rho, 1e-6, 1.0 - 1e-6))
    return math.sqrt(var), cell_size / math.sqrt(-2.0 * math.log(rho))


def reference_fit(
    scenario: Scenario, seed: int, grid: Grid, field: RasterField
) -> tuple[float, float]:
    """The full-field fit ``(s_k, l_k)`` of a raster run over the free cells of ``grid``, the
    reference of its errors; the same memoised fit as the ``*_oracle`` errors
    (:func:`~rmipp.sim.mission.oracle.oracle_fit`), so for a raster the two coincide."""
    cells = grid.centres[grid.free_indices]
    everywhere = field.value(grid.centres).reshape(grid.shape)
    warm_signal, warm_length = moment_start(everywhere, grid.cell_size)
    fit = oracle_fit(scenario, seed, cells, field.value(cells), warm_signal, warm_length)
    return fit.signal, fit.length
