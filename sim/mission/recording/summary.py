"""The Summary panel of a mission recording: Markdown tables of truth, robots and meetings.

The first panel a reader opens: the field's true hyperparameters (paper eq. 3), each robot's
learned (s_k, l_k) after the last meeting and its errors err(s_k), err(l_k), err(y) (paper
Section IV, Table I), the meetings with their planned and realised probability of
(F+1, F+1)-robustness (eq. 9) and the communication rounds they used (Table II), and the team
averages over the well-behaving robots.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import rerun as rr

__all__ = ["log_final_bars", "summary_markdown"]


def _cell(v: object) -> str:
    if v is None:
        return "n/a"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int | np.integer):
        return str(int(v))
    return f"{float(v):.4g}"


def summary_markdown(
    *,
    t_end: float,
    labels: list[str],
    per_robot: Mapping[str, Mapping[int, float | None]],
    team: Mapping[str, float | None],
    meetings: Mapping[int, Mapping[str, object]],
    planned: list[float | None],
    truth: tuple[float, float] | None = None,
    learned: np.ndarray | None = None,
) -> str:
    """Markdown tables of everything reported so far: truth, per robot, meetings, team.

    ``learned`` is the (n, 2) (s_k, l_k) of every robot after the latest consensus.
    """
    parts = [f"# Mission summary (t = {t_end:.1f} s)"]
    if truth is not None:
        parts.append(f"**True field:** s_k = {truth[0]:.4g}, l_k = {truth[1]:.4g}")
    if per_robot or learned is not None:
        keys = list(per_robot)
        head = ["robot", *(["s_k", "l_k"] if learned is not None else []), *keys]
        rows = ["| " + " | ".join(head) + " |", "|---" * len(head) + "|"]
        for j, label in enumerate(labels):
            cells = [label]
            if learned is not None:
                cells += [_cell(learned[j, 0]), _cell(learned[j, 1])]
            cells += [_cell(per_robot[k].get(j)) for k in keys]
            rows.append("| " + " | ".join(cells) + " |")
        if any(k in team for k in keys):
            cells = ["**team**", *([""] * 2 if learned is not None else []),
                     *[_cell(team.get(k)) for k in keys]]
            rows.append("| " + " | ".join(cells) + " |")
        parts += ["## Robots", "\n".join(rows),
                  "s_k, l_k: after the latest meeting; err_*: the paper's err(s_k), err(l_k), "
                  "err(y); **team**: mean over the well-behaving robots."]
    if meetings:
        rows = ["| meeting | planned P_r | realised P_r | comm rounds | robust | rule | "
                "iterations | converged | s_k | l_k |", "|---" * 10 + "|"]
        for m in sorted(meetings):
            info = meetings[m]
            sk = info.get("consensus")
            plan = planned[m] if 0 <= m < len(planned) else None
            label = "final" if m == len(planned) - 1 and plan is None else str(m)
            rows.append(" | ".join([
                f"| {label}", _cell(plan), _cell(info.get("probability")),
                _cell(info.get("rounds")), _cell(info.get("robust")),
                str(info.get("rule", "n/a")), _cell(info.get("iterations")),
                _cell(info.get("converged")), _cell(None if sk is None else sk[0]),
                _cell(None if sk is None else sk[1])]) + " |")
        parts += ["## Meetings", "\n".join(rows),
                  "P_r: probability that the graph is (F+1, F+1)-robust, planned at the chosen "
                  "subarea and realised at the robots' positions; s_k, l_k: mean over the "
                  "honest robots after consensus."]
    team_only = {k: v for k, v in team.items() if k not in per_robot}
    if team_only:
        rows = ["| metric | team |", "|---|---|"]
        rows += [f"| {k} | {_cell(v)} |" for k, v in team_only.items()]
        parts += ["## Team", "\n".join(rows)]
    return "\n\n".join(parts)


def log_final_bars(rec: rr.RecordingStream, part: str, per_robot: Mapping[int, float | None],
                   n: int) -> None:
    """A robot's final error as a bar of ``metrics/final/<part>``, robot index on the x axis
    (robots not reported yet, or not applicable, are 0)."""
    bars = [per_robot.get(j) for j in range(n)]
    rec.log(f"metrics/final/{part}", rr.BarChart(
        np.array([0.0 if b is None else b for b in bars], dtype=float), color=[70, 110, 160]))
