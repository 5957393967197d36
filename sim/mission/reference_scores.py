"""The other readings of err(y) and of the hyperparameter errors, for every run's record.

Per robot (:func:`robot_reference_errors`): ``err_mean_reference``, ``bias_signal`` and
``bias_length`` of :mod:`rmipp.planning.reference_errors`, against the run's reference
hyperparameters (the drawn ones of a GP field, the full-field fit of a raster:
:mod:`rmipp.sim.mission.field_source`). Per run (:func:`centralised_baseline`): the centralised
honest GP's map scores, ``centralised_mae``, ``centralised_rmse``, ``centralised_smse`` and
``centralised_nlpd``, built exactly as the fusion baseline builds it
(:mod:`rmipp.sim.mission.fusion`: the pilot readings then every honest robot's readings in robot
order, a fit without restarts from the first honest robot's hyperparameters rounded to four
digits with the prior noise, the fusion's fit stream), so that a run with ``[fusion]`` and one
without give the same baseline. Computing them draws from no mission stream: every other
number of the run is unchanged.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from rmipp.planning.reference_errors import (
    centralised_gp,
    err_mean_reference,
    hyperparameter_bias,
)
from rmipp.planning.scores import map_scores
from rmipp.sim.mission.fusion import FUSION_TAG, _rounded
from rmipp.sim.mission.scenario import Scenario
from rmipp.sim.mission.state import RobotState

__all__ = ["REFERENCE_ERRORS", "centralised_baseline", "robot_reference_errors"]

#: The per-robot record keys :func:`robot_reference_errors` fills.
REFERENCE_ERRORS = ("err_mean_reference", "bias_signal", "bias_length")


def robot_reference_errors(
    robot: RobotState, cells: NDArray[np.float64], reference_signal: float,
    reference_length: float,
) -> dict[str, float]:
    """:data:`REFERENCE_ERRORS` of one robot over ``cells`` (the free cell centres)."""
    x, y = robot.data()
    bias_signal, bias_length = hyperparameter_bias(robot.hyper, reference_signal,
                                                   reference_length)
    return {
        "err_mean_reference": err_mean_reference(x, y, robot.hyper, reference_signal,
                                                 reference_length, cells),
        "bias_signal": bias_signal,
        "bias_length": bias_length,
    }


def centralised_baseline(
    scenario: Scenario,
    seed: int,
    robots: Sequence[RobotState],
    attacked: Sequence[bool],
    centres: NDArray[np.float64],
    free: NDArray[np.intp],
    truth: NDArray[np.float64],
) -> dict[str, float]:
    """The centralised honest GP's scores against ``truth`` at the ``free`` cells (empty when
    every robot is compromised)."""
    honest = [i for i, bad in enumerate(attacked) if not bad]
    if not honest:
        return {}
    pilot = robots[honest[0]]
    xs = [pilot.positions[0], *(p for i in honest for p in robots[i].positions[1:])]
    ys = [pilot.values[0], *(v for i in honest for v in robots[i].values[1:])]
    kn = scenario.knowledge
    start = _rounded(pilot.hyper).replace(noise=kn.prior_noise)
    posterior, _ = centralised_gp(np.concatenate(xs), np.concatenate(ys), start,
                                  fit_noise=kn.fit_noise,
                                  rng=np.random.default_rng([seed, FUSION_TAG]))
    mean, var = posterior.predict(centres, return_var=True)
    scores = map_scores(mean[free], var[free], truth)
    return {f"centralised_{k}": v for k, v in scores.as_dict().items()}
