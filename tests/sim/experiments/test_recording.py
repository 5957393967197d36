"""The experiment recording: per-run metrics on a ``run`` timeline, read back with RrdReader."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest
from rerun.chunk import RrdReader

from rmipp.sim.commands import cli as rmipp_cli
from rmipp.sim.experiments.recording import METRICS, record_experiment, run_metrics

ROOT = Path(__file__).resolve().parents[3]
QUICKSTART = ROOT / "scenarios" / "quickstart.toml"


def _line(seed: int, rule: str, *, ok: bool = True, scenario: str = "demo") -> dict:
    if not ok:
        return {"key": f"{seed}/{rule}", "scenario": scenario, "seed": seed, "rule": rule,
                "status": "error", "error": "RuntimeError: boom"}
    base = 0.1 * seed + (0.5 if rule == "linear" else 0.0)
    summary = {"err_signal": base, "err_length": 2 * base, "err_field": 0.3 + base,
               "rmse": 0.4 + base, "planned_probability": 0.9, "rounds": 1.0 + seed}
    meetings = [{"subarea": 1, "probability": 0.8 + 0.01 * seed},
                {"subarea": None, "probability": 0.1}]  # the final meeting is not averaged
    record = {"summary": summary, "meetings": meetings, "true_signal": 1.0 + seed,
              "true_length": 2.0 + seed}
    return {"key": f"{seed}/{rule}", "scenario": scenario, "seed": seed, "rule": rule,
            "status": "ok", "record": record}


def _series(path: Path) -> dict[str, list[tuple[int, float]]]:
    """entity path -> sorted (run, value) of its Scalars."""
    out: dict[str, list[tuple[int, float]]] = defaultdict(list)
    for chunk in RrdReader(path).stream():
        batch = chunk.to_record_batch()
        if "Scalars:scalars" in batch.schema.names and "run" in batch.schema.names:
            out[chunk.entity_path] += [
                (int(r), float(v[0])) for r, v in zip(batch.column("run").to_pylist(),
                                                      batch.column("Scalars:scalars").to_pylist(),
                                                      strict=True)]
    return {k: sorted(v) for k, v in out.items()}


def _texts(path: Path, entity: str, component: str) -> list[str]:
    texts = []
    for chunk in RrdReader(path).stream():
        if chunk.entity_path == entity:
            batch = chunk.to_record_batch()
            if component in batch.schema.names:
                texts += [row[0] for row in batch.column(component).to_pylist()]
    return texts


def test_run_metrics_average_the_planned_meetings_only():
    metrics = run_metrics(_line(3, "wmsr")["record"])
    assert metrics["realised_probability"] == pytest.approx(0.83)
    assert metrics["err_signal"] == pytest.approx(0.3)
    assert set(metrics) == {k for k, _ in METRICS}


def test_experiment_recording_round_trip(tmp_path):
    lines = [_line(s, r) for s in (4, 0, 2) for r in ("linear", "wmsr")]
    lines.append(_line(5, "wmsr", ok=False))
    path = record_experiment(tmp_path / "exp.rrd", lines, name="demo experiment")
    assert path.is_file()
    assert not list(tmp_path.glob(".*.part"))
    series = _series(path)
    for rule, offset in (("wmsr", 0.0), ("linear", 0.5)):
        rows = series[f"/experiment/demo/err_signal/{rule}"]
        assert [r for r, _ in rows] == [0, 2, 4]  # the run timeline is the seed
        np.testing.assert_allclose([v for _, v in rows], [0.1 * s + offset for s in (0, 2, 4)])
        realised = series[f"/experiment/demo/realised_probability/{rule}"]
        np.testing.assert_allclose([v for _, v in realised], [0.8, 0.82, 0.84])
    truth = series["/experiment/demo/truth/s_k"]
    assert truth == [(0, 1.0), (2, 3.0), (4, 5.0)]
    [failure] = _texts(path, "/experiment/demo/failures", "TextLog:text")
    assert failure == "seed 5 wmsr: RuntimeError: boom"
    [summary] = _texts(path, "/experiment/demo/summary", "TextDocument:text")
    expected = np.array([0.0, 0.2, 0.4])
    assert f"{expected.mean():.4g} ± {expected.std(ddof=1):.2g} (n=3)" in summary
    assert "7 runs, 1 failed" in summary
    reader = RrdReader(path)
    assert len(reader.blueprints()) == 1
    names = set()
    for chunk in reader.stream(store=reader.blueprints()[0]):
        batch = chunk.to_record_batch()
        for col in ("ViewBlueprint:display_name", "TimePanelBlueprint:timeline"):
            if col in batch.schema.names:
                names |= {str(v[0]) for v in batch.column(col).to_pylist()}
    assert {"Summary", "err(s_k)", "P_r realised", "comm rounds #_t", "run"} <= names


def test_experiment_recording_bad_input(tmp_path):
    with pytest.raises(ValueError, match=r"must end in '\.rrd'"):
        record_experiment(tmp_path / "exp.txt", [_line(0, "wmsr")])
    with pytest.raises(ValueError, match="no results lines"):
        record_experiment(tmp_path / "exp.rrd", [])


def test_montecarlo_writes_a_recording(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("RMIPP_CACHE", str(tmp_path / "cache"))
    rrd = tmp_path / "mc.rrd"
    code = rmipp_cli.main(["montecarlo", str(QUICKSTART), "--runs", "1", "--workers", "1",
                           "--backend", "kinematic", "--out", str(tmp_path / "mc"),
                           "--no-progress", "--record", str(rrd)])
    assert code == 0
    assert f"recording: {rrd}" in capsys.readouterr().out
    series = _series(rrd)
    assert {f"/experiment/quickstart/err_field/{r}" for r in ("wmsr", "linear")} <= set(series)
    assert [r for r, _ in series["/experiment/quickstart/err_field/wmsr"]] == [0]


def test_bad_record_path_is_refused_before_running(tmp_path, capsys):
    code = rmipp_cli.main(["montecarlo", str(QUICKSTART), "--runs", "1",
                           "--out", str(tmp_path / "mc"), "--record", str(tmp_path / "x.txt")])
    assert code == 2
    assert "--record" in capsys.readouterr().err
    assert not (tmp_path / "mc").exists()
