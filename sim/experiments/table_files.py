"""Tables I and II as files: Markdown and CSV (the statistics are in :mod:`.tables`).

:func:`markdown_table_one` and :func:`markdown_table_two` print ours next to the paper's values
and the ratio; :func:`table_one_csv` and :func:`table_two_csv` flatten the rows for
:func:`write_csv` (full precision, NaN as an empty cell), which :func:`read_csv` reads back;
:func:`parse_markdown_tables` reads the tables of a Markdown text (tests and scripts compare
with it).
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from rmipp.sim.files import atomic_write_text

if TYPE_CHECKING:
    from rmipp.sim.experiments.tables import Estimate, TableOneRow, TableTwoRow

__all__ = [
    "markdown_table",
    "markdown_table_one",
    "markdown_table_two",
    "parse_markdown_tables",
    "read_csv",
    "table_one_csv",
    "table_two_csv",
    "write_csv",
]


def _fmt(x: float, digits: int = 4) -> str:
    return "-" if not math.isfinite(x) else f"{x:.{digits}g}"


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """A GitHub-flavoured Markdown table (``|`` in cells escaped)."""

    def cells(values: Sequence[str]) -> str:
        return "| " + " | ".join(str(v).replace("|", "\\|") for v in values) + " |"

    out = [cells(header), "|" + "|".join("---" for _ in header) + "|"]
    out += [cells(r) for r in rows]
    return "\n".join(out) + "\n"


def parse_markdown_tables(text: str) -> list[list[list[str]]]:
    """Every table of a Markdown text as rows of cells (header first, separator dropped)."""
    tables: list[list[list[str]]] = []
    current: list[list[str]] | None = None
    for raw in text.splitlines():
        line = raw.strip()
        if not (line.startswith("|") and line.endswith("|")):
            current = None
            continue
        body = line[1:-1].replace("\\|", "\x00")
        cells = [c.strip().replace("\x00", "|") for c in body.split("|")]
        if all(set(c) <= {"-", ":"} and c for c in cells):
            continue
        if current is None:
            current = []
            tables.append(current)
        current.append(cells)
    return tables


def markdown_table_one(rows: Sequence[TableOneRow]) -> str:
    """Table I in Markdown: ours (mean [95 % CI]) next to the paper's numbers."""
    header = [
        "configuration",
        "metric",
        "R (ours)",
        "R (paper)",
        "R ours/paper",
        "NR (ours)",
        "NR (paper)",
        "NR ours/paper",
        "NR - R (paired)",
        "runs",
    ]
    body = [
        [
            row.configuration,
            row.label,
            row.resilient.format(),
            _fmt(row.paper_resilient),
            _fmt(row.ratio_resilient, 3),
            row.non_resilient.format(),
            _fmt(row.paper_non_resilient),
            _fmt(row.ratio_non_resilient, 3),
            row.difference.format(),
            f"{row.resilient.n}/{row.non_resilient.n}",
        ]
        for row in rows
    ]
    return markdown_table(header, body)


def markdown_table_two(rows: Sequence[TableTwoRow]) -> str:
    """Table II in Markdown: sb* and sb^r, ours next to the paper's, and the realised values."""
    header = [
        "configuration",
        "metric",
        "sb* (ours)",
        "sb* (paper)",
        "sb* ours/paper",
        "sb^r (ours)",
        "sb^r (paper)",
        "sb^r ours/paper",
        "sb^r - sb* (paired)",
        "realised at sb*",
        "runs",
    ]
    body = [
        [
            row.configuration,
            row.label,
            row.best.format(),
            _fmt(row.paper_best),
            _fmt(row.ratio_best, 3),
            row.random.format(),
            _fmt(row.paper_random),
            _fmt(row.ratio_random, 3),
            row.difference.format(),
            row.realised.format(),
            str(row.best.n),
        ]
        for row in rows
    ]
    return markdown_table(header, body)


def _estimate_columns(prefix: str, e: Estimate) -> dict[str, Any]:
    return {
        f"{prefix}_mean": e.mean,
        f"{prefix}_low": e.low,
        f"{prefix}_high": e.high,
        f"{prefix}_n": e.n,
    }


def table_one_csv(rows: Sequence[TableOneRow]) -> list[dict[str, Any]]:
    """Table I as flat dicts (one per configuration and metric) for :func:`write_csv`."""
    out = []
    for row in rows:
        d: dict[str, Any] = {"configuration": row.configuration, "metric": row.metric}
        d |= _estimate_columns("R", row.resilient)
        d |= {"R_paper": row.paper_resilient, "R_ratio": row.ratio_resilient}
        d |= _estimate_columns("NR", row.non_resilient)
        d |= {"NR_paper": row.paper_non_resilient, "NR_ratio": row.ratio_non_resilient}
        d |= _estimate_columns("diff", row.difference)
        out.append(d)
    return out


def table_two_csv(rows: Sequence[TableTwoRow]) -> list[dict[str, Any]]:
    """Table II as flat dicts (one per configuration and metric) for :func:`write_csv`."""
    out = []
    for row in rows:
        d: dict[str, Any] = {"configuration": row.configuration, "metric": row.metric}
        d |= _estimate_columns("best", row.best)
        d |= {"best_paper": row.paper_best, "best_ratio": row.ratio_best}
        d |= _estimate_columns("random", row.random)
        d |= {"random_paper": row.paper_random, "random_ratio": row.ratio_random}
        d |= _estimate_columns("diff", row.difference)
        d |= _estimate_columns("realised", row.realised)
        out.append(d)
    return out


def _cell(value: Any) -> str:
    if isinstance(value, float):
        return "" if math.isnan(value) else repr(value)
    return str(value)


def write_csv(path: str | Path, rows: Sequence[Mapping[str, Any]]) -> Path:
    """Write dicts as CSV (header from the first row; floats in full precision, NaN empty)."""
    target = Path(path)
    buf = io.StringIO()
    if rows:
        writer = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
        writer.writeheader()
        for row in rows:
            writer.writerow({k: _cell(v) for k, v in row.items()})
    atomic_write_text(target, buf.getvalue())
    return target


def read_csv(path: str | Path) -> list[dict[str, Any]]:
    """Read a CSV of :func:`write_csv`: numbers back to int/float, empty cells to NaN."""

    def parse(text: str) -> Any:
        if text == "":
            return math.nan
        for kind in (int, float):
            try:
                return kind(text)
            except ValueError:
                pass
        return text

    with Path(path).open(newline="") as fh:
        return [{k: parse(v) for k, v in row.items()} for row in csv.DictReader(fh)]
