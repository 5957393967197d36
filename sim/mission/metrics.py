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
  :func:`rmipp.planning.scores.map_scores` (whose ``mae`` is err(y));
* ``err_mean_reference``, ``bias_signal``, ``bias_length``: err(y) against the GP mean of the
  robot's own readings under the reference hyperparameters, and the signed hyperparameter
  errors (:mod:`rmipp.sim.mission.reference_scores`).

Per run, a run without ``[fusion]`` gets the centralised honest GP's ``baselines``
(:func:`~rmipp.sim.mission.reference_scores.centralised_baseline`; a fusion run's come from the
fusion, the same GP). For a raster field the reference hyperparameters are its full-field fit
(:mod:`rmipp.sim.mission.field_source`), named in the record.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import NDArray

from rmipp.planning.gp import GPPosterior
from rmipp.planning.scores import map_scores
from rmipp.sim.mission.field_source import reference_name
from rmipp.sim.mission.oracle import OracleFit, oracle_fit
from rmipp.sim.mission.reference_scores import centralised_baseline, robot_reference_errors
from rmipp.sim.mission.report import Reporter
from rmipp.sim.mission.results import MissionResult, RobotOutcome
from rmipp.sim.mission.state import MissionState, Offline, RobotState
from rmipp.sim.physics.raster import RasterField

__all__ = ["ERRORS", "mission_result", "robot_errors", "score_robot", "score_team"]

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
        fits_bound=robot.fits_bound,
        parked=robot.parked,
        recoveries=robot.recoveries,
        waypoints_skipped=robot.skipped,
        robot_contacts=robot.robot_contacts,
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


def score_team(
    off: Offline, st: MissionState, report: Reporter
) -> tuple[list[RobotOutcome], OracleFit]:
    """err(s_k), err(l_k), err(y) of every robot (paper Section IV), its other readings
    (:func:`~rmipp.sim.mission.reference_scores.robot_reference_errors`) and the oracle fit
    they are also compared with; every robot's errors go to a listening observer."""
    cells = off.world.grid.centres[off.world.free]
    with st.timer("oracle"):
        oracle = oracle_fit(off.scenario, off.seed, cells, off.truth, off.true_signal,
                            off.true_length)
    outcomes = []
    for i, robot in enumerate(st.robots):
        outcome = score_robot(robot, robot.posterior(), cells, off.truth, off.true_signal,
                              off.true_length, oracle)
        outcome = dataclasses.replace(outcome, **robot_reference_errors(
            robot, cells, off.true_signal, off.true_length))
        outcomes.append(outcome)
        if report.listening:
            report.observer.on_robot_metrics(t=st.t, robot=i, metrics=robot_errors(outcome))
    return outcomes, oracle


def mission_result(off: Offline, st: MissionState, report: Reporter) -> MissionResult:
    """The record of the run (:func:`score_team` and the meetings so far); the team metrics go
    to a listening observer."""
    robots, oracle = score_team(off, st, report)
    with st.timer("baselines"):  # a fusion run's come from the fusion (the same GP)
        baselines = None if st.fusion is not None else centralised_baseline(
            off.scenario, off.seed, st.robots, off.attacked, off.world.grid.centres,
            off.world.free, off.truth)
    observer = report.observer if report.listening else None
    result = MissionResult(
        scenario=off.scenario.name,
        seed=off.seed,
        rule=off.rule,
        backend=off.scenario.motion.backend,
        n=off.n,
        F=off.F,
        attackers=list(off.attackers),
        true_signal=float(off.true_signal),
        true_length=float(off.true_length),
        robots=robots,
        meetings=st.meetings,
        comm_map_error=off.world.comm_error,
        sim_time=float(st.t),
        oracle_signal=oracle.signal,
        oracle_length=oracle.length,
        reference_hyperparameters=reference_name(off.scenario),
        baselines=baselines,
        field_crop=list(off.field.crop) if isinstance(off.field, RasterField) else None,
        timings=dict(st.timer.seconds),
        faults=list(st.faults.log),
        # every contact is counted by both its robots
        robot_contacts=sum(r.robot_contacts for r in st.robots) // 2,
        fusion=None if st.fusion is None else st.fusion.finish(st.robots, observer, st.t),
    )
    if report.listening:
        report.observer.on_metrics(t=st.t, metrics=result.summary)
    return result
