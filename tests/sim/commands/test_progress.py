"""Progress reporting: plain lines off a terminal, nothing when disabled."""

from __future__ import annotations

import io

from rmipp.sim.commands.progress import Progress


def test_plain_lines_when_not_a_terminal():
    out = io.StringIO()
    with Progress("P_r samples", stream=out, interval=0.0) as report:
        for done in (10, 20, 40):
            report(done, 40)
    lines = out.getvalue().splitlines()
    assert len(lines) == 3
    assert lines[-1].startswith("P_r samples: 40/40 graphs (100 %)")
    assert "\r" not in out.getvalue()


def test_throttled_but_last_line_always_printed():
    out = io.StringIO()
    with Progress("runs", stream=out, interval=3600.0, unit="runs") as report:
        for done in range(1, 101):
            report(done, 100)
    lines = out.getvalue().splitlines()
    assert lines == [lines[-1]]
    assert lines[-1].startswith("runs: 100/100 runs")


def test_disabled_prints_nothing():
    out = io.StringIO()
    with Progress("x", enabled=False, stream=out, interval=0.0) as report:
        report(5, 5)
    assert out.getvalue() == ""
