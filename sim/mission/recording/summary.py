"""The Summary panel of a mission recording: Markdown tables of truth, robots and meetings.

The first panel a reader opens, in the command line's names (``rmipp run`` prints the same
figures): the field's true hyperparameters (paper eq. 3), each robot's learned (s_k, l_k) after
the last meeting and its errors err(s_k), err(l_k), err(y) (paper Section IV, Table I), the
meetings with their subarea sb*, planned and realised probability of (F+1, F+1)-robustness
(eq. 9) and the rounds they used, next to the random subarea sb^r (Table II), the consensus of
each meeting, and the team averages over the well-behaving robots. Tables stay narrow (at most
ten short columns) so that they fit the panel.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

__all__ = ["METRIC_NAMES", "as_number", "display_name", "summary_markdown"]

#: How the command line names the metrics (``rmipp run``, the experiment tables).
METRIC_NAMES: dict[str, str] = {
    "err_signal": "err(s_k)",
    "err_length": "err(l_k)",
    "err_field": "err(y)",
    "rmse": "RMSE",
    "err_signal_oracle": "err(s_k) vs fit",
    "err_length_oracle": "err(l_k) vs fit",
    "rel_err_signal": "rel err(s_k)",
    "rel_err_length": "rel err(l_k)",
    "smse": "SMSE",
    "nlpd": "NLPD",
    "planned_probability": "P_r plan",
    "planned_rounds": "#t plan",
    "random_probability": "P_r rand",
    "random_rounds": "#t rand",
    "random_rounds_realised": "rounds rand",
    "rounds": "rounds",
    "final_rounds": "rounds (final meeting)",
    "tracking_error": "track m",
    "localization_error": "loc m",
}
#: The per-robot errors of the main table (paper Table I and the map error); the others go to
#: a second table.
MAIN = ("err_signal", "err_length", "err_field", "rmse")


def display_name(key: str) -> str:
    """The command line's name of a metric key (the key itself when it has none)."""
    return METRIC_NAMES.get(key, key)


def as_number(key: str, value: object) -> float | None:
    """A reported metric as a float (None: not applicable); ValueError for anything else."""
    if value is None:
        return None
    try:
        return float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ValueError(f"metric {key!r}={value!r}; expected a number or None") from None


def _cell(v: object) -> str:
    if v is None:
        return "n/a"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int | np.integer):
        return str(int(v))
    return f"{float(v):.4g}"


def _table(head: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(head) + " |", "|---" * len(head) + "|"]
    return "\n".join([*lines, *("| " + " | ".join(r) + " |" for r in rows)])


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
    outcomes: Mapping[int, Mapping[str, object]] | None = None,
) -> str:
    """Markdown tables of everything reported so far: truth, robots, meetings, team.

    ``learned`` is the (n, 2) (s_k, l_k) of every robot after the latest consensus;
    ``outcomes`` the meetings' records (:class:`~rmipp.sim.mission.results.MeetingOutcome`
    fields), when the mission reported them; without them the meeting table shows what the
    recorder saw (planned and realised P_r, rounds).
    """
    parts = [f"# Mission summary (t = {t_end:.1f} s)"]
    if truth is not None:
        parts.append(f"**True field:** s_k = {truth[0]:.4g}, l_k = {truth[1]:.4g}")
    attacked = [label for label in labels if label.endswith("(attacked)")]
    if attacked:
        parts.append("**Attacked:** " + ", ".join(a.removesuffix(" (attacked)")
                                                 for a in attacked)
                     + " (false data injected into its readings)")
    parts += _robot_tables(labels, per_robot, team, learned)
    if meetings or outcomes:
        parts += _meeting_tables(meetings, outcomes or {}, planned)
    team_only = {k: v for k, v in team.items() if k not in per_robot}
    if team_only:
        rows = [[display_name(k), _cell(v)] for k, v in team_only.items()]
        parts += ["## Team (mean over the well-behaving robots and the meetings)",
                  _table(["metric", "team"], rows)]
    return "\n\n".join(parts)


def _robot_tables(labels: list[str], per_robot: Mapping[str, Mapping[int, float | None]],
                  team: Mapping[str, float | None], learned: np.ndarray | None) -> list[str]:
    if not per_robot and learned is None:
        return []
    main = [k for k in per_robot if k in MAIN]
    extra = [k for k in per_robot if k not in MAIN]
    parts = []
    for title, keys, hyper in (("Robots", main, learned is not None),
                               ("More errors per robot", extra, False)):
        if not keys and not hyper:
            continue
        head = ["robot", *(["s_k", "l_k"] if hyper else []), *map(display_name, keys)]
        rows = []
        for j, label in enumerate(labels):
            cells = [label]
            if hyper:
                cells += [_cell(learned[j, 0]), _cell(learned[j, 1])]  # type: ignore[index]
            rows.append(cells + [_cell(per_robot[k].get(j)) for k in keys])
        if any(k in team for k in keys):
            rows.append(["**team**", *([""] * 2 if hyper else []),
                         *[_cell(team.get(k)) for k in keys]])
        parts += [f"## {title}", _table(head, rows)]
    parts.append("s_k, l_k: after the latest meeting; err(s_k) = |s_k - true s_k|, err(l_k) "
                 "likewise, err(y): the paper's map error; **team**: mean over the "
                 "well-behaving robots.")
    return parts


def _meeting_tables(meetings: Mapping[int, Mapping[str, object]],
                    outcomes: Mapping[int, Mapping[str, object]],
                    planned: list[float | None]) -> list[str]:
    plan_rows, cons_rows = [], []
    for m in sorted(set(meetings) | set(outcomes)):
        info, rec = meetings.get(m, {}), outcomes.get(m)
        plan = planned[m] if 0 <= m < len(planned) else None
        final = (rec is not None and rec.get("subarea") is None) or (
            rec is None and m == len(planned) - 1 and plan is None)
        label = f"{m} (final)" if final else str(m)
        if rec is not None:
            sub = "goals" if rec.get("subarea") is None else _cell(rec.get("subarea"))
            plan_rows.append([label, sub, *[_cell(rec.get(k)) for k in (
                "planned_probability", "probability", "planned_rounds", "rounds",
                "random_subarea", "random_probability", "random_rounds",
                "random_rounds_realised")]])
        else:
            plan_rows.append([label, "n/a", _cell(plan), _cell(info.get("probability")), "n/a",
                              _cell(info.get("rounds")), "n/a", "n/a", "n/a", "n/a"])
        sk = info.get("consensus")
        cons_rows.append([label, str(info.get("rule", "n/a")), _cell(info.get("iterations")),
                          _cell(info.get("converged")), _cell(info.get("robust")),
                          _cell(None if sk is None else sk[0]),  # type: ignore[index]
                          _cell(None if sk is None else sk[1])])  # type: ignore[index]
    return [
        "## Meetings: where, how likely robust, how many rounds",
        _table(["meeting", "sb*", "P_r plan", "P_r real", "#t plan", "rounds", "sb^r",
                "P_r rand", "#t rand", "rounds rand"], plan_rows),
        "sb*: the chosen subarea; P_r: probability that the graph is (F+1, F+1)-robust, "
        "planned there and realised at the robots' positions; #t: expected rounds; sb^r: the "
        "random subarea the plan is compared with (rounds rand: the retries it would have "
        "taken under the true radio).",
        "## Consensus at each meeting",
        _table(["meeting", "rule", "iterations", "converged", "union robust", "s_k", "l_k"],
               cons_rows),
        "s_k, l_k: mean over the honest robots after consensus.",
    ]
