"""Scoring a mission: the paper's err(s_k), err(l_k) and err(y) per robot, and stage timings.

Section IV of the paper scores every robot by its final hyperparameters against the true ones,
``err(s_k) = |s_k - s_k_true|`` and ``err(l_k) = |l_k - l_k_true|``, and its map by
``err(y)``, the mean absolute error of its GP posterior mean (paper eq. 1) against the true field
over the locations of interest (the free cells); Table I averages them over the well-behaving
robots (:meth:`MissionResult.summary`).

Beside the paper's metrics every robot gets (one reading each of the paper's "absolute error at
every location", see ``docs/experiments.md``):

* ``err_signal_oracle``, ``err_length_oracle``: the hyperparameter errors against the
  full-field maximum-likelihood fit (:mod:`rmipp.sim.mission.oracle`) instead of the drawn
  values;
* ``rel_err_signal``, ``rel_err_length``: err(s_k) / s_k_true and err(l_k) / l_k_true;
* ``rmse``, ``smse``, ``nlpd`` of the map, from the project's one scoring definition
  :func:`rmipp.planning.scores.map_scores` (whose ``mae`` is err(y)).
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
from numpy.typing import NDArray

from rmipp.planning.gp import GPPosterior
from rmipp.planning.scores import map_scores
from rmipp.sim.mission.oracle import OracleFit
from rmipp.sim.mission.results import RobotOutcome
from rmipp.sim.mission.setup import RobotState

__all__ = ["ERRORS", "Timer", "robot_errors", "score_robot"]

#: The per-robot errors the observer receives at the end of a mission.
ERRORS = (
    "err_signal",
    "err_length",
    "err_field",
    "rmse",
    "err_signal_oracle",
    "err_length_oracle",
    "rel_err_signal",
    "rel_err_length",
    "smse",
    "nlpd",
)


class Timer:
    """Wall-clock seconds per mission stage (reported only, never used in a decision)."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}

    @contextmanager
    def __call__(self, stage: str) -> Iterator[None]:
        start = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[stage] = self.seconds.get(stage, 0.0) + time.perf_counter() - start


def score_robot(
    robot: RobotState,
    posterior: GPPosterior,
    cells: NDArray[np.float64],
    truth: NDArray[np.float64],
    true_signal: float,
    true_length: float,
    oracle: OracleFit | None = None,
) -> RobotOutcome:
    """One robot's outcome: err(s_k), err(l_k), err(y), map scores, variance, driving records.

    Parameters
    ----------
    robot : its final knowledge and records.
    posterior : the robot's GP posterior (:func:`rmipp.planning.gp.condition`, paper eq. 1-2).
    cells : (k, 2) locations of interest (the free cell centres).
    truth : (k,) true field values there.
    true_signal, true_length : the true s_k and l_k.
    oracle : the full-field fit (:func:`rmipp.sim.mission.oracle.oracle_fit`); without it the
        ``*_oracle`` errors are NaN.
    """
    mean, var = posterior.predict(cells, return_var=True)
    scores = map_scores(mean, var, truth)
    signal, length = robot.hyper.signal, robot.hyper.length
    nan = float("nan")
    return RobotOutcome(
        name=robot.name,
        attacked=robot.attacked,
        signal=robot.hyper.signal,
        length=robot.hyper.length,
        err_signal=abs(robot.hyper.signal - true_signal),
        err_length=abs(robot.hyper.length - true_length),
        err_field=scores.mae,
        rmse=scores.rmse,
        mean_variance=float(var.mean()),
        measurements=robot.own_readings,
        path_length=float(robot.distance),
        tracking_error=float(np.mean(robot.tracking)) if robot.tracking else 0.0,
        localization_error=float(np.mean(robot.localization)) if robot.localization else 0.0,
        fits_converged=robot.fits_converged,
        fits_fallback=robot.fits_fallback,
        stuck=robot.stuck,
        err_signal_oracle=nan if oracle is None else abs(signal - oracle.signal),
        err_length_oracle=nan if oracle is None else abs(length - oracle.length),
        rel_err_signal=abs(signal - true_signal) / true_signal,
        rel_err_length=abs(length - true_length) / true_length,
        smse=scores.smse,
        nlpd=scores.nlpd,
    )


def robot_errors(outcome: RobotOutcome) -> dict[str, float]:
    """The :data:`ERRORS` of one robot's outcome, by name."""
    return {key: float(getattr(outcome, key)) for key in ERRORS}
