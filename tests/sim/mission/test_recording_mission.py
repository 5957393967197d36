"""A real mission's recording, read back, tells what its result record says.

The quickstart mission (kinematic) is recorded; the recording is read back with
``rerun.chunk.RrdReader`` and compared with the mission's result: every robot's consensus series
ends at the (s_k, l_k) the record says it learned, every meeting has its W-MSR report, its
communication drawing and its bars with the record's numbers. A consensus run is reported to a
recorder as the mission does it (robots absent from the meeting included) and the report's
counts are the run's own.
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
import rerun as rr
from rerun.chunk import RrdReader

from rmipp.resilience.consensus import StubbornAttacker, run_consensus
from rmipp.sim.mission.loop import run_mission
from rmipp.sim.mission.observer import observes, report_exchanges
from rmipp.sim.mission.recording import RerunRecorder
from rmipp.sim.mission.scenario import load_scenario, with_overrides

ROOT = Path(__file__).resolve().parents[3]


def _rows(path: Path) -> dict[str, list[tuple[float | None, dict]]]:
    """entity -> [(sim_time seconds or None, {component: value})], temporal rows only."""
    out: dict[str, list] = defaultdict(list)
    for chunk in RrdReader(path).stream():
        if chunk.is_static:
            continue
        batch = chunk.to_record_batch()
        comps = [c for c in batch.schema.names if ":" in c]
        times = (batch.column("sim_time").cast(pa.int64()).to_pylist()  # nanoseconds
                 if "sim_time" in batch.schema.names else [None] * batch.num_rows)
        for i, t in enumerate(times):
            row = {c: batch.column(c)[i].as_py() for c in comps}
            out[chunk.entity_path].append((None if t is None else t * 1e-9, row))
    for rows in out.values():
        rows.sort(key=lambda r: -1.0 if r[0] is None else r[0])
    return dict(out)


@pytest.fixture(scope="module")
def mission(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("mission")
    mp = pytest.MonkeyPatch()
    mp.setenv("RMIPP_CACHE", str(tmp / "cache"))
    try:
        scenario = with_overrides(load_scenario(ROOT / "scenarios" / "quickstart.toml"),
                                  {"motion.backend": "kinematic"})
        path = tmp / "quickstart.rrd"
        with RerunRecorder(path, name="quickstart") as recorder:
            result = run_mission(scenario, observer=recorder)
    finally:
        mp.undo()
    return result, _rows(path)


def _ent(name: str) -> str:
    return rr.escape_entity_path_part(name)


def test_consensus_series_end_at_the_learned_values(mission):
    result, rows = mission
    for robot in result.robots:
        for part, learned in (("s_k", robot.signal), ("l_k", robot.length)):
            series = rows[f"/consensus/{part}/{_ent(robot.name)}"]
            t_last, last = series[-1]
            assert last["Scalars:scalars"] == [learned], (robot.name, part)
            assert t_last >= result.sim_time - 1e-9  # held to the end of the mission
            # one fit and one agreed value per meeting, at distinct times, then the hold
            times = [t for t, _ in series]
            assert len(set(times)) == len(times)
            assert len(times) in (2 * len(result.meetings), 2 * len(result.meetings) + 1)


def test_every_meeting_has_its_wmsr_report_links_and_bars(mission):
    result, rows = mission
    attacker = next(r.name for r in result.robots if r.attacked)
    labels = rows["/meetings/chart/labels"][-1][1]["Points2D:labels"]
    for m in result.meetings:
        [(_, doc)] = rows[f"/consensus/{m.area}/wmsr"]
        text = doc["TextDocument:text"][0]
        assert f"{m.consensus_iterations} iteration(s)" in text
        row = next(li for li in text.splitlines() if li.startswith(f"| **{attacker}"))
        trimmed, received = (int(v) for v in row.split("|")[2].split("/"))
        assert received > 0
        if m.consensus_rule != "linear":
            assert trimmed > 0  # W-MSR dropped the attacker's s_k
        assert f"/consensus/{m.area}/chart/s_k/robots" in rows
        assert f"/comm/meetings/{m.area}/links/arrows" in rows
        title = f"meeting {m.area} ("
        start = next(i for i, x in enumerate(labels) if x.startswith(title))
        assert labels[start + 4] == f"{m.probability:.3g}"  # realised P_r, as recorded
        rounds = labels.index(f"meeting {m.area}: communication rounds")
        assert labels[rounds + 4] == str(m.rounds)
    summary = rows["/metrics/summary"][-1][1]["TextDocument:text"][0]
    assert "err(s_k)" in summary
    assert "err_signal" not in summary


def test_a_reported_run_with_an_absent_robot(tmp_path):
    from tests.sim.mission.test_recording import _setup_data

    n, present = 3, np.array([0, 2])
    initial = np.array([[2.0, 1.0], [9.9, 9.9], [1.0, 3.0]])
    result = run_consensus(initial[present], ~np.eye(2, dtype=bool), F=0, max_rounds=4,
                           exchanges=True, tol=0.0)
    path = tmp_path / "absent.rrd"
    recorder = RerunRecorder(path, blueprint=False)
    assert observes(recorder, "on_consensus_exchanges")
    with recorder:
        recorder.on_setup(**_setup_data())
        history = np.repeat(initial[None], len(result.history), axis=0)
        history[:, present] = result.history
        recorder.on_consensus(t=1.0, meeting=0, values=history, rule="wmsr", converged=True)
        report_exchanges(recorder, t=1.0, meeting=0, rule="wmsr", F=0,
                         exchanges=result.exchanges, present=present, n=n)
    text = _rows(path)["/consensus/0/wmsr"][-1][1]["TextDocument:text"][0]
    table = {li.split("|")[1].strip(" *"): li.split("|")[2].strip() for li in text.splitlines()
             if li.startswith("| ") and "/" in li and not li.startswith("| sender")}
    rounds = result.rounds
    assert table == {"r0": f"0 / {rounds}", "r1 (attacked)": "0 / 0", "robot two": f"0 / {rounds}"}


def test_a_stubborn_attacker_is_trimmed_in_the_report(tmp_path):
    from tests.sim.mission.test_recording import NAMES, _setup_data

    initial = np.array([[1.0, 2.0], [50.0, 50.0], [1.5, 2.5]])
    result = run_consensus(initial, ~np.eye(3, dtype=bool), F=1, max_rounds=6, exchanges=True,
                           attackers={1: StubbornAttacker()})
    path = tmp_path / "stubborn.rrd"
    with RerunRecorder(path, blueprint=False) as recorder:
        recorder.on_setup(**_setup_data())
        recorder.on_consensus(t=1.0, meeting=0, values=result.history, rule="wmsr",
                              converged=result.converged)
        report_exchanges(recorder, t=1.0, meeting=0, rule="wmsr", F=1,
                         exchanges=result.exchanges, present=np.arange(3), n=3)
    rows = _rows(path)
    text = rows["/consensus/0/wmsr"][-1][1]["TextDocument:text"][0]
    trimmed = result.exchanges.trimmed
    row = next(li for li in text.splitlines() if li.startswith(f"| **{NAMES[1]}"))
    assert row == (f"| **{NAMES[1]} (attacked)** | {trimmed[:, 1, :, 0].sum()} / "
                   f"{2 * result.rounds} | {trimmed[:, 1, :, 1].sum()} / {2 * result.rounds} |")
    assert "~~50~~" in text  # iteration 1: the attacker's value struck out
    crosses = rows["/consensus/0/chart/s_k/trimmed"][-1][1]["LineStrips2D:labels"]
    marks = {(int(it), int(j), float(result.exchanges.received[it, j, i, 0]))
             for it, j, i in zip(*np.nonzero(trimmed[..., 0]), strict=True)}
    assert len(crosses) == 2 * len(marks)  # a cross (two strokes) per trimmed value
