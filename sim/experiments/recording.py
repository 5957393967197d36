"""An experiment as a rerun recording: the per-run metrics of Monte Carlo runs on a ``run``
timeline, so that a researcher can scrub through the runs and compare the rules.

:func:`record_experiment` reads the results lines of :func:`~rmipp.sim.experiments.runner.
run_experiment` (one per (seed, rule)) and writes, for every scenario ``<s>``:

============================================ ================================================
path                                         content
============================================ ================================================
``experiment/<s>/<metric>/<rule>``           Scalars (points) per run, timeline ``run`` = seed
``experiment/<s>/truth/s_k``, ``/l_k``       the field's true s_k and l_k of each run
``experiment/<s>/summary``                   TextDocument: mean, standard deviation, runs
``experiment/<s>/failures``                  TextLog: runs that failed, with their error
============================================ ================================================

The metrics are the paper's (Section IV, Tables I and II): err(s_k), err(l_k), err(y) averaged
over the well-behaving robots, the RMSE, the planned and realised probability of
(F+1, F+1)-robustness at the meetings (eq. 9) and the communication rounds #_t. The default
blueprint has one tab per scenario (the summary first, then one plot per metric with the rules
side by side) and the time panel on ``run``.
"""

from __future__ import annotations

import logging
import math
from collections import defaultdict
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from rmipp.sim.files import atomic_path

__all__ = ["METRICS", "RULE_COLOURS", "record_experiment", "run_metrics"]

log = logging.getLogger(__name__)

#: (key, label) of the per-run metrics, in the order of the plots.
METRICS: tuple[tuple[str, str], ...] = (
    ("err_signal", "err(s_k)"),
    ("err_length", "err(l_k)"),
    ("err_field", "err(y)"),
    ("rmse", "RMSE"),
    ("realised_probability", "P_r realised"),
    ("planned_probability", "P_r planned"),
    ("rounds", "comm rounds #_t"),
)
#: Series colour of each consensus rule: resilient blue, non-resilient orange.
RULE_COLOURS = {"wmsr": (31, 119, 180), "linear": (230, 110, 0)}
_RULE_NAMES = {"wmsr": "R (W-MSR)", "linear": "NR (linear)"}


def run_metrics(record: Mapping[str, Any]) -> dict[str, float | None]:
    """The per-run numbers of one mission record (:meth:`MissionResult.numbers`).

    The averages over the well-behaving robots come from the record's ``summary``; the
    realised P_r is the mean over the meetings held at a planned subarea.
    """
    summary = record.get("summary", {})
    held = [m for m in record.get("meetings", []) if m.get("subarea") is not None]
    realised = [float(m["probability"]) for m in held] if held else []
    out: dict[str, float | None] = {k: summary.get(k) for k, _ in METRICS}
    out["realised_probability"] = float(np.mean(realised)) if realised else None
    return out


def _finite(value: object) -> float | None:
    if value is None:
        return None
    number = float(value)
    return number if math.isfinite(number) else None


def record_experiment(path: str | Path, lines: Iterable[Mapping[str, Any]], *,
                      name: str | None = None, application_id: str = "rmipp") -> Path:
    """Write the results ``lines`` of one or more experiments to the recording ``path``.

    Parameters
    ----------
    path : the ``.rrd`` file; written to a temporary file first and renamed when complete.
    lines : results lines (``scenario``, ``seed``, ``rule``, ``status``, ``record``/``error``).
    name : recording name shown by the viewer.

    Raises
    ------
    ValueError
        When ``path`` does not end in ``.rrd`` or no line is given.
    """
    path = Path(path)
    if path.suffix != ".rrd":
        raise ValueError(f"recording path {str(path)!r} must end in '.rrd'")
    lines = sorted(lines, key=lambda li: (str(li.get("scenario")), int(li["seed"]),
                                         str(li["rule"])))
    if not lines:
        raise ValueError("no results lines to record; expected at least one run")
    by_scenario: dict[str, list[Mapping[str, Any]]] = defaultdict(list)
    for line in lines:
        by_scenario[str(line.get("scenario") or "experiment")].append(line)
    rec = rr.RecordingStream(application_id)
    rec.set_log_time_enabled(False)
    with atomic_path(path) as tmp:
        try:
            rec.save(tmp)
            if name is not None:
                rec.send_recording_name(str(name))
            tabs = [_log_scenario(rec, rr.escape_entity_path_part(s), s, group)
                    for s, group in by_scenario.items()]
            rec.send_blueprint(rrb.Blueprint(
                rrb.Tabs(*tabs), rrb.BlueprintPanel(state="collapsed"),
                rrb.SelectionPanel(state="collapsed"),
                rrb.TimePanel(timeline="run", state="expanded", play_state="following"),
                collapse_panels=False))
            rec.flush()
        finally:
            rec.disconnect()
    log.info("wrote experiment recording %s (%d runs)", path, len(lines))
    return path


def _log_scenario(rec: rr.RecordingStream, part: str, scenario: str,
                  lines: list[Mapping[str, Any]]) -> rrb.Container:
    base = f"experiment/{part}"
    values: dict[tuple[str, str], list[tuple[int, float]]] = defaultdict(list)
    truth: dict[str, list[tuple[int, float]]] = defaultdict(list)
    failures = []
    rules = sorted({str(li["rule"]) for li in lines}, key=lambda r: (r != "wmsr", r))
    for line in lines:
        seed, rule = int(line["seed"]), str(line["rule"])
        if line.get("status") != "ok":
            failures.append((seed, f"seed {seed} {rule}: {line.get('error', 'failed')}"))
            continue
        record = line["record"]
        for key, value in run_metrics(record).items():
            if (number := _finite(value)) is not None:
                values[(key, rule)].append((seed, number))
        if rule == rules[0]:
            for key, field in (("s_k", "true_signal"), ("l_k", "true_length")):
                if (number := _finite(record.get(field))) is not None:
                    truth[key].append((seed, number))
    for rule in rules:
        colour = RULE_COLOURS.get(rule, (120, 120, 120))
        for key, _ in METRICS:
            rec.log(f"{base}/{key}/{rule}", rr.SeriesPoints(
                names=[_RULE_NAMES.get(rule, rule)], colors=[colour], marker_sizes=[4.0]),
                static=True)
    for (key, rule), rows in values.items():
        seeds, numbers = zip(*rows, strict=True)
        rec.send_columns(f"{base}/{key}/{rule}", indexes=[rr.TimeColumn("run", sequence=seeds)],
                         columns=rr.Scalars.columns(scalars=numbers))
    for key, rows in truth.items():
        seeds, numbers = zip(*rows, strict=True)
        rec.log(f"{base}/truth/{key}", rr.SeriesPoints(names=[f"true {key}"],
                                                       colors=[(40, 40, 40)]), static=True)
        rec.send_columns(f"{base}/truth/{key}", indexes=[rr.TimeColumn("run", sequence=seeds)],
                         columns=rr.Scalars.columns(scalars=numbers))
    for seed, text in failures:
        rec.set_time("run", sequence=seed)
        rec.log(f"{base}/failures", rr.TextLog(text, level="ERROR"))
    rec.log(f"{base}/summary", rr.TextDocument(
        _summary(scenario, rules, values, len(lines), len(failures)),
        media_type="text/markdown"), static=True)
    plots = [rrb.TimeSeriesView(name=label, origin=f"{base}/{key}")
             for key, label in METRICS]
    plots.append(rrb.TimeSeriesView(name="true s_k, l_k", origin=f"{base}/truth"))
    return rrb.Horizontal(
        rrb.Vertical(rrb.TextDocumentView(name="Summary", origin=f"{base}/summary"),
                     rrb.TextLogView(name="Failures", origin=f"{base}/failures"),
                     row_shares=[3, 1]),
        rrb.Grid(*plots, grid_columns=2), column_shares=[1, 2], name=scenario)


def _summary(scenario: str, rules: list[str],
             values: Mapping[tuple[str, str], list[tuple[int, float]]], runs: int,
             failed: int) -> str:
    head = ["metric", *[_RULE_NAMES.get(r, r) for r in rules]]
    rows = ["| " + " | ".join(head) + " |", "|---" * len(head) + "|"]
    for key, label in METRICS:
        cells = [label]
        for rule in rules:
            nums = np.array([v for _, v in values.get((key, rule), [])])
            cells.append(f"{nums.mean():.4g} ± {nums.std(ddof=1) if len(nums) > 1 else 0:.2g} "
                         f"(n={len(nums)})" if len(nums) else "n/a")
        rows.append("| " + " | ".join(cells) + " |")
    return "\n\n".join([f"# {scenario}", f"{runs} runs, {failed} failed; mean ± standard "
                        "deviation over runs (timeline `run` = seed).", "\n".join(rows)])
