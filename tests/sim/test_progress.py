"""Progress on standard error: a tqdm bar on a terminal, throttled plain lines otherwise."""

from __future__ import annotations

import io

from hypothesis import given
from hypothesis import strategies as st

from rmipp.sim.progress import STEPS, Progress


class _Stream(io.StringIO):
    def __init__(self, tty: bool) -> None:
        super().__init__()
        self._tty = tty

    def isatty(self) -> bool:
        return self._tty


def test_a_bar_on_a_terminal_with_failures_counted():
    tty = _Stream(True)
    with Progress(3, stream=tty, label="x") as bar:
        for ok in (True, False, True):
            bar.update(ok)
    text = tty.getvalue()
    assert "\r" in text  # a tqdm bar, redrawn in place
    assert "3/3" in text
    assert "failed=1" in text
    assert "x:" in text
    assert "100%" in text


def test_the_callback_form_draws_the_bar_with_the_total_it_is_given():
    tty = _Stream(True)
    with Progress(label="P_r samples", unit="graphs", stream=tty) as bar:
        for done in (10, 20, 40):
            bar.report(done, 40)
    assert "40/40" in tty.getvalue()


def test_plain_lines_every_5_percent_and_the_last():
    plain = _Stream(False)
    with Progress(40, stream=plain, every=3600.0) as bar:
        for _ in range(40):
            bar.update()
    lines = plain.getvalue().splitlines()
    assert "\r" not in plain.getvalue()
    assert len(lines) == 21  # the first run, then every 2 of 40
    assert lines[-1].startswith("40/40 runs (100%)")
    assert "elapsed, ETA" in lines[-1]


def test_plain_lines_name_the_label_unit_and_failures():
    plain = _Stream(False)
    with Progress(2, label="[1/5] paper_n4_f1", stream=plain, every=0.0) as bar:
        bar.update(False)
        bar.update(True)
        bar.note("offline plan ready")
    lines = plain.getvalue().splitlines()
    assert lines[0].startswith("[1/5] paper_n4_f1: 1/2 runs (50%, 1 failed)")
    assert lines[1].startswith("[1/5] paper_n4_f1: 2/2 runs (100%, 1 failed)")
    assert lines[2] == "[1/5] paper_n4_f1: offline plan ready"


def test_the_callback_form_in_a_log():
    out = io.StringIO()
    with Progress(label="P_r samples", unit="graphs", stream=out, every=3600.0) as bar:
        for done in (10, 20, 40):
            bar.report(done, 40)
    lines = out.getvalue().splitlines()
    assert len(lines) == 3
    assert lines[-1].startswith("P_r samples: 40/40 graphs (100%)")


@given(total=st.integers(1, 5000), stride=st.integers(1, 300))
def test_a_log_gets_at_most_one_line_per_5_percent_plus_the_first_and_always_the_last(
    total, stride
):
    out = io.StringIO()
    with Progress(label="x", stream=out, every=3600.0) as bar:
        done = [*range(stride, total, stride), total]
        for d in done:
            bar.report(d, total)
    lines = out.getvalue().splitlines()
    assert 1 <= len(lines) <= STEPS + 1
    assert lines[-1].startswith(f"x: {total}/{total} runs (100%)")


def test_a_time_driven_line_without_5_percent_more():
    out = io.StringIO()
    with Progress(1000, stream=out, every=0.0) as bar:
        for _ in range(5):
            bar.update()
    assert len(out.getvalue().splitlines()) == 5


def test_disabled_prints_nothing():
    for tty in (True, False):
        out = _Stream(tty)
        with Progress(5, enabled=False, stream=out, every=0.0) as bar:
            bar.report(5, 5)
            bar.update()
            bar.note("x")
        assert out.getvalue() == ""
