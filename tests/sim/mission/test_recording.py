"""The mission observer protocol and the rerun recorder.

A small synthetic mission is driven through every observer method; the recording is checked
with the ``rerun rrd verify`` CLI and read back with ``rerun.chunk.RrdReader``, comparing the
stored numbers with what was sent.
"""

from __future__ import annotations

import dataclasses
import inspect
import os
import random
import subprocess
import sys
import textwrap
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest
import rerun as rr
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rerun.chunk import RrdReader

from rmipp.sim.mission.observer import (
    OBSERVER_METHODS,
    ComposedObserver,
    MissionObserver,
    NullObserver,
)
from rmipp.sim.mission.recording import RerunRecorder
from rmipp.sim.mission.recording.consensus import STEP_SHARE
from rmipp.sim.mission.recording.style import PALETTE, RED

NAMES = ["r0", "r1", "robot two"]  # a space: entity path parts must be escaped
ATTACKED = [False, True, False]
NY, NX, CELL = 6, 8, 1.0
POSES = 23  # with flush_every=10: two full batches and a partial one sent on close
ROUNDS = 3
ITERATIONS = 6
TRUE_SK = (1.25, 2.5)  # the field's true s_k and l_k
MEETING_T = 0.2 * 11  # the synthetic meeting's sim_time
P_REALISED = 0.88
RERUN_CLI = Path(sys.executable).parent / "rerun"
#: The synthetic meeting's record (MeetingOutcome fields).
OUTCOME = dict(area=0, subarea=1, planned_probability=0.93, planned_rounds=1.2, random_subarea=0,
               random_probability=0.41, random_rounds=2.5, random_rounds_realised=4,
               probability=P_REALISED, rounds=ROUNDS, robust=True, consensus_rule="wmsr",
               consensus_converged=True, consensus_iterations=ITERATIONS,
               consensus_value=[1.5, 2.5])


def _ro(a):
    arr = np.array(a)
    arr.setflags(write=False)
    return arr


def _setup_data() -> dict:
    centres = _ro([[c + 0.5, r + 0.5] for r in range(NY) for c in range(NX)])
    idx = np.arange(NY * NX).reshape(NY, NX)
    blocked = np.zeros(NY * NX, dtype=bool)
    blocked[[idx[2, 3], idx[3, 3]]] = True
    areas = [_ro(idx[:, :4].ravel()), _ro(idx[:, 4:].ravel())]
    subareas = [[_ro(idx[:3, :4].ravel()), _ro(idx[3:, :4].ravel())],
                [_ro(idx[:3, 4:].ravel()), _ro(idx[3:, 4:].ravel())]]
    field = np.sin(centres[:, 0]) + 0.3 * centres[:, 1]
    return dict(
        world_size=(float(NX), float(NY)),
        obstacles=[(_ro([3.5, 2.5]), _ro([0.5, 1.0]), 1.5, 0.3),
                   (_ro([6.0, 5.0]), _ro([0.4, 0.2]), 0.8, 0.0)],
        cell_size=CELL,
        grid_shape=(NY, NX),
        centres=centres,
        blocked=_ro(blocked),
        areas=areas,
        subareas=subareas,
        meeting_subareas=[1, None],
        subarea_scores=[_ro([0.41, 0.93]), _ro([0.2, 0.3])],
        true_field=_ro(field),
        robot_names=list(NAMES),
        attacked=list(ATTACKED),
        starts=_ro([[0.5, 1.0], [0.5, 3.0], [0.5, 5.0]]),
        goals=_ro([[7.5, 1.0], [7.5, 3.0], [7.5, 5.0]]),
        true_signal=TRUE_SK[0],
        true_length=TRUE_SK[1],
    )


def _poses(k: int) -> tuple[np.ndarray, np.ndarray]:
    t = 0.2 * k
    true = np.array([[0.5 + 0.3 * t, 1.0 + 2 * j, 0.1 * k + j] for j in range(len(NAMES))])
    return _ro(true), _ro(np.add(true, [0.05, -0.02, 0.01]))


def drive(observer: MissionObserver) -> None:
    """A synthetic two-area mission that calls every observer method."""
    setup = _setup_data()
    observer.on_setup(**setup)
    n, ncell = len(NAMES), NY * NX
    vals = np.linspace(-1.0, 2.0, ncell)
    for k in range(POSES):
        t = 0.2 * k
        true, est = _poses(k)
        observer.on_poses(t=t, true_poses=true, est_poses=est)
        if k in (0, 12):
            area = 0 if k == 0 else 1
            for j in range(n):
                observer.on_plan(t=t, area=area, robot=j,
                                 path=_ro([[0.5, 1.0 + 2 * j], [3.0, 2.0], [4.5, 3.5]]),
                                 q=_ro([3.0, 2.0]), gain=1.5 - 0.1 * j)
        if k % 5 == 4:
            for j in range(n):
                observer.on_measurements(t=t, robot=j, positions=_ro(true[j:j + 1, :2] + [0, 0]),
                                         values=_ro([0.1 * k]), attacked=ATTACKED[j])
        if k == 11:
            for j in range(n):
                observer.on_maps(t=t, robot=j, mean=_ro(vals * (j + 1)),
                                 variance=_ro(np.linspace(0.0, 1.0, ncell)))
            for r in range(ROUNDS):
                p = np.full((n, n), 0.6)
                np.fill_diagonal(p, 0.0)
                realised = np.zeros((n, n), dtype=bool)
                realised[0, 1] = realised[1, 2] = True
                union = realised.copy()
                union[2, 0] = r > 0
                observer.on_comm_round(t=t, meeting=0, round=r, positions=true[:, :2],
                                       probabilities=_ro(p), realised=_ro(realised),
                                       union=_ro(union), robust=r == ROUNDS - 1)
            values = np.stack([np.stack([1 + 0.1 * i + np.arange(n), 2 - 0.1 * i + np.arange(n)],
                                        axis=1) for i in range(ITERATIONS + 1)])
            observer.on_consensus(t=t, meeting=0, values=_ro(values), rule="W-MSR",
                                  converged=True, probability=P_REALISED)
            optional = getattr(observer, "on_consensus_exchanges", None)
            if callable(optional):  # every robot hears every other; all drop the attacker's
                received = np.repeat(values[:-1, :, None, :], n, axis=2)
                received[:, np.arange(n), np.arange(n)] = np.nan
                kept = np.isfinite(received)
                kept[:, ATTACKED.index(True)] = False
                optional(t=t, meeting=0, rule="wmsr", F=1, received=_ro(received),
                         kept=_ro(kept))
            optional = getattr(observer, "on_meeting_outcome", None)
            if callable(optional):
                optional(t=t, meeting=0, outcome=dict(OUTCOME))
            observer.on_metrics(t=t, metrics={"rmse": 0.5, "err_field": 0.25})
            for j in range(n):
                observer.on_robot_metrics(t=t, robot=j,
                                          metrics={"err_signal": 0.1 * j, "err_length": 0.2})
            observer.on_event(t=t, text="meeting 0 reached", level="INFO")
            observer.on_event(t=t, text="robot r1 reading looks off", level="WARNING")


# ------------------------------------------------------------------------------ read back
def _read(path: Path) -> dict[str, dict]:
    """entity path -> {"static": set, "temporal": set of components, "batches": [...]}"""
    out: dict[str, dict] = defaultdict(lambda: {"static": set(), "temporal": set(),
                                                "timelines": set(), "batches": []})
    for chunk in RrdReader(path).stream():
        entry = out[chunk.entity_path]
        batch = chunk.to_record_batch()
        comps = {c for c in batch.schema.names if ":" in c}
        entry["static" if chunk.is_static else "temporal"] |= comps
        entry["timelines"] |= set(chunk.timeline_names)
        entry["batches"].append((chunk.is_static, batch))
    return dict(out)


def _column(entry: dict, component: str, *, static: bool = False) -> list:
    """All rows of one component, concatenated over chunks, sorted by the first timeline."""
    rows = []
    for is_static, batch in entry["batches"]:
        if is_static == static and component in batch.schema.names:
            times = [c for c in batch.schema.names if c in ("sim_time", "consensus_round")]
            key = batch.column(times[0]).to_pylist() if times else [0] * batch.num_rows
            rows += list(zip(key, batch.column(component).to_pylist(), strict=True))
    rows.sort(key=lambda r: r[0])
    return [r[1] for r in rows]


@pytest.fixture(scope="module")
def recording(tmp_path_factory) -> tuple[Path, dict]:
    path = tmp_path_factory.mktemp("rec") / "mission.rrd"
    recorder = RerunRecorder(path, recording_id="test-mission", flush_every=10, trail_stride=4,
                             name="synthetic mission")
    drive(recorder)
    recorder.close()
    return path, _read(path)


def _ent(name: str) -> str:
    return rr.escape_entity_path_part(name)


def test_rrd_verify_passes(recording, tmp_path) -> None:
    path, _ = recording
    env = {**os.environ, "CI": "1", "HOME": str(tmp_path)}
    res = subprocess.run([str(RERUN_CLI), "rrd", "verify", str(path)], env=env,
                         capture_output=True, text=True, timeout=120, check=False)
    assert res.returncode == 0, res.stderr + res.stdout


def test_stores_and_blueprint(recording) -> None:
    path, _ = recording
    reader = RrdReader(path)
    [store] = reader.recordings()
    assert store.application_id == "rmipp"
    assert store.recording_id == "test-mission"
    assert len(reader.blueprints()) == 1
    assert len(reader.store()) > 0  # the footer and manifest were written
    layout = {c.entity_path for c in reader.stream(store=reader.blueprints()[0])}
    for name in NAMES:  # readings accumulate: visible time range from the start to the cursor
        assert any(p.endswith(f"/overrides/world/measurements/{_ent(name)}/visualizers")
                   for p in layout), name
    props = _read(path)["/__properties"]
    assert _column(props, "RecordingInfo:name", static=True) == [["synthetic mission"]]


def test_static_scene(recording) -> None:
    _, ents = recording
    obstacles = ents["/world/obstacles"]
    assert {"Boxes3D:centers", "Boxes3D:half_sizes"} <= obstacles["static"]
    [centres] = _column(obstacles, "Boxes3D:centers", static=True)
    [halves] = _column(obstacles, "Boxes3D:half_sizes", static=True)
    # Flat footprints (a top-down perspective view shows them where they stand); the true
    # height is in the label.
    np.testing.assert_allclose(np.array(centres)[:, :2], [[3.5, 2.5], [6.0, 5.0]], rtol=1e-6)
    np.testing.assert_allclose(np.array(halves)[:, :2], [[0.5, 1.0], [0.4, 0.2]], rtol=1e-6)
    assert max(np.array(halves)[:, 2]) < 0.05
    assert max(np.array(centres)[:, 2]) < 0.05
    assert _column(obstacles, "Boxes3D:labels", static=True) == [
        ["obstacle, 1.5 m high", "obstacle, 0.8 m high"]]
    [grid] = _column(ents["/world/grid"], "Points3D:positions", static=True)
    assert len(grid) == NY * NX
    [colours] = _column(ents["/world/grid"], "Points3D:colors", static=True)
    assert len(set(colours)) == 2  # free and blocked cells are told apart
    for e in ("/world/areas/0", "/world/areas/1", "/world/areas/0/subareas", "/world/meetings"):
        assert "LineStrips3D:strips" in ents[e]["static"], e
    [labels] = _column(ents["/world/meetings"], "LineStrips3D:labels", static=True)
    assert labels == ["meeting 0: P_r 0.930"]  # area 1 has no meeting
    [starts] = _column(ents["/world/starts"], "Points3D:positions", static=True)
    np.testing.assert_allclose(np.array(starts)[:, :2], _setup_data()["starts"])
    [robot_colours] = _column(ents["/world/starts"], "Points3D:colors", static=True)
    # One colour per robot index, whatever its role: robot i is PALETTE[i] in every recording.
    packed = [int.from_bytes(bytes([*c, 255]), "big") for c in PALETTE[:len(NAMES)].tolist()]
    assert robot_colours == packed
    assert len(set(robot_colours)) == len(NAMES)
    red = int.from_bytes(bytes([*RED.tolist(), 255]), "big")
    assert red not in robot_colours  # red marks the attack, not a robot
    blocked_colour = {c for c, b in zip(colours, _setup_data()["blocked"], strict=True) if b}
    assert red not in blocked_colour


def test_attacked_robot_has_a_ring(recording) -> None:
    _, ents = recording
    for j, name in enumerate(NAMES):
        ring = f"/world/robots/{_ent(name)}/attacked"
        assert (ring in ents) == ATTACKED[j], name
        if ATTACKED[j]:
            rows = _column(ents[ring], "Points3D:positions")
            assert len(rows) == POSES  # travels with the pose
            robot = _column(ents[f"/world/robots/{_ent(name)}"], "Boxes3D:centers")
            np.testing.assert_allclose(np.array(rows)[:, 0, :2], np.array(robot)[:, 0, :2])
            [[radius]] = _column(ents[ring], "Points3D:radii", static=True)
            assert radius > 0.36 / 2  # wider than the robot's box: a ring around it


def test_plans_are_cleared_after_each_meeting(recording) -> None:
    _, ents = recording
    clears = [t.total_seconds() for _, b in ents["/world/plans"]["batches"]
              if "Clear:is_recursive" in b.schema.names
              for t in b.column("sim_time").to_pylist()]
    assert clears == [pytest.approx(MEETING_T)]


def test_maps_have_a_numeric_scale(recording) -> None:
    _, ents = recording
    lo, hi = _setup_data()["true_field"].min(), _setup_data()["true_field"].max()
    for entity in ("/maps/true_field", f"/maps/{_ent(NAMES[0])}/mean",
                   f"/maps/{_ent(NAMES[2])}/variance"):
        assert "Image:buffer" in ents[f"{entity}/scale"]["static"], entity
        [labels] = _column(ents[f"{entity}/scale/ticks"], "Points2D:labels", static=True)
        assert len(labels) == 5
        if "variance" not in entity:
            assert [float(x) for x in (labels[0], labels[-1])] == pytest.approx(
                [hi, lo], rel=1e-2)
        else:
            assert float(labels[-1]) == 0.0


def test_true_field_image_is_north_up(recording) -> None:
    _, ents = recording
    field = _setup_data()["true_field"]
    [buf] = _column(ents["/maps/true_field"], "Image:buffer", static=True)
    [fmt] = _column(ents["/maps/true_field"], "Image:format", static=True)
    assert (fmt[0]["height"], fmt[0]["width"]) == (NY, NX)
    img = np.array(buf[0], dtype=float).reshape(NY, NX, 3)
    brightness = img.sum(axis=2)  # viridis runs from dark (low) to bright yellow (high)
    iy, ix = divmod(int(np.argmax(field)), NX)  # centres are row-major from y = 0 upwards
    assert np.unravel_index(np.argmax(brightness), brightness.shape) == (NY - 1 - iy, ix)
    iy, ix = divmod(int(np.argmin(field)), NX)
    assert np.unravel_index(np.argmin(brightness), brightness.shape) == (NY - 1 - iy, ix)


def test_pose_samples_all_recorded(recording) -> None:
    _, ents = recording
    expected = np.stack([_poses(k)[0] for k in range(POSES)])  # (POSES, n, 3)
    for j, name in enumerate(NAMES):
        robot = ents[f"/world/robots/{_ent(name)}"]
        assert {"Boxes3D:centers", "Boxes3D:quaternions", "Arrows3D:vectors"} <= robot["temporal"]
        centres = np.array([r[0] for r in _column(robot, "Boxes3D:centers")])
        assert len(centres) == POSES
        np.testing.assert_allclose(centres[:, :2], expected[:, j, :2], rtol=1e-6)
        quats = np.array([r[0] for r in _column(robot, "Boxes3D:quaternions")])
        yaw = 2 * np.arctan2(quats[:, 2], quats[:, 3])
        np.testing.assert_allclose(np.angle(np.exp(1j * (yaw - expected[:, j, 2]))), 0.0,
                                   atol=1e-5)
        est = ents[f"/world/robots/{_ent(name)}/estimate"]
        assert len(_column(est, "Points3D:positions")) == POSES
        err = [r[0] for r in _column(ents[f"/metrics/pose_error/{_ent(name)}"], "Scalars:scalars")]
        np.testing.assert_allclose(err, np.hypot(0.05, 0.02), rtol=1e-9)
        trail = _column(ents[f"/world/trails/{_ent(name)}"], "LineStrips3D:strips")
        assert len(trail) == len(range(0, POSES, 4)) + 1  # every 4th sample and the last one
        final = np.array(trail[-1][0])
        np.testing.assert_allclose(final[:, :2], expected[:, j, :2], rtol=1e-6)


def test_plans_measurements_maps(recording) -> None:
    _, ents = recording
    for j, name in enumerate(NAMES):
        e = _ent(name)
        assert len(_column(ents[f"/world/plans/{e}"], "LineStrips3D:strips")) == 2
        assert "Points3D:positions" in ents[f"/world/plans/{e}/q"]["temporal"]
        meas = _column(ents[f"/world/measurements/{e}"], "Points3D:positions")
        assert len(meas) == len([k for k in range(POSES) if k % 5 == 4])
        assert (f"/world/measurements/{e}/attacked" in ents) == ATTACKED[j]
        for kind in ("mean", "variance"):
            assert "Image:buffer" in ents[f"/maps/{e}/{kind}"]["temporal"]


def test_communication(recording) -> None:
    _, ents = recording
    base = "/comm/meetings/0"
    arrows = ents[f"{base}/links/arrows"]
    labels = _column(arrows, "Arrows2D:labels")[-1]
    assert sorted(labels) == sorted(f"{u} -> {v}: P = 0.60" for u in range(3) for v in range(3)
                                    if u != v)  # every directed link, both directions
    [texts] = _column(ents[f"{base}/links/arrows/p"], "Points2D:labels")[-1:]
    assert texts == ["0.60"] * 6
    nodes = _column(ents[f"{base}/links/robots"], "Points2D:labels")[-1]
    assert nodes == ["r0", "r1 (attacked)", "robot two"]
    ring = np.array(_column(ents[f"{base}/links/robots"], "Points2D:positions")[-1])
    gaps = [np.hypot(*(ring[a] - ring[b])) for a in range(3) for b in range(a)]
    assert min(gaps) > 4 * _column(ents[f"{base}/links/robots"], "Points2D:radii")[-1][0]
    # Every round of the meeting side by side, then their union; failed links drawn grey.
    captions = [_column(ents[f"{base}/rounds/{i}/caption"], "Points2D:labels")[-1][0]
                for i in range(ROUNDS + 1)]
    assert captions == [*[f"round {k} (2 of 6 links)" for k in range(ROUNDS)],
                        f"union of {ROUNDS} round(s): robust (3 links)"]
    for i in range(ROUNDS):
        got = _column(ents[f"{base}/rounds/{i}/realised"], "Arrows2D:labels")[-1]
        assert sorted(got) == ["0 -> 1: P = 0.60", "1 -> 2: P = 0.60"]
        failed = _column(ents[f"{base}/rounds/{i}/failed"], "LineStrips2D:labels")[-1]
        assert len(failed) == 4
    union = _column(ents[f"{base}/rounds/{ROUNDS}/realised"], "Arrows2D:labels")[-1]
    assert "2 -> 0: P = 0.60" in union
    [table] = _column(ents[f"{base}/table"], "TextDocument:text")[-1]
    probs, rounds = ({li.split("|")[1].strip(): [c.strip() for c in li.split("|")[2:-1]]
                      for li in block.splitlines() if li.startswith("| ")}
                     for block in table.split("\n\n") if block.startswith("| from"))
    assert probs["from \\ to"] == rounds["from \\ to"] == ["0", "1", "2"]
    assert probs["0"] == ["", "0.60", "0.60"]  # sender row, receiver column
    assert rounds["0"] == ["", "0,1,2", "-"]
    assert rounds["1"] == ["-", "", "0,1,2"]
    assert "0: r0, 1: r1 (attacked), 2:" in table
    assert "union is robust" in table
    links = _column(ents["/comm/links"], "LineStrips3D:strips")
    assert len(links[0]) == 6  # every ordered pair has P = 0.6
    robust = [r[0] for r in _column(ents["/comm/robust"], "Scalars:scalars")]
    assert robust == [0.0] * (ROUNDS - 1) + [1.0]


def test_consensus_series(recording) -> None:
    _, ents = recording
    for j, name in enumerate(NAMES):
        for k, quantity in enumerate(("signal", "length")):
            entry = ents[f"/consensus/0/{quantity}/{_ent(name)}"]
            assert entry["timelines"] == {"consensus_round"}
            series = [r[0] for r in _column(entry, "Scalars:scalars")]
            sign = 1 if k == 0 else -1
            expected = [1 + k + sign * 0.1 * i + j for i in range(ITERATIONS + 1)]
            np.testing.assert_allclose(series, expected)
            assert "SeriesLines:names" in entry["static"]
    assert "TextLog:text" in ents["/consensus/0/log"]["temporal"]


def test_metrics_and_log(recording) -> None:
    _, ents = recording
    assert [r[0] for r in _column(ents["/metrics/rmse"], "Scalars:scalars")] == [0.5]
    for name in NAMES:
        assert "Scalars:scalars" in ents[f"/metrics/err_signal/{_ent(name)}"]["temporal"]
    logs = ents["/log"]
    assert {"TextLog:text", "TextLog:level"} <= logs["temporal"]
    assert [r[0] for r in _column(logs, "TextLog:level")] == ["INFO", "WARN"]
    assert not any("log_time" in e["timelines"] for e in ents.values())  # no wall clock


@settings(max_examples=12, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(poses=st.integers(1, 40), flush_every=st.integers(1, 12), stride=st.integers(1, 7),
       points=st.integers(2, 9))
def test_trail_rows_and_batches(tmp_path, poses, flush_every, stride, points) -> None:
    path = tmp_path / f"trail-{poses}-{flush_every}-{stride}-{points}.rrd"
    recorder = RerunRecorder(path, flush_every=flush_every, trail_stride=stride,
                             trail_points=points, blueprint=False)
    recorder.on_setup(**_setup_data())
    for k in range(poses):
        recorder.on_poses(t=0.2 * k, true_poses=_poses(k)[0], est_poses=_poses(k)[1])
    recorder.close()
    ents = _read(path)
    expected = np.stack([_poses(k)[0] for k in range(poses)])
    robot = ents[f"/world/robots/{_ent(NAMES[1])}"]
    assert len(_column(robot, "Boxes3D:centers")) == poses
    rows = sorted({*range(0, poses, stride), poses - 1})
    trail = ents[f"/world/trails/{_ent(NAMES[1])}"]
    strips = _column(trail, "LineStrips3D:strips")
    times = sorted(t for _, b in trail["batches"] if "sim_time" in b.schema.names
                   for t in b.column("sim_time").to_pylist())
    assert [round(t.total_seconds() / 0.2) for t in times] == rows
    for i, [strip] in zip(rows, strips, strict=True):
        strip = np.array(strip)
        assert len(strip) <= points + 1
        np.testing.assert_allclose(strip[0, :2], expected[0, 1, :2], rtol=1e-6)
        np.testing.assert_allclose(strip[-1, :2], expected[i, 1, :2], rtol=1e-6)


# ---------------------------------------------------------------------------- the protocol
class Spy:
    """Records every call (method, kwargs) it receives."""

    def __init__(self) -> None:
        self.calls: list[tuple[str, dict]] = []

    def __getattr__(self, method: str):
        if method not in (*OBSERVER_METHODS, "close"):
            raise AttributeError(method)
        return lambda **kw: self.calls.append((method, kw))


def _params(cls, method: str) -> list[tuple[str, object]]:
    sig = inspect.signature(getattr(cls, method))
    return [(p.name, p.kind) for p in sig.parameters.values() if p.name != "self"]


@pytest.mark.parametrize("method", [*OBSERVER_METHODS, "close"])
def test_same_signatures(method) -> None:
    expected = _params(MissionObserver, method)
    assert all(kind is inspect.Parameter.KEYWORD_ONLY for _, kind in expected)
    assert _params(NullObserver, method) == expected
    assert _params(RerunRecorder, method) == expected


def test_null_and_recorder_receive_the_same_calls(tmp_path) -> None:
    spy_null, spy_rec = Spy(), Spy()
    null = ComposedObserver(spy_null, NullObserver())
    recorder = RerunRecorder(tmp_path / "a.rrd")
    drive(null)
    drive(ComposedObserver(spy_rec, recorder))
    recorder.close()
    assert [m for m, _ in spy_null.calls] == [m for m, _ in spy_rec.calls]
    assert {m for m, _ in spy_null.calls} == set(OBSERVER_METHODS)
    assert recorder.pose_samples == POSES


def test_recorder_neither_mutates_nor_draws_randomness(tmp_path) -> None:
    setup = _setup_data()
    before = {k: np.array(v, dtype=object if k == "obstacles" else None, copy=True)
              for k, v in setup.items() if k not in ("areas", "subareas")}
    # The legacy global generator is read only to prove that nothing draws from it.
    np_state, py_state = np.random.get_state(), random.getstate()  # noqa: NPY002
    recorder = RerunRecorder(tmp_path / "b.rrd")
    drive(recorder)  # every array is read-only: an in-place write would raise
    recorder.close()
    after_np = np.random.get_state()  # noqa: NPY002
    assert random.getstate() == py_state
    np.testing.assert_array_equal(np_state[1], after_np[1])
    assert np_state[2:] == after_np[2:]
    for k, v in before.items():
        if k != "obstacles":
            np.testing.assert_array_equal(np.asarray(setup[k]), v)


def test_composed_observer_fans_out_in_order() -> None:
    a, b = Spy(), Spy()
    both = ComposedObserver(a, b)
    both.on_event(t=1.0, text="x", level="INFO")
    both.close()
    assert a.calls == b.calls == [("on_event", {"t": 1.0, "text": "x", "level": "INFO"}),
                                  ("close", {})]
    with pytest.raises(ValueError, match=r"observer 1 .*lacks observer methods"):
        ComposedObserver(NullObserver(), object())


# ----------------------------------------------------------------------- crash behaviour
def test_exception_in_context_leaves_no_file(tmp_path) -> None:
    path = tmp_path / "crash.rrd"

    def mission() -> None:
        with RerunRecorder(path) as recorder:
            drive(recorder)
            raise RuntimeError("boom")

    with pytest.raises(RuntimeError, match="boom"):
        mission()
    assert not path.exists()
    assert list(tmp_path.iterdir()) == []


def test_killed_process_leaves_only_a_part_file(tmp_path) -> None:
    path = tmp_path / "killed.rrd"
    script = textwrap.dedent(f"""
        import os, sys
        sys.path.insert(0, {str(Path(__file__).resolve().parents[3])!r})
        from rmipp.sim.mission.recording import RerunRecorder
        rec = RerunRecorder({str(path)!r})
        rec._rec.log("log", __import__("rerun").TextLog("before the crash"))
        os._exit(3)
    """)
    env = {**os.environ, "CI": "1", "HOME": str(tmp_path)}
    res = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True,
                         timeout=120, check=False)
    assert res.returncode == 3, res.stderr
    assert not path.exists()
    leftovers = [p.name for p in tmp_path.iterdir() if p.name != ".config"]
    assert len(leftovers) == 1
    assert leftovers[0].startswith(".killed.rrd.")
    assert leftovers[0].endswith(".part")


def test_close_is_idempotent_and_final(tmp_path) -> None:
    recorder = RerunRecorder(tmp_path / "c.rrd", blueprint=False)
    recorder.on_setup(**_setup_data())
    recorder.close()
    recorder.close()
    assert (tmp_path / "c.rrd").exists()
    assert RrdReader(tmp_path / "c.rrd").blueprints() == []
    with pytest.raises(RuntimeError, match="closed"):
        recorder.on_event(t=0.0, text="late")


# --------------------------------------------------------------------------- bad input
def test_bad_input_is_rejected(tmp_path) -> None:
    with pytest.raises(ValueError, match=r"x\.txt' must end in '\.rrd'"):
        RerunRecorder(tmp_path / "x.txt")
    with pytest.raises(ValueError, match="flush_every=0"):
        RerunRecorder(tmp_path / "y.rrd", flush_every=0)
    with RerunRecorder(tmp_path / "d.rrd") as recorder:
        with pytest.raises(RuntimeError, match="on_setup must be called"):
            recorder.on_event(t=0.0, text="too early")
        recorder.on_setup(**_setup_data())
        with pytest.raises(ValueError, match=r"true_poses has shape \(2, 3\); expected \(3, 3\)"):
            recorder.on_poses(t=0.0, true_poses=np.zeros((2, 3)), est_poses=np.zeros((3, 3)))
        with pytest.raises(ValueError, match=r"robot=5; expected an index in \[0, 3\)"):
            recorder.on_maps(t=0.0, robot=5, mean=np.zeros(NY * NX), variance=np.zeros(NY * NX))
        with pytest.raises(ValueError, match="level='LOUD'"):
            recorder.on_event(t=0.0, text="x", level="LOUD")
        with pytest.raises(ValueError, match="metric 'rmse'='high'; expected a number"):
            recorder.on_metrics(t=0.0, metrics={"rmse": "high"})


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("grid_shape", (2, 2), r"expected grid_shape \(2, 2\)"),
        ("meeting_subareas", [2, None], r"meeting_subareas\[0\]=2; expected None or an index"),
        ("meeting_subareas", [1], r"meeting_subareas has 1 entries; expected one per area \(2\)"),
        ("subarea_scores", [np.zeros(3), np.zeros(2)], r"subarea_scores\[0\] has 3 scores"),
        ("starts", np.zeros((2, 2)), r"starts has shape \(2, 2\); expected \(3, 2\)"),
        ("attacked", [True], "3 robot names and 1 attacked flags"),
    ],
)
def test_bad_setup_is_rejected(tmp_path, field, value, message) -> None:
    bad = {**_setup_data(), field: value}
    with RerunRecorder(tmp_path / "e.rrd") as recorder, pytest.raises(ValueError, match=message):
        recorder.on_setup(**bad)


def test_unscored_subareas_are_drawn_without_scores(tmp_path) -> None:
    path = tmp_path / "unscored.rrd"
    with RerunRecorder(path, blueprint=False) as recorder:
        recorder.on_setup(**{**_setup_data(), "subarea_scores": [np.zeros(0), np.zeros(0)]})
    ents = _read(path)
    assert _column(ents["/world/meetings"], "LineStrips3D:labels", static=True) == [["meeting 0"]]
    [labels] = _column(ents["/world/areas/0/subareas"], "LineStrips3D:labels", static=True)
    assert labels == ["0.0", "0.1"]


# ------------------------------------------------------------------- what the viewer shows
def _blueprint(path: Path) -> dict[str, dict]:
    """Blueprint entity path -> {component: first value}."""
    reader = RrdReader(path)
    out: dict[str, dict] = defaultdict(dict)
    for chunk in reader.stream(store=reader.blueprints()[0]):
        batch = chunk.to_record_batch()
        for name in batch.schema.names:
            if ":" in name:
                out[chunk.entity_path][name] = batch.column(name).to_pylist()[0]
    return dict(out)


def test_robots_have_no_static_geometry(recording) -> None:
    """Half sizes and labels travel with the poses: no box at the origin on other timelines."""
    _, ents = recording
    for j, name in enumerate(NAMES):
        robot = ents[f"/world/robots/{_ent(name)}"]
        assert not {"Boxes3D:half_sizes", "Boxes3D:labels", "Boxes3D:centers"} & robot["static"]
        assert {"Boxes3D:half_sizes", "Boxes3D:labels"} <= robot["temporal"]
        labels = _column(robot, "Boxes3D:labels")
        assert len(labels) == POSES
        assert labels[0] == [f"{name} (attacked)" if ATTACKED[j] else name]
        np.testing.assert_allclose(_column(robot, "Boxes3D:half_sizes")[0], [[0.25, 0.18, 0.1]],
                                   rtol=1e-6)
    for entity, entry in ents.items():  # nothing static that needs a position lacks one
        if entity.startswith(("/world/robots", "/world/trails", "/world/plans")):
            assert not {c for c in entry["static"] if c.endswith(
                (":positions", ":centers", ":half_sizes", ":labels", ":strips"))}, entity


def test_clutter_labels_are_hidden(recording) -> None:
    _, ents = recording
    for entity in ("/world/starts", "/world/goals", "/world/areas/0/subareas"):
        comp = "Points3D:show_labels" if "subareas" not in entity else "LineStrips3D:show_labels"
        assert _column(ents[entity], comp, static=True) == [[False]], entity
    for name in NAMES:
        assert _column(ents[f"/world/plans/{_ent(name)}"], "LineStrips3D:show_labels")[0] == [False]
        assert _column(ents[f"/world/plans/{_ent(name)}/q"], "Points3D:show_labels")[0] == [False]
    [labels] = _column(ents["/world/meetings/labels"], "Points3D:labels", static=True)
    assert labels == ["meeting 0: P_r 0.930"]


def test_final_meeting_surrounds_the_goals(recording) -> None:
    _, ents = recording
    final = ents["/world/meetings/final"]
    [[strip]] = _column(final, "LineStrips3D:strips", static=True)
    goals = _setup_data()["goals"]
    strip = np.array(strip)
    np.testing.assert_allclose(strip[:, :2].min(axis=0), goals.min(axis=0) - CELL / 2)
    np.testing.assert_allclose(strip[:, :2].max(axis=0), goals.max(axis=0) + CELL / 2)
    assert _column(final, "LineStrips3D:labels", static=True) == [["final meeting"]]
    assert _column(ents["/world/meetings/final/label"], "Points3D:labels",
                   static=True) == [["final meeting"]]


def test_blocked_cells_are_marked(recording) -> None:
    _, ents = recording
    blocked = _setup_data()["blocked"]
    [boxes] = _column(ents["/world/grid/blocked"], "Boxes3D:centers", static=True)
    np.testing.assert_allclose(np.array(boxes)[:, :2], _setup_data()["centres"][blocked])
    [buf] = _column(ents["/maps/true_field"], "Image:buffer", static=True)
    img = np.array(buf[0]).reshape(NY, NX, 3)
    grey = np.all(img == img[..., :1], axis=2)  # viridis has no grey
    rows, cols = np.nonzero(grey)
    centres = _setup_data()["centres"][blocked]
    assert sorted(zip(rows.tolist(), cols.tolist(), strict=True)) == sorted(
        (NY - 1 - int(y), int(x)) for x, y in centres)


def test_plan_gain_and_final_metrics_are_points(recording) -> None:
    _, ents = recording
    for entity in ("/metrics/rmse", f"/metrics/plan_gain/{_ent(NAMES[0])}",
                   f"/metrics/err_signal/{_ent(NAMES[2])}"):
        assert "SeriesPoints:names" in ents[entity]["static"], entity
        assert "SeriesLines:names" not in ents[entity]["static"], entity
    assert "SeriesLines:names" in ents[f"/metrics/pose_error/{_ent(NAMES[0])}"]["static"]
    [[team]] = _column(ents["/metrics/rmse"], "SeriesPoints:colors", static=True)
    rgb = [(team >> s) & 255 for s in (24, 16, 8)]
    assert 80 <= min(rgb) <= max(rgb) <= 170  # mid grey: readable on the light and dark theme


def test_summary_tables(recording) -> None:
    _, ents = recording
    docs = _column(ents["/metrics/summary"], "TextDocument:text")
    assert docs[0][0].startswith("No metrics yet")
    text = docs[-1][0]
    lines = text.splitlines()
    assert f"s_k = {TRUE_SK[0]:.4g}, l_k = {TRUE_SK[1]:.4g}" in text  # the truth
    assert "**Attacked:** r1" in text
    robot_rows = {line.split("|")[1].strip(): [c.strip() for c in line.split("|")[2:-1]]
                  for line in lines if line.startswith("| r")}
    header = [c.strip() for c in next(li for li in lines if li.startswith("| robot ")).split("|")]
    assert header[2:6] == ["s_k", "l_k", "err(s_k)", "err(l_k)"]  # the command line's names
    for j, name in enumerate(NAMES):  # learned = after the last consensus, then the errors
        label = f"{name} (attacked)" if ATTACKED[j] else name
        learned = [1 + 0.1 * ITERATIONS + j, 2 - 0.1 * ITERATIONS + j]
        assert robot_rows[label] == [f"{v:.4g}" for v in (*learned, 0.1 * j, 0.2)]
    assert "| RMSE | 0.5 |" in text
    assert "| err(y) | 0.25 |" in text
    # The meeting as its record has it: subarea, planned/realised P_r and rounds, and sb^r.
    rows = [[c.strip() for c in li.split("|")[1:-1]] for li in lines if li.startswith("| 0 |")]
    assert rows[0] == ["0", "1", "0.93", f"{P_REALISED:.4g}", "1.2", str(ROUNDS), "0", "0.41",
                       "2.5", "4"]
    honest = [j for j, a in enumerate(ATTACKED) if not a]
    s_final = np.mean([1 + 0.1 * ITERATIONS + j for j in honest])
    assert rows[1] == ["0", "W-MSR", str(ITERATIONS), "yes", "yes", f"{s_final:.4g}",
                       f"{np.mean([2 - 0.1 * ITERATIONS + j for j in honest]):.4g}"]
    assert max(len(r) for r in rows) <= 10  # narrow enough for the panel


def _bar_lengths(entry: dict) -> np.ndarray:
    strips = _column(entry, "LineStrips2D:strips")[-1]
    return np.array([s[1][0] - s[0][0] for s in strips])


def test_final_errors_are_one_grouped_chart(recording) -> None:
    _, ents = recording
    bars = ents["/metrics/final/bars"]
    names = _column(bars, "LineStrips2D:labels")[-1]
    assert names == ["r0", "r1 (attacked)", "robot two"] * 2  # err(s_k), err(l_k) panels
    # Bars of a panel are proportional to the values; the largest fills the panel.
    length = _bar_lengths(bars)
    np.testing.assert_allclose(length[:3] / length[2], [0.0, 0.5, 1.0], atol=0.01)
    np.testing.assert_allclose(length[3:], length[3])
    texts = _column(ents["/metrics/final/labels"], "Points2D:labels")[-1]
    assert texts[0] == "err(s_k) (final, per robot)"
    assert texts[1:7] == ["r0", "0", "r1 (attacked)", "0.1", "robot two", "0.2"]
    frames = _column(ents["/metrics/final/frames"], "Boxes2D:half_sizes")[-1]
    assert len(frames) == 2  # the attacker's bar is framed in both panels


def test_meeting_chart_from_the_record(recording) -> None:
    _, ents = recording
    texts = _column(ents["/meetings/chart/labels"], "Points2D:labels")[-1]
    assert texts[0] == "meeting 0 (sb* = 1): P_r"
    assert texts[1:7] == ["planned at sb*", "0.93", "realised", f"{P_REALISED:.3g}",
                          "planned at sb^r = 0", "0.41"]
    assert texts[7] == "meeting 0: communication rounds"
    assert texts[8:16] == ["expected at sb*", "1.2", "used", str(ROUNDS), "expected at sb^r",
                           "2.5", "taken at sb^r", "4"]
    length = _bar_lengths(ents["/meetings/chart/bars"])
    np.testing.assert_allclose(length[:3] / length[:3].max() * 1.0,
                               np.array([0.93, P_REALISED, 0.41]) / 0.93)  # P_r: scale 0..1
    np.testing.assert_allclose(length[3:] / length[3:].max(), np.array([1.2, 3, 2.5, 4]) / 4)


def test_default_blueprint_layout(recording) -> None:
    path, _ = recording
    bp = _blueprint(path)
    assert bp["/blueprint_panel"]["PanelBlueprint:state"] == [2]  # collapsed
    assert bp["/selection_panel"]["PanelBlueprint:state"] == [2]
    assert bp["/time_panel"]["TimePanelBlueprint:state"] == [2]  # collapsed to its controls
    views = {v["ViewBlueprint:display_name"][0]: k for k, v in bp.items()
             if "ViewBlueprint:display_name" in v}
    eye = bp[f"{views['World']}/EyeControls3D"]
    [pos], [target] = eye["EyeControls3D:position"], eye["EyeControls3D:look_target"]
    assert target[1] == pytest.approx(NY / 2)
    assert NX / 2 < target[0] < NX  # the legend stands right of the world
    assert pos[2] > max(NX, NY)  # above the world, looking down
    np.testing.assert_allclose(pos[:2], target[:2], atol=0.1 * NY)
    assert eye["EyeControls3D:eye_up"] == [[0.0, 1.0, 0.0]]
    containers = {v["ContainerBlueprint:display_name"][0]: v for k, v in bp.items()
                  if "ContainerBlueprint:display_name" in v}
    tabs = containers["Plots"]["ContainerBlueprint:contents"]
    assert tabs[0] == views["Summary"].lstrip("/")  # the Summary is the first tab
    for name in ("Summary", "Map colours", "Final errors", "Pose error", "Plan gain",
                 "s_k of every robot: its own fit, then the agreed value, at each meeting",
                 "meeting 0: s_k and l_k per iteration, values trimmed",
                 "meeting 0: what W-MSR trimmed", "meeting 0: P[u -> v] of every link",
                 "Meetings"):
        assert name in views, name
    for name in ("Consensus", "W-MSR", "Communication", "Maps"):
        assert name in containers, name
    # Every default view is alive on sim_time: none needs another timeline.
    assert not [v for v in views if "timeline" in v]
    # Entity filters: only a trailing /** is a wildcard; '/*' would match nothing.
    queries = [q for v in bp.values() for k, qs in v.items() if k.endswith(":query")
               for q in (qs or [])]
    assert queries
    assert not [q for q in queries if q.rstrip().endswith("/*")]
    axis = bp[f"{views['Pose error']}/TimeAxis"]
    assert any("view_range" in k for k in axis)


def test_blueprint_opens_the_tab_asked_for(tmp_path) -> None:
    from rmipp.sim.mission.recording.blueprint import TABS, default_blueprint

    recorder = RerunRecorder(tmp_path / "t.rrd", active_tab="W-MSR")
    drive(recorder)
    recorder.close()
    layout = recorder.layout()
    assert layout.active_tab == "W-MSR"
    assert layout.exchange_meetings == [0]
    bp = _blueprint(tmp_path / "t.rrd")
    [plots] = [v for v in bp.values() if v.get("ContainerBlueprint:display_name") == ["Plots"]]
    assert plots["ContainerBlueprint:active_tab"] == [plots["ContainerBlueprint:contents"][
        TABS.index("W-MSR")]]
    with pytest.raises(ValueError, match="active_tab"):
        RerunRecorder(tmp_path / "u.rrd", active_tab="Nope")
    with pytest.raises(ValueError, match="active_tab"):
        default_blueprint(dataclasses.replace(layout, active_tab="Nope"))


def test_comm_round_timeline_restarts_per_meeting_and_links_clear(tmp_path) -> None:
    path = tmp_path / "comm.rrd"
    n = len(NAMES)
    p = np.full((n, n), 0.5)
    real = np.eye(n, dtype=bool)
    with RerunRecorder(path, blueprint=False) as recorder:
        recorder.on_setup(**_setup_data())
        sent = []
        for meeting, rounds, t in ((0, 3, 5.0), (2, 2, 9.0)):
            recorder.on_poses(t=t, true_poses=_poses(0)[0], est_poses=_poses(0)[1])
            for k in range(1, rounds + 1):
                recorder.on_comm_round(t=t, meeting=meeting, round=k,
                                       positions=_poses(0)[0][:, :2], probabilities=p,
                                       realised=real, union=real, robust=False)
                sent.append(1000 * meeting + k)
            recorder.on_poses(t=t, true_poses=_poses(1)[0], est_poses=_poses(1)[1])  # same t
            recorder.on_poses(t=t + 0.2, true_poses=_poses(2)[0], est_poses=_poses(2)[1])
    ents = _read(path)
    seqs = sorted(s for _, b in ents["/comm/robust"]["batches"] if "comm_round" in b.schema.names
                  for s in b.column("comm_round").to_pylist())
    assert seqs == sent
    clears = sorted(t.total_seconds() for _, b in ents["/comm/links"]["batches"]
                    if "Clear:is_recursive" in b.schema.names
                    for t in b.column("sim_time").to_pylist())
    assert clears == [5.2, 9.2]  # the first pose after each meeting, not one at its time


def test_measurements_at_their_own_times(tmp_path) -> None:
    path = tmp_path / "times.rrd"
    pos = _ro([[1.0, 1.0], [2.0, 1.5], [3.0, 2.0], [4.0, 2.5]])
    vals, times = _ro([0.1, 0.5, 0.9, 1.3]), _ro([1.0, 1.5, 2.25, 3.0])
    with RerunRecorder(path, blueprint=False) as recorder:
        recorder.on_setup(**_setup_data())
        for j in range(len(NAMES)):
            recorder.on_measurements(t=3.0, robot=j, positions=pos, values=vals,
                                     attacked=ATTACKED[j], times=times)
        with pytest.raises(ValueError, match=r"times has shape \(2,\); expected \(4\)"):
            recorder.on_measurements(t=3.0, robot=0, positions=pos, values=vals,
                                     attacked=False, times=np.zeros(2))
    ents = _read(path)
    for j, name in enumerate(NAMES):
        entry = ents[f"/world/measurements/{_ent(name)}"]
        rows = [(t.total_seconds(), p) for _, b in entry["batches"]
                for t, p in zip(b.column("sim_time").to_pylist(),
                                b.column("Points3D:positions").to_pylist(), strict=True)]
        assert [t for t, _ in sorted(rows)] == times.tolist()
        np.testing.assert_allclose([p[0][:2] for _, p in sorted(rows)], pos)
        attacked = f"/world/measurements/{_ent(name)}/attacked"
        assert (attacked in ents) == ATTACKED[j]
        if ATTACKED[j]:
            ring = _column(ents[attacked], "Points3D:radii")
            value = _column(entry, "Points3D:radii")
            assert len(ring) == len(times)
            assert ring[0][0] > value[0][0]
            z_ring = _column(ents[attacked], "Points3D:positions")[0][0][2]
            assert z_ring < _column(entry, "Points3D:positions")[0][0][2]  # drawn behind


def test_not_applicable_metrics_are_skipped(tmp_path) -> None:
    path = tmp_path / "none.rrd"
    with RerunRecorder(path, blueprint=False) as recorder:
        recorder.on_setup(**_setup_data())
        recorder.on_metrics(t=2.0, metrics={"planned_rounds": None, "rmse": 0.5})
    ents = _read(path)
    assert "Scalars:scalars" not in ents.get("/metrics/planned_rounds", {"temporal": set()})[
        "temporal"]
    assert [r[0] for r in _column(ents["/metrics/rmse"], "Scalars:scalars")] == [0.5]
    text = _column(ents["/metrics/summary"], "TextDocument:text")[-1][0]
    assert "| #t plan | n/a |" in text  # the command line's name


def _sim_rows(entry: dict, component: str = "Scalars:scalars") -> list[tuple[float, object]]:
    """(sim_time seconds, value) of every temporal row of one component, in time order."""
    rows = []
    for is_static, batch in entry["batches"]:
        if not is_static and component in batch.schema.names and "sim_time" in batch.schema.names:
            rows += [(t.total_seconds(), v) for t, v in zip(
                batch.column("sim_time").to_pylist(), batch.column(component).to_pylist(),
                strict=True)]
    return sorted(rows, key=lambda r: r[0])


def test_consensus_and_truth_on_sim_time(recording) -> None:
    """Each meeting leaves the own fit at its sim_time and the agreed value just after (a
    step); the last value is held to the end of the mission; the truth spans the mission."""
    _, ents = recording
    values = np.stack([np.stack([1 + 0.1 * i + np.arange(3), 2 - 0.1 * i + np.arange(3)],
                                axis=1) for i in range(ITERATIONS + 1)])
    end = 0.2 * (POSES - 1)
    after = MEETING_T * (1 + STEP_SHARE)  # the first meeting: a share of the time since 0
    for k, part in enumerate(("s_k", "l_k")):
        truth = _sim_rows(ents[f"/consensus/{part}/truth"])
        assert [v[0] for _, v in truth] == [TRUE_SK[k]] * len(truth)
        times = [t for t, _ in truth]
        assert times[0] == 0.0
        assert times[-1] == pytest.approx(end)
        assert times[1] == pytest.approx(MEETING_T)
        [[name]] = _column(ents[f"/consensus/{part}/truth"], "SeriesLines:names", static=True)
        assert name == f"true {part}"
        for j, robot in enumerate(NAMES):
            entry = ents[f"/consensus/{part}/{_ent(robot)}"]
            rows = _sim_rows(entry)
            assert [t for t, _ in rows] == pytest.approx([MEETING_T, after, end])
            assert [v[0] for _, v in rows] == pytest.approx(
                [values[0, j, k], values[-1, j, k], values[-1, j, k]])
            [[mode]] = _column(entry, "SeriesLines:interpolation_mode", static=True)
            assert mode == rr.components.InterpolationMode.StepAfter.value  # drawn as steps
            [[shown]] = _column(entry, "SeriesLines:names", static=True)
            assert shown == (f"{robot} (attacked)" if ATTACKED[j] else robot)


def test_meetings_on_sim_time(recording) -> None:
    _, ents = recording
    markers = set()
    for entity, expected in (("/meetings/P_r/planned", 0.93),
                             ("/meetings/P_r/realised", P_REALISED),
                             ("/meetings/P_r/random", 0.41),
                             ("/meetings/rounds/realised", ROUNDS),
                             ("/meetings/rounds/planned", 1.2),
                             ("/meetings/rounds/random", 4),
                             ("/meetings/rounds/random_planned", 2.5)):
        [(t, value)] = _sim_rows(ents[entity])
        assert t == pytest.approx(MEETING_T), entity
        assert value == pytest.approx([expected]), entity
        assert "SeriesPoints:names" in ents[entity]["static"], entity
        [[marker]] = _column(ents[entity], "SeriesPoints:markers", static=True)
        [[size]] = _column(ents[entity], "SeriesPoints:marker_sizes", static=True)
        markers.add((entity.rsplit("/", 2)[1], marker, size))
    assert len(markers) == 7  # planned and realised stay apart even when equal




def test_link_table_two_narrow_matrices_hold_every_link():
    """The communication tab's text: every off-diagonal P[u -> v] and the rounds that realised
    u -> v, read back from the two Markdown matrices, equal the inputs; rows stay narrow for a
    team of six (no sideways scrolling beside the drawing)."""
    from rmipp.sim.mission.recording.comm import link_table

    rng = np.random.default_rng(3)
    n = 6
    prob = rng.uniform(0.0, 1.0, (n, n))
    history = [(k, rng.uniform(size=(n, n)) < 0.5) for k in (1, 2, 3)]
    labels = [f"robot{i}" + (" (attacker)" if i in (0, 3) else "") for i in range(n)]
    text = link_table(labels, prob, history, robust=False)
    tables = [block.splitlines() for block in text.split("\n\n") if block.startswith("| from")]
    assert len(tables) == 2
    for table in tables:
        assert max(len(row) for row in table) <= 60
    cells = [[row.strip("|").split("|")[1:] for row in table[2:]] for table in tables]
    for u in range(n):
        for v in range(n):
            got_p, got_r = cells[0][u][v].strip(), cells[1][u][v].strip()
            if u == v:
                assert got_p == got_r == ""
                continue
            assert float(got_p) == pytest.approx(prob[u, v], abs=0.005)
            want = [str(k) for k, mat in history if mat[u, v]]
            assert got_r == (",".join(want) if want else "-")
    assert "not robust" in text
    assert "3: robot3 (attacker)" in text
