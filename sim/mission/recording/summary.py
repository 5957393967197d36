"""The Summary panel of a mission recording: Markdown tables of robots, meetings and team."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

__all__ = ["summary_markdown"]


def summary_markdown(
    *,
    t_end: float,
    labels: list[str],
    per_robot: Mapping[str, Mapping[int, float | None]],
    team: Mapping[str, float | None],
    meetings: Mapping[int, Mapping[str, object]],
    planned: list[float | None],
) -> str:
    """Markdown tables of everything reported so far: per robot, meetings, team."""

    def cell(v: object) -> str:
        if v is None:
            return "n/a"
        if isinstance(v, bool):
            return "yes" if v else "no"
        if isinstance(v, int | np.integer):
            return str(int(v))
        return f"{float(v):.4g}"

    parts = [f"# Mission summary (t = {t_end:.1f} s)"]
    if per_robot:
        keys = list(per_robot)
        rows = [f"| robot | {' | '.join(keys)} |", "|---" * (len(keys) + 1) + "|"]
        rows += [f"| {labels[j]} | "
                 + " | ".join(cell(per_robot[k].get(j)) for k in keys) + " |"
                 for j in range(len(labels))]
        if any(k in team for k in keys):
            rows.append("| **team** | " + " | ".join(cell(team.get(k)) for k in keys)
                        + " |")
        parts += ["## Per robot", "\n".join(rows)]
    if meetings:
        rows = ["| meeting | planned P_r | comm rounds | robust | rule | iterations | "
                "converged | s_k | l_k |", "|---" * 9 + "|"]
        for m in sorted(meetings):
            info = meetings[m]
            sk = info.get("consensus")
            plan = planned[m] if 0 <= m < len(planned) else None
            label = "final" if m == len(planned) - 1 and plan is None else str(m)
            rows.append(" | ".join([
                f"| {label}", cell(plan), cell(info.get("rounds")), cell(info.get("robust")),
                str(info.get("rule", "n/a")), cell(info.get("iterations")),
                cell(info.get("converged")), cell(None if sk is None else sk[0]),
                cell(None if sk is None else sk[1])]) + " |")
        parts += ["## Meetings", "\n".join(rows),
                  "s_k, l_k: mean over the honest robots after consensus."]
    team_only = {k: v for k, v in team.items() if k not in per_robot}
    if team_only:
        rows = ["| metric | team |", "|---|---|"]
        rows += [f"| {k} | {cell(v)} |" for k, v in team_only.items()]
        parts += ["## Team", "\n".join(rows)]
    return "\n\n".join(parts)
