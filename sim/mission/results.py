"""The record of one mission: what every robot learned and what every meeting cost.

A :class:`MissionResult` is plain data (numbers, strings, lists) so that it can be written as
JSON and compared bit for bit between runs. The paper's metrics (Section IV, Table I):

* ``err(s_k) = |s_k_learned - s_k_true|`` and ``err(l_k) = |l_k_learned - l_k_true|`` for each
  robot's final hyperparameters;
* ``err(y)``: the mean absolute error between the robot's predicted GP mean and the true field
  over every location of interest (the free grid cells);

averaged over the well-behaving robots. Table II reports, for each meeting, the probability of
resilience P_r at the chosen subarea sb* and at a random subarea sb^r, and the number of
communication rounds #_t.

Wall-clock timings are kept apart in :attr:`MissionResult.timings`: they are the only field that
differs between two runs with the same scenario and seed, and :meth:`MissionResult.numbers`
leaves them out.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rmipp.sim.files import atomic_write_text

__all__ = ["MeetingOutcome", "MissionResult", "RobotOutcome", "write_json"]


@dataclass(frozen=True)
class RobotOutcome:
    """What one robot learned and how it moved.

    Attributes
    ----------
    name : str
    attacked : bool
        Compromised (its readings carry the false-data injection).
    signal, length : float
        Final hyperparameters ``s_k`` and ``l_k`` (after the last consensus).
    err_signal, err_length, err_field : float
        The paper's err(s_k), err(l_k) and err(y).
    rmse : float
        Root mean square error of the predicted mean over the free cells.
    mean_variance : float
        Mean posterior variance over the free cells (what the robot still does not know).
    measurements : int
        Readings the robot took itself (initial knowledge excluded).
    path_length : float
        Distance driven (m), from the true trajectory.
    tracking_error : float
        Mean cross-track error w.r.t. the commanded paths (m).
    localization_error : float
        Mean distance between the estimated and the true position (m).
    fits_converged : int
        Hyperparameter fits whose optimiser converged (one per meeting).
    fits_fallback : int
        Fits that could not run and kept the previous estimate.
    stuck : int
        Areas in which the robot reported it could not make progress (stuck or timed out).
    fits_bound : int
        Fits whose estimate still lay on a bound of the search box (or on the plateau of
        length scales too short to correlate two readings) after the restarts from the prior
        and the data's scale (:attr:`rmipp.planning.likelihood.fit.FitResult.on_bound`): where
        the box stopped the search, not a maximum of the likelihood. 0 in records written
        before it existed.
    parked : int
        Areas in which it gave its goal up after its recoveries and parked within 1.5 cells of
        it (a teammate held the goal, or its localisation kept it out; not stuck).
    recoveries : int
        Recoveries it started (stop for a fix, back off, replan; docs/navigation.md).
    waypoints_skipped : int
        Waypoints it gave up after its recoveries (no reading taken there).
    robot_contacts : int
        Contacts with another robot it began (physics: PyBullet's contact points between robot
        bodies; kinematic: its footprint disc began to overlap another's).
    err_signal_oracle, err_length_oracle : float
        ``|s_k - s_oracle|`` and ``|l_k - l_oracle|`` against the maximum-likelihood fit to one
        noisy reading at every free cell (:mod:`rmipp.sim.mission.oracle`): the error the
        algorithm adds to what the field itself determines.
    rel_err_signal, rel_err_length : float
        ``err(s_k) / s_k_true`` and ``err(l_k) / l_k_true``: comparable across fields.
    smse : float
        Mean squared error of the predicted mean over the variance of the true field on the free
        cells (R&W 2.5; 1 = no better than predicting the field's mean everywhere).
    nlpd : float
        Mean negative log predictive density of the true field under the robot's posterior
        marginals (R&W 2.5; :func:`rmipp.planning.scores.map_scores`).

    err_mean_reference : float
        ``mean |mu - mu_ref|`` over the free cells, ``mu_ref`` the GP mean of the robot's own
        readings under the reference ``(s_k, l_k)`` (:mod:`rmipp.planning.reference_errors`;
        0 when the robot's hyperparameters are the reference).
    bias_signal, bias_length : float
        Signed errors ``s_k - s_ref`` and ``l_k - l_ref``.

    The six from ``err_signal_oracle`` to ``nlpd`` and the last three default to NaN, and the
    four from ``parked`` to 0, so that records written before they existed still load.
    """

    name: str
    attacked: bool
    signal: float
    length: float
    err_signal: float
    err_length: float
    err_field: float
    rmse: float
    mean_variance: float
    measurements: int
    path_length: float
    tracking_error: float
    localization_error: float
    fits_converged: int
    fits_fallback: int
    stuck: int
    fits_bound: int = 0
    err_signal_oracle: float = math.nan
    err_length_oracle: float = math.nan
    rel_err_signal: float = math.nan
    rel_err_length: float = math.nan
    smse: float = math.nan
    nlpd: float = math.nan
    parked: int = 0
    recoveries: int = 0
    waypoints_skipped: int = 0
    robot_contacts: int = 0
    err_mean_reference: float = math.nan
    bias_signal: float = math.nan
    bias_length: float = math.nan


@dataclass(frozen=True)
class MeetingOutcome:
    """One meeting: where, how likely robust, how many rounds, what consensus did.

    Attributes
    ----------
    area : int
        The area whose end the meeting closes (the last one is the final meeting at the goals).
    subarea : int or None
        Chosen subarea sb* (None for the final meeting at the goals).
    planned_probability : float
        Expected P_r of the chosen subarea from the communication GPs (paper eqs. 6 and 9).
    planned_rounds : float
        Expected number of rounds there, E[min(T, cap)] (paper Section IV, #_t).
    random_subarea : int or None
        The random subarea sb^r drawn for comparison, and its scores below.
    random_probability, random_rounds : float
        P_r and expected rounds E[min(T, cap)] of sb^r from the communication GPs.
    random_rounds_realised : int
        Rounds the same retry protocol took at sb^r's best placement under the true radio
        (the counterfactual meeting).

    The planned and random fields are None for the final meeting at the goals, which is not
    chosen.
    probability : float
        P_r of the robots' actual positions under the true radio.
    rounds : int
        Communication rounds until the union of realised graphs was (F+1, F+1)-robust (or the
        cap).
    robust : bool
        The union became robust within the round cap. When False the meeting proceeded on the
        union it had.
    consensus_rule : str
    consensus_converged : bool
    consensus_iterations : int
    consensus_value : list of float
        Mean of the normal robots' (s_k, l_k) after consensus.
    """

    area: int
    subarea: int | None
    planned_probability: float | None
    planned_rounds: float | None
    random_subarea: int | None
    random_probability: float | None
    random_rounds: float | None
    random_rounds_realised: int | None
    probability: float
    rounds: int
    robust: bool
    consensus_rule: str
    consensus_converged: bool
    consensus_iterations: int
    consensus_value: list[float]


@dataclass(frozen=True)
class MissionResult:
    """The whole record of a run (JSON-serialisable with :meth:`to_dict`).

    ``oracle_signal`` and ``oracle_length`` are the full-field maximum-likelihood fit
    (:mod:`rmipp.sim.mission.oracle`) the ``*_oracle`` errors are measured against.
    ``reference_hyperparameters`` names what ``true_signal`` and ``true_length`` are:
    ``"drawn"`` (the GP field's own) or ``"full_field_fit"`` (a raster field's, equal to the
    oracle fit; :mod:`rmipp.sim.mission.field_source`); ``field_crop`` is a raster's window
    ``[row, col, rows, cols]``. Both are absent from the JSON of a GP field's run (whose
    record is as before they existed).
    """

    scenario: str
    seed: int
    rule: str
    backend: str
    n: int
    F: int
    attackers: list[int]
    true_signal: float
    true_length: float
    robots: list[RobotOutcome]
    meetings: list[MeetingOutcome]
    comm_map_error: float
    sim_time: float
    oracle_signal: float = math.nan
    oracle_length: float = math.nan
    reference_hyperparameters: str = "drawn"
    field_crop: list[int] | None = None
    #: Run-level baselines without fusion (``centralised_*`` of
    #: :mod:`rmipp.sim.mission.reference_scores`), top-level ``baselines`` in the JSON; a
    #: fusion run's come from :attr:`fusion`.
    baselines: dict[str, float] | None = None
    timings: dict[str, float] = field(default_factory=dict, compare=False)
    #: Fault events of a scenario with a ``[faults]`` table (sim.mission.faults); absent from
    #: the JSON when there were none.
    faults: list[dict[str, Any]] = field(default_factory=list)
    #: Map fusion (``[fusion]``, beyond the paper; :mod:`rmipp.sim.mission.fusion`): None
    #: when off, and then the record holds no fusion fields (the paper's record, unchanged).
    #: Otherwise ``{"per_robot": [...], "baselines": {...}, "record": {...}}``; in the JSON the
    #: per-robot scores (``rmse_fused``, ...) join each robot, ``baselines`` and ``fusion``
    #: are top-level fields.
    fusion: dict[str, Any] | None = None
    #: Robot-robot contacts begun in the run (pairs; physics: counted by PyBullet, kinematic:
    #: footprint overlaps; docs/navigation.md). 0 in records written before they were counted.
    robot_contacts: int = 0

    # ---------------------------------------------------------------- summaries
    @property
    def normal_robots(self) -> list[RobotOutcome]:
        return [r for r in self.robots if not r.attacked]

    def mean_over_normal(self, attribute: str) -> float | None:
        """Average of a :class:`RobotOutcome` attribute over the well-behaving robots."""
        return _mean([getattr(r, attribute) for r in self.normal_robots])

    @property
    def summary(self) -> dict[str, float | None]:
        """The paper's Table I and II figures for this run (None where nothing to average)."""
        held = [m for m in self.meetings if m.subarea is not None]
        mean = _mean
        return {
            "err_signal": self.mean_over_normal("err_signal"),
            "err_length": self.mean_over_normal("err_length"),
            "err_field": self.mean_over_normal("err_field"),
            "rmse": self.mean_over_normal("rmse"),
            "err_signal_oracle": self.mean_over_normal("err_signal_oracle"),
            "err_length_oracle": self.mean_over_normal("err_length_oracle"),
            "rel_err_signal": self.mean_over_normal("rel_err_signal"),
            "rel_err_length": self.mean_over_normal("rel_err_length"),
            "smse": self.mean_over_normal("smse"),
            "nlpd": self.mean_over_normal("nlpd"),
            "planned_probability": mean([m.planned_probability for m in held]),
            "planned_rounds": mean([m.planned_rounds for m in held]),
            "random_probability": mean([m.random_probability for m in held]),
            "random_rounds": mean([m.random_rounds for m in held]),
            "rounds": mean([float(m.rounds) for m in held]),
            "random_rounds_realised": mean([float(m.random_rounds_realised) for m in held]),
            "final_rounds": mean([float(m.rounds) for m in self.meetings if m.subarea is None]),
            "tracking_error": self.mean_over_normal("tracking_error"),
            "localization_error": self.mean_over_normal("localization_error"),
            # navigation (docs/navigation.md): robot-areas stuck or parked, contacts (pairs)
            "stuck": float(sum(r.stuck for r in self.robots)),
            "parked": float(sum(r.parked for r in self.robots)),
            "robot_contacts": float(self.robot_contacts),
        }

    # ---------------------------------------------------------------- serialisation
    def to_dict(self) -> dict[str, Any]:
        data = dataclasses.asdict(self)
        if not data["faults"]:
            data.pop("faults")  # records of missions without faults are as before
        if data["reference_hyperparameters"] == "drawn":  # GP fields: records as before
            data.pop("reference_hyperparameters")
            data.pop("field_crop")
        data["summary"] = self.summary
        baselines = data.pop("baselines")
        if baselines is not None:
            data["baselines"] = baselines
        fusion = data.pop("fusion")
        if fusion is not None:
            for robot, extra in zip(data["robots"], fusion["per_robot"], strict=True):
                robot.update(extra or {})
            data["baselines"] = fusion["baselines"]
            data["fusion"] = fusion["record"]
            fused = [e["rmse_fused"] for e in fusion["per_robot"] if e]
            data["summary"]["rmse_fused"] = _mean(fused)
        return data

    def numbers(self) -> dict[str, Any]:
        """:meth:`to_dict` without the wall-clock timings: equal for equal scenario and seed."""
        data = self.to_dict()
        data.pop("timings")
        return data

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> MissionResult:
        values = {k: v for k, v in data.items() if k not in ("summary", "baselines")}
        own = {f.name for f in dataclasses.fields(RobotOutcome)}
        values["robots"] = [RobotOutcome(**{k: v for k, v in r.items() if k in own})
                            for r in data["robots"]]
        if "fusion" in data:
            per_robot = [{k: v for k, v in r.items() if k not in own} or None
                         for r in data["robots"]]
            values["fusion"] = {"per_robot": per_robot, "baselines": data.get("baselines", {}),
                                "record": data["fusion"]}
        if "fusion" not in data and "baselines" in data:
            values["baselines"] = dict(data["baselines"])
        values["meetings"] = [MeetingOutcome(**m) for m in data["meetings"]]
        return cls(**values)


def _mean(values: list[Any]) -> float | None:
    return float(sum(values) / len(values)) if values else None


def _finite_or_none(obj: Any) -> Any:
    if isinstance(obj, float) and not math.isfinite(obj):
        return None if math.isnan(obj) else ("inf" if obj > 0 else "-inf")
    if isinstance(obj, dict):
        return {k: _finite_or_none(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_finite_or_none(v) for v in obj]
    return obj


def write_json(result: MissionResult, path: str | Path) -> Path:
    """Write ``result`` as JSON atomically (a temporary file renamed into place)."""
    target = Path(path)
    atomic_write_text(target, json.dumps(_finite_or_none(result.to_dict()), indent=2) + "\n")
    return target
