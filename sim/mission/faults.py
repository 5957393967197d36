"""Faults injected into a mission (the scenario's ``[faults]`` table) and how the team survives.

The mission loop calls :class:`MissionFaults` at named points; each hook gets what it reads as
arguments and returns what it decides, and with no fault configured every hook returns its input
at once, so the mission is unchanged, bit for bit:

- :meth:`~MissionFaults.before_drive` (before the robots drive an area): a failed robot, and a
  robot stuck in this area, get a one-cell path (they stay where they are);
- :meth:`~MissionFaults.after_drive` (when the drive ends): a robot whose failure time falls
  inside the area keeps only the readings taken before it, and :meth:`~MissionFaults.hold`
  puts its pose back where it was at that time;
- :meth:`~MissionFaults.roster` (as a meeting starts): who meets, the F' they tolerate and the
  rounds the radio is dark, for the one meeting path (:func:`rmipp.sim.mission.meeting.meet`:
  the retry protocol of Saldana et al. 2017 and consensus among the robots present, recorded
  like any meeting). With k robots present, W-MSR can tolerate at most ``F' = floor((k - 1) /
  2)`` attackers ((F'+1, F'+1)-robustness needs k >= 2F' + 1, LeBlanc et al. 2013, Thm. 6);
  when F' < F the meeting says so and proceeds with F'; :meth:`~MissionFaults.unprotected`
  settles a meeting with more attackers present than F';
- :meth:`~MissionFaults.after_meeting` (when the meeting is recorded) and
  :attr:`~MissionFaults.log`: what happened, one entry per fault event, for the result record.

Warnings go out through the ``warn`` callable each hook receives (the mission's event log).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rmipp.sim.mission.results import MeetingOutcome
from rmipp.sim.mission.scenario import FaultsConfig

__all__ = ["MissionFaults", "Reading", "Roster", "Warn"]

#: A reading as the drive reports it: true position (2,), estimated position (2,), time (s).
Reading = tuple[NDArray[np.float64], NDArray[np.float64], float]
#: Where a hook sends a warning (the mission's event log, at the current time).
Warn = Callable[[str], None]


@dataclass(frozen=True)
class Roster:
    """Who takes part in a meeting: the robots present, the F' they tolerate, dark rounds."""

    present: NDArray[np.intp]
    tolerated: int
    dark: int


class MissionFaults:
    """The faults of one mission and their record.

    Parameters
    ----------
    config : FaultsConfig
        The scenario's ``[faults]`` table.
    names : sequence of str
        The robots' names, for the messages.
    F : int
        Attackers the meetings tolerate without faults (``consensus.F``).
    max_rounds : int
        The round cap of a meeting (``consensus.max_rounds``); a blackout is at most that long.
    """

    def __init__(self, config: FaultsConfig, names: Sequence[str], F: int,
                 max_rounds: int) -> None:
        self.config = config
        self.names = tuple(names)
        self.n = len(self.names)
        self.F = F
        self.max_rounds = max_rounds
        self.fail_time = {f.robot: f.time for f in config.failures}
        self.blackout = {b.meeting: b.rounds for b in config.blackouts}
        self.stuck = {(s.robot, s.area) for s in config.stuck}
        self.failed: set[int] = set()  # robots whose failure has happened
        self.frozen: dict[int, tuple[NDArray[np.float64], NDArray[np.float64]]] = {}
        self.log: list[dict[str, Any]] = []

    @property
    def active(self) -> bool:
        """Whether any fault is configured."""
        return bool(self.config.any)

    def present(self) -> NDArray[np.intp]:
        """Indices of the robots whose radio still works."""
        return np.array([i for i in range(self.n) if i not in self.failed], dtype=np.intp)

    # ------------------------------------------------------------------ driving
    def before_drive(
        self, area: int, t: float, paths: list[NDArray[np.intp]], poses: NDArray[np.float64],
        est_poses: NDArray[np.float64], warn: Warn,
    ) -> tuple[list[NDArray[np.intp]], list[int]]:
        """The paths to drive in ``area`` and the robots a fault keeps stuck there.

        Failed robots and robots stuck in ``area`` stay at the first cell of their path; a
        robot whose failure time has come (``t``: the mission time now) fails here, at
        ``poses`` / ``est_poses``.
        """
        if not self.active:
            return paths, []
        out, stuck = list(paths), []
        for k in range(self.n):
            if k not in self.failed and self.fail_time.get(k, np.inf) <= t:
                self._fail(k, t, poses[k], est_poses[k], warn)
            if k in self.failed or (k, area) in self.stuck:
                out[k] = np.asarray(paths[k][:1])
            if (k, area) in self.stuck and k not in self.failed:
                stuck.append(k)
                warn(f"{self.names[k]} is stuck in area {area} (fault)")
                self.log.append({"kind": "stuck", "robot": k, "area": area, "t": t})
        return out, stuck

    def after_drive(
        self, t: float, readings: list[list[Reading]], poses: NDArray[np.float64],
        est_poses: NDArray[np.float64], warn: Warn,
    ) -> list[list[Reading]]:
        """The readings kept: none after a robot's failure inside the drive that ended at ``t``.

        ``poses`` / ``est_poses`` are those at the start of the drive (where a robot that
        fails before its first reading stays).
        """
        if not self.active:
            return readings
        kept_all = list(readings)
        for k, t_fail in self.fail_time.items():
            if k in self.failed or t_fail > t:
                continue
            kept = [r for r in readings[k] if r[2] <= t_fail]
            if kept:
                pose, estimate = kept[-1][0], kept[-1][1]
            else:
                pose, estimate = poses[k][:2], est_poses[k][:2]
            kept_all[k] = kept
            self._fail(k, t_fail, pose, estimate, warn)
        return kept_all

    def hold(self, poses: NDArray[np.float64], est_poses: NDArray[np.float64]) -> None:
        """Put failed robots back where they stopped (in ``poses`` / ``est_poses``, in place)."""
        for k, (pose, estimate) in self.frozen.items():
            poses[k, :2] = pose[:2]
            est_poses[k, :2] = estimate[:2]

    def _fail(self, k: int, t: float, pose: NDArray[np.float64],
              estimate: NDArray[np.float64], warn: Warn) -> None:
        self.failed.add(k)
        self.frozen[k] = (np.array(pose[:2], dtype=float), np.array(estimate[:2], dtype=float))
        warn(f"{self.names[k]} failed at t = {t:.1f} s (fault): stopped, radio silent")
        self.log.append(
            {"kind": "failure", "robot": k, "t": float(t), "position": [float(v) for v in pose[:2]]}
        )

    # ------------------------------------------------------------------ meetings
    def roster(self, area: int, warn: Warn) -> Roster:
        """Who meets at the end of ``area``, the F' they can tolerate and the dark rounds.

        Without faults: the whole team, ``F`` and 0. With k robots present W-MSR tolerates
        ``F' = min(F, floor((k - 1) / 2))``; a warning says when F' < F.
        """
        if not (self.failed or area in self.blackout):
            return Roster(np.arange(self.n, dtype=np.intp), self.F, 0)
        present = self.present()
        k, F = len(present), self.F
        f_eff = min(F, max((k - 1) // 2, 0))
        dark = min(self.blackout.get(area, 0), self.max_rounds)
        if f_eff < F:
            warn(
                f"meeting {area}: {k} robot(s) present; F = {F} can no longer be tolerated "
                f"(needs 2F + 1 = {2 * F + 1}); consensus proceeds assuming F = {f_eff}"
            )
            self.log.append({"kind": "tolerance_lost", "meeting": area, "present": k,
                             "F": F, "F_tolerated": f_eff})
        if dark:
            warn(f"meeting {area}: radio blackout for {dark} round(s) (fault)")
        return Roster(present, f_eff, dark)

    def unprotected(self, area: int, count: int, f_eff: int, behaviour: str,
                    warn: Warn) -> bool:
        """More compromised robots present than the meeting can tolerate: go on or skip.

        A ``"paper"`` attacker follows the protocol from corrupted data, so it takes part as
        an ordinary robot (its corrupted estimate goes in unfiltered: the guarantee is lost,
        and the warning says so; True). A stubborn or Byzantine one would need trimming that k
        robots cannot give: consensus is skipped and every robot keeps its estimate (False).
        """
        if behaviour == "paper":
            warn(
                f"meeting {area}: {count} compromised robot(s) present but only F = {f_eff} "
                "tolerable: consensus runs without the resilience guarantee"
            )
            self.log.append({"kind": "unprotected_consensus", "meeting": area})
            return True
        warn(
            f"meeting {area}: {count} {behaviour} robot(s) present but only "
            f"F = {f_eff} tolerable: consensus skipped, every robot keeps its estimate"
        )
        self.log.append({"kind": "consensus_skipped", "meeting": area})
        return False

    def after_meeting(self, area: int, roster: Roster, outcome: MeetingOutcome) -> None:
        """Record a meeting that faults touched (absent robots or a blackout)."""
        if len(roster.present) == self.n and not roster.dark:
            return
        self.log.append({
            "kind": "meeting", "meeting": area, "present": roster.present.tolist(),
            "F": self.F, "F_tolerated": roster.tolerated, "blackout_rounds": roster.dark,
            "rounds": int(outcome.rounds), "robust": bool(outcome.robust),
            "consensus_converged": outcome.consensus_converged,
            "consensus_iterations": outcome.consensus_iterations,
        })
