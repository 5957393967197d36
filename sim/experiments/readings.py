"""Every reading of the paper's err(y), err(s_k) and err(l_k), next to the paper's values.

The paper's Section IV names its errors in words ("the absolute error between the predicted and
actual value of the Gaussian Process mean at every location"); they admit several readings,
all in every record (:mod:`rmipp.sim.mission.reference_scores`):

* err(y): ``mean |mu - f|`` against the true field (the project's err(y)), ``mean |mu - mu_ref|``
  against the GP mean of the robot's own readings under the reference hyperparameters
  (``err_mean_reference``), the RMSE against the true field, and the centralised honest GP's
  RMSE (the run's baseline, no robot's own map);
* err(s_k), err(l_k): the absolute error against the reference (the paper's), the signed error
  (``bias_*``: the table compares the absolute value of its mean over runs with the paper's),
  and the absolute error against the full-field fit (``*_oracle``).

:func:`table_readings` gives one :class:`~rmipp.sim.experiments.tables.TableOneRow` per
configuration and reading with the paper's value of the error it reads;
:func:`markdown_readings` adds the ratios that say how well a reading fits the paper: ours over
the paper's for R and NR, and NR / R ours against NR / R in the paper (the size of the effect,
free of the units each reading has).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import replace
from typing import Any

from rmipp.sim.experiments.table_files import _fmt, markdown_table
from rmipp.sim.experiments.tables import TableOneRow, _paper, table_one

__all__ = ["READINGS", "SIGNED", "markdown_readings", "readings_csv", "table_readings"]

#: Reading -> (label, the paper's metric it reads).
READINGS: dict[str, tuple[str, str]] = {
    "err_field": ("err(y) = mean |mu - f| (true field)", "err_field"),
    "err_mean_reference": ("mean |mu - mu_ref| (same readings, reference s_k, l_k)",
                           "err_field"),
    "rmse": ("RMSE(mu - f)", "err_field"),
    "baselines.centralised_rmse": ("centralised honest GP, RMSE", "err_field"),
    "err_signal": ("err(s_k) = |s_k - s_ref|", "err_signal"),
    "bias_signal": ("s_k - s_ref (signed; |mean| vs paper)", "err_signal"),
    "err_signal_oracle": ("|s_k - s_fit| (full-field fit)", "err_signal"),
    "err_length": ("err(l_k) = |l_k - l_ref|", "err_length"),
    "bias_length": ("l_k - l_ref (signed; |mean| vs paper)", "err_length"),
    "err_length_oracle": ("|l_k - l_fit| (full-field fit)", "err_length"),
}
#: Signed readings: compared with the paper by the absolute value of their mean.
SIGNED = frozenset({"bias_signal", "bias_length"})


def table_readings(
    lines: Iterable[Mapping[str, Any]],
    paper: Mapping[str, Any] | None,
    confidence: float = 0.95,
) -> list[TableOneRow]:
    """One row per configuration and :data:`READINGS` entry, with the paper's R and NR value of
    the error the reading reads."""
    lines = list(lines)
    rows = table_one(lines, None, confidence, metrics=tuple(READINGS))
    out = []
    for row in rows:
        ref = _paper(paper, row.configuration).get("table1", {}).get(READINGS[row.metric][1], {})
        out.append(replace(row, paper_resilient=float(ref.get("R", math.nan)),
                           paper_non_resilient=float(ref.get("NR", math.nan))))
    return out


def _size(row: TableOneRow, which: str) -> float:
    mean = getattr(row, which).mean
    return abs(mean) if row.metric in SIGNED else mean


def _ratio(a: float, b: float) -> float:
    return a / b if math.isfinite(a) and math.isfinite(b) and b != 0 else math.nan


def readings_csv(rows: Sequence[TableOneRow]) -> list[dict[str, Any]]:
    """The readings as flat dicts for :func:`~rmipp.sim.experiments.tables.write_csv`."""
    out = []
    for row in rows:
        r, nr = _size(row, "resilient"), _size(row, "non_resilient")
        out.append({
            "configuration": row.configuration,
            "reading": row.metric,
            "reads": READINGS[row.metric][1],
            "R_mean": row.resilient.mean, "R_low": row.resilient.low,
            "R_high": row.resilient.high, "R_n": row.resilient.n,
            "R_paper": row.paper_resilient, "R_ratio": _ratio(r, row.paper_resilient),
            "NR_mean": row.non_resilient.mean, "NR_low": row.non_resilient.low,
            "NR_high": row.non_resilient.high, "NR_n": row.non_resilient.n,
            "NR_paper": row.paper_non_resilient,
            "NR_ratio": _ratio(nr, row.paper_non_resilient),
            "diff_mean": row.difference.mean, "diff_low": row.difference.low,
            "diff_high": row.difference.high,
            "NR_over_R": _ratio(nr, r),
            "NR_over_R_paper": _ratio(row.paper_non_resilient, row.paper_resilient),
        })
    return out


def markdown_readings(rows: Sequence[TableOneRow]) -> str:
    """The readings in Markdown: ours (mean [CI]) and the paper's, ours/paper, NR - R, NR / R
    ours and the paper's."""
    header = ["configuration", "reading", "R (ours)", "R (paper)", "R ours/paper", "NR (ours)",
              "NR (paper)", "NR ours/paper", "NR - R (paired)", "NR/R ours", "NR/R paper"]
    body = []
    for row, d in zip(rows, readings_csv(rows), strict=True):
        body.append([
            row.configuration, READINGS[row.metric][0], row.resilient.format(),
            _fmt(row.paper_resilient), _fmt(d["R_ratio"], 3), row.non_resilient.format(),
            _fmt(row.paper_non_resilient), _fmt(d["NR_ratio"], 3), row.difference.format(),
            _fmt(d["NR_over_R"], 3), _fmt(d["NR_over_R_paper"], 3),
        ])
    return markdown_table(header, body)
