"""What a recording keeps and logs about the meetings: communication rounds, consensus runs,
their exchanges and the meetings' records (paper Sec. IV, Algorithm 1 line 12).

:class:`MeetingLog` holds the state across the calls of one meeting (its rounds so far, its
consensus history) and across meetings (the ``comm_round`` numbering, the step series' times);
:class:`~rmipp.sim.mission.recording.recorder.RerunRecorder` checks the time and delegates. The
entities are described in :mod:`.comm`, :mod:`.consensus`, :mod:`.wmsr` and :mod:`.bars`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import numpy as np
import rerun as rr

from rmipp.sim.mission.recording.bars import log_meeting_bars
from rmipp.sim.mission.recording.comm import log_round
from rmipp.sim.mission.recording.consensus import (
    log_meeting,
    log_outcome,
    log_truth,
    step_width,
)
from rmipp.sim.mission.recording.style import COMM_ROUND_STRIDE, check_array
from rmipp.sim.mission.recording.wmsr import log_wmsr_chart, wmsr_markdown

__all__ = ["MeetingLog", "Team"]


class Team:
    """The robots as the recording shows them: entity names, display names, labels (with
    ``(attacked)``), colours, attacked flags; the planned P_r per area and the field's truth."""

    def __init__(self, names: list[str], display: list[str], labels: list[str],
                 colours: np.ndarray, attacked: list[bool], planned: list[float | None],
                 truth: tuple[float, float] | None) -> None:
        self.names, self.display, self.labels = names, display, labels
        self.colours, self.attacked, self.planned, self.truth = colours, attacked, planned, truth
        self.n = len(names)


class MeetingLog:
    """Rounds, consensus, exchanges and records of the meetings, logged to ``rec``.

    ``style(entity, robot)`` names and colours a robot's series once; ``link_height`` is the
    height of the half-links drawn in the world.
    """

    def __init__(self, rec: rr.RecordingStream, team: Team, *, link_height: float,
                 style: Callable[[str, int], None]) -> None:
        self.rec, self.team, self.link_height, self.style = rec, team, link_height, style
        self.info: dict[int, dict[str, object]] = {}  # per meeting, what the Summary shows
        self.outcomes: dict[int, dict[str, object]] = {}  # the meetings' records, if reported
        self.learned: np.ndarray | None = None  # (n, 2) after the latest consensus
        self.histories: dict[int, np.ndarray] = {}
        self.rounds: dict[int, list[tuple[int, np.ndarray]]] = {}
        self.comm_base: dict[int, int] = {}  # first comm_round of each meeting
        self.comm_next = 0
        self.consensus_next: dict[int, int] = {}
        self.exchanges: set[int] = set()  # meetings with a W-MSR chart
        self.last_meeting, self.series_end = 0.0, 0.0  # sim_time of the step series

    def comm_round_index(self, meeting: int, round: int) -> int:
        """The ``comm_round`` of round ``round`` of ``meeting``: ``COMM_ROUND_STRIDE * meeting
        + round``, moved on if an earlier meeting ran past it."""
        if round < 0 or meeting < 0:
            raise ValueError(f"meeting={meeting!r}, round={round!r}; expected non-negative "
                             "integers")
        if meeting not in self.comm_base:
            self.comm_base[meeting] = max(COMM_ROUND_STRIDE * meeting, self.comm_next)
        seq = self.comm_base[meeting] + round
        self.comm_next = max(self.comm_next, seq + 1)
        return seq

    def comm_round(self, *, meeting: int, round: int, positions: np.ndarray,
                   probabilities: np.ndarray, realised: np.ndarray, union: np.ndarray,
                   robust: bool) -> None:
        """One round at the current time (see :func:`.comm.log_round`)."""
        n = self.team.n
        info = self.info.setdefault(meeting, {})
        info["rounds"], info["robust"] = int(info.get("rounds", 0)) + 1, bool(robust)  # type: ignore[call-overload]
        pos = check_array("positions", positions, (n, 2))
        prob = check_array("probabilities", probabilities, (n, n))
        real = np.asarray(realised, dtype=bool)
        uni = np.asarray(union, dtype=bool)
        for label, mat in (("realised", real), ("union", uni)):
            if mat.shape != (n, n):
                raise ValueError(f"{label} has shape {mat.shape}; expected ({n}, {n})")
        history = self.rounds.setdefault(meeting, [])
        history.append((round, real.copy()))
        log_round(self.rec, meeting=meeting, labels=self.team.labels, colours=self.team.colours,
                  positions=pos, probabilities=prob, realised=real, union=uni,
                  robust=bool(robust), z=self.link_height, history=history)

    def consensus(self, *, t: float, meeting: int, values: np.ndarray, rule: str,
                  converged: bool, probability: float | None) -> None:
        """A consensus run: the step series, P_r and rounds at ``t``, the per-iteration series
        on ``consensus_round`` and the run's log line."""
        team, rec, m = self.team, self.rec, meeting
        vals = check_array("values", values, (None, team.n, 2))
        info = self.info.setdefault(m, {})
        info["probability"] = None if probability is None else float(probability)
        if len(vals):
            self.learned = vals[-1].copy()
            self.histories[m] = vals.copy()
            width = step_width(t, self.last_meeting)
            self.last_meeting, self.series_end = float(t), float(t) + width
            log_meeting(rec, t=float(t), width=width, names=team.names, values=vals,
                        planned=team.planned[m] if 0 <= m < len(team.planned) else None,
                        realised=info["probability"],  # type: ignore[arg-type]
                        rounds=info.get("rounds"))  # type: ignore[arg-type]
        if team.truth is not None:
            log_truth(rec, float(t), team.truth)
        start = self.consensus_next.get(m, 0)
        self.consensus_next[m] = start + len(vals)
        index = [rr.TimeColumn("consensus_round", sequence=np.arange(start, start + len(vals)))]
        for j, name in enumerate(team.names):
            for k, quantity in enumerate(("signal", "length")):
                entity = f"consensus/{m}/{quantity}/{name}"
                self.style(entity, j)
                rec.send_columns(entity, indexes=index,
                                 columns=rr.Scalars.columns(scalars=vals[:, j, k]))
        rec.log(f"consensus/{m}/log", rr.TextLog(
            f"meeting {m}: {rule}, {len(vals) - 1} iterations, converged={bool(converged)}",
            level="INFO" if converged else "WARN"))
        honest = ~np.asarray(team.attacked)
        info.update(rule=str(rule), iterations=len(vals) - 1, converged=bool(converged),
                    consensus=vals[-1][honest].mean(axis=0) if len(vals) and honest.any()
                    else None)

    def exchange(self, *, meeting: int, rule: str, F: int, received: np.ndarray,
                 kept: np.ndarray) -> None:
        """The W-MSR chart and report of a meeting whose consensus was logged."""
        team, m = self.team, meeting
        vals = self.histories.get(m)
        if vals is None:
            raise ValueError(f"meeting={meeting!r}: on_consensus_exchanges before that "
                             "meeting's on_consensus; expected the consensus history first")
        shape = (len(vals) - 1, team.n, team.n, 2)
        recv = check_array("received", received, shape)
        keep = np.asarray(kept, dtype=bool)
        if keep.shape != shape:
            raise ValueError(f"kept has shape {keep.shape}; expected {shape}")
        log_wmsr_chart(self.rec, f"consensus/{m}/chart", values=vals, received=recv, kept=keep,
                       display=team.display, colours=team.colours, attacked=team.attacked,
                       truth=team.truth)
        self.rec.log(f"consensus/{m}/wmsr", rr.TextDocument(wmsr_markdown(
            meeting=m, rule=str(rule), F=int(F), display=team.display, attacked=team.attacked,
            values=vals, received=recv, kept=keep), media_type="text/markdown"))
        self.exchanges.add(m)

    def outcome(self, *, t: float, meeting: int, outcome: Mapping[str, object]) -> None:
        """A meeting's record: the sb^r series and the meetings' bar chart."""
        self.outcomes[meeting] = dict(outcome)
        log_outcome(self.rec, float(t), outcome)
        log_meeting_bars(self.rec, "meetings/chart", self.outcomes)
