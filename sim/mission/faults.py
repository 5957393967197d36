"""Faults injected into a mission (the scenario's ``[faults]`` table) and how the team survives.

The mission loop calls four hooks of :class:`MissionFaults`; with no fault configured every hook
returns at once and the mission is unchanged, bit for bit.

- :meth:`~MissionFaults.before_drive`: a failed robot, and a robot stuck in this area, get a
  one-cell path (they stay where they are);
- :meth:`~MissionFaults.after_drive`: a robot whose failure time falls inside the area keeps
  only the readings taken before it, and its pose is frozen where it was at that time;
- :meth:`~MissionFaults.meet`: a meeting with absent robots or a radio blackout runs the retry
  protocol (Saldana et al. 2017: rounds until the union of the realised graphs is robust) and
  consensus among the robots present. With k robots present, W-MSR can tolerate at most
  ``F' = floor((k - 1) / 2)`` attackers ((F'+1, F'+1)-robustness needs k >= 2F' + 1, LeBlanc et
  al. 2013, Thm. 6); when F' < F the meeting says so and proceeds with F';
- :attr:`~MissionFaults.log`: what happened, one entry per fault event, for the result record.
"""

from __future__ import annotations

import logging
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rmipp.resilience.consensus import run_consensus
from rmipp.resilience.probability import probability_rs_robust
from rmipp.resilience.robustness import is_rs_robust
from rmipp.sim.mission.meeting import capped_rounds, make_attacker
from rmipp.sim.mission.results import MeetingOutcome
from rmipp.sim.mission.scenario import FaultsConfig

__all__ = ["MissionFaults"]

log = logging.getLogger(__name__)


class MissionFaults:
    """The faults of one mission and their record.

    Parameters
    ----------
    config : FaultsConfig
        The scenario's ``[faults]`` table.
    n : int
        Team size.
    """

    def __init__(self, config: FaultsConfig, n: int) -> None:
        self.config = config
        self.n = n
        self.fail_time = {f.robot: f.time for f in config.failures}
        self.blackout = {b.meeting: b.rounds for b in config.blackouts}
        self.stuck = {(s.robot, s.area) for s in config.stuck}
        self.failed: set[int] = set()  # robots whose failure has happened
        self.frozen: dict[int, tuple[NDArray[np.float64], NDArray[np.float64]]] = {}
        self.log: list[dict[str, Any]] = []

    @property
    def active(self) -> bool:
        return self.config.any

    def present(self) -> NDArray[np.intp]:
        """Indices of the robots whose radio still works."""
        return np.array([i for i in range(self.n) if i not in self.failed], dtype=np.intp)

    # ------------------------------------------------------------------ driving
    def before_drive(self, mission: Any, area: int, paths: list[NDArray[np.intp]]) -> list:
        """Failed robots and robots stuck in ``area`` stay at the first cell of their path."""
        if not self.active:
            return paths
        out = list(paths)
        for k in range(self.n):
            if k not in self.failed and self.fail_time.get(k, np.inf) <= mission.t:
                self._fail(mission, k, mission.t, mission.poses[k], mission.est_poses[k])
            if k in self.failed or (k, area) in self.stuck:
                out[k] = np.asarray(paths[k][:1])
            if (k, area) in self.stuck and k not in self.failed:
                mission.robots[k].stuck += 1
                mission.event(f"{mission.names[k]} is stuck in area {area} (fault)", "WARN")
                self.log.append({"kind": "stuck", "robot": k, "area": area, "t": mission.t})
        return out

    def after_drive(self, mission: Any, start: float, readings: list[list[tuple]]) -> None:
        """Drop the readings a robot would have taken after failing in this area."""
        if not self.active:
            return
        for k, t_fail in self.fail_time.items():
            if k in self.failed or t_fail > mission.t:
                continue
            kept = [r for r in readings[k] if r[2] <= t_fail]
            if kept:
                pose, estimate = kept[-1][0], kept[-1][1]
            else:
                pose, estimate = mission.poses[k][:2], mission.est_poses[k][:2]
            readings[k][:] = kept
            self._fail(mission, k, t_fail, pose, estimate)

    def freeze_poses(self, mission: Any) -> None:
        """Put failed robots back where they stopped."""
        for k, (pose, estimate) in self.frozen.items():
            mission.poses[k, :2] = pose[:2]
            mission.est_poses[k, :2] = estimate[:2]

    def _fail(self, mission: Any, k: int, t: float, pose: Any, estimate: Any) -> None:
        self.failed.add(k)
        self.frozen[k] = (np.array(pose[:2], dtype=float), np.array(estimate[:2], dtype=float))
        mission.event(
            f"{mission.names[k]} failed at t = {t:.1f} s (fault): stopped, radio silent", "WARN"
        )
        self.log.append(
            {"kind": "failure", "robot": k, "t": float(t), "position": [float(v) for v in pose[:2]]}
        )

    # ------------------------------------------------------------------ meetings
    def _beyond_tolerance(
        self, m: Any, area: int, attackers: dict[int, Any], f_eff: int
    ) -> dict[int, Any] | None:
        """More compromised robots present than the meeting can tolerate.

        A ``"paper"`` attacker follows the protocol from corrupted data, so it takes part as
        an ordinary robot (its corrupted estimate goes in unfiltered: the guarantee is lost,
        and the event says so). A stubborn or Byzantine one would need trimming that k robots
        cannot give: consensus is skipped and every robot keeps its own estimate (None).
        """
        if m.sc.attack.behaviour == "paper":
            m.event(
                f"meeting {area}: {len(attackers)} compromised robot(s) present but only "
                f"F = {f_eff} tolerable: consensus runs without the resilience guarantee",
                "WARN",
            )
            self.log.append({"kind": "unprotected_consensus", "meeting": area})
            return {}
        m.event(
            f"meeting {area}: {len(attackers)} {m.sc.attack.behaviour} robot(s) present but "
            f"only F = {f_eff} tolerable: consensus skipped, every robot keeps its estimate",
            "WARN",
        )
        self.log.append({"kind": "consensus_skipped", "meeting": area})
        return None

    def affects(self, area: int) -> bool:
        """True when the meeting of ``area`` has absent robots or a blackout."""
        return bool(self.failed) or area in self.blackout

    def meet(self, mission: Any, area: int) -> None:
        """A meeting among the robots present, after any blackout rounds (see module notes)."""
        m, sc = mission, mission.sc
        rng = np.random.default_rng(m.streams["rounds"].spawn(1)[0])
        present = self.present()
        k = len(present)
        f_eff = min(m.F, max((k - 1) // 2, 0))
        cap = sc.consensus.max_rounds
        dark = min(self.blackout.get(area, 0), cap)
        if f_eff < m.F:
            m.event(
                f"meeting {area}: {k} robot(s) present; F = {m.F} can no longer be tolerated "
                f"(needs 2F + 1 = {2 * m.F + 1}); consensus proceeds assuming F = {f_eff}",
                "WARN",
            )
        if dark:
            m.event(f"meeting {area}: radio blackout for {dark} round(s) (fault)", "WARN")
        positions = m.poses[present, :2].copy()
        rounds, robust, actual = 0, False, float("nan")
        union = np.zeros((k, k), dtype=bool)
        with m.timer("communication"):
            if k >= 2:
                true_p = m.radio.probability_matrix(positions, m.world.count_obstacles)
                graphs = m.radio.sample_graph(positions, m.world.count_obstacles, rng, rounds=cap)
                graphs[:dark] = False
                for j in range(cap):
                    union |= graphs[j]
                    rounds = j + 1
                    if j >= dark and is_rs_robust(union, f_eff + 1, f_eff + 1):
                        robust = True
                        break
                actual = probability_rs_robust(
                    true_p, f_eff + 1, f_eff + 1, method=sc.planning.probability_method,
                    samples=sc.planning.probability_samples, seed=rng,
                ).value
        if k >= 2 and not robust:
            m.event(
                f"meeting {area}: union not ({f_eff + 1},{f_eff + 1})-robust after {rounds} "
                "rounds; consensus proceeds on the union it has",
                "WARN",
            )
        converged, iterations, value = False, 0, [float("nan"), float("nan")]
        rule = m.rule
        if k >= 2:
            with m.timer("consensus"):
                initial = np.array([[m.robots[i].hyper.signal, m.robots[i].hyper.length]
                                    for i in present])
                attackers = {
                    j: make_attacker(
                        sc.attack.behaviour, initial[j], stubborn_value=sc.attack.stubborn_value,
                        byzantine_factors=sc.attack.byzantine_factors,
                    )
                    for j, i in enumerate(present)
                    if m.attacked[i]
                }
                if len(attackers) > f_eff:
                    attackers = self._beyond_tolerance(m, area, attackers, f_eff)
                result = None if attackers is None else run_consensus(
                    initial, union, F=f_eff, rule=rule, window=1, attackers=attackers,
                    max_rounds=sc.consensus.iterations, tol=sc.consensus.tolerance,
                    seed=int(m.streams["consensus"].spawn(1)[0].generate_state(1)[0]),
                )
                for i, (signal, length) in zip(
                    present, initial if result is None else result.final, strict=True
                ):
                    robot = m.robots[i]
                    robot.hyper = robot.hyper.replace(
                        signal=float(max(signal, 1e-3)), length=float(max(length, 1e-3))
                    )
            if result is not None:
                converged, iterations = bool(result.converged), int(result.rounds)
                value = [float(v) for v in result.consensus_value]
        else:
            m.event(f"meeting {area}: {k} robot(s) present, no consensus possible", "WARN")
        choice = m._choice(area)
        random = None if choice is None else choice.scores[m.random_subareas[area]]
        random_realised = None
        if random is not None:
            spot = m.grid.centres[random.placements[random.best]]
            random_realised = m._retry(spot, rng).rounds
        m.meetings.append(
            MeetingOutcome(
                area=area,
                subarea=None if choice is None else int(choice.chosen),
                planned_probability=None if choice is None else choice.chosen_score.mean,
                planned_rounds=(
                    None if choice is None else capped_rounds(choice.chosen_score, float(cap))
                ),
                random_subarea=None if random is None else random.subarea,
                random_probability=None if random is None else random.mean,
                random_rounds=None if random is None else capped_rounds(random, float(cap)),
                random_rounds_realised=random_realised,
                probability=float(actual),
                rounds=int(rounds),
                robust=robust,
                consensus_rule=rule,
                consensus_converged=converged,
                consensus_iterations=iterations,
                consensus_value=value,
            )
        )
        self.log.append({
            "kind": "meeting", "meeting": area, "present": present.tolist(),
            "F": m.F, "F_tolerated": f_eff, "blackout_rounds": dark, "rounds": int(rounds),
            "robust": robust,
        })
        m.event(
            f"meeting {area}: {k} of {self.n} present, {rounds} round(s), robust={robust}, "
            f"{rule} -> s_k={value[0]:.3f} l_k={value[1]:.3f}"
        )
