"""Monte Carlo experiments: executors agree, interruption loses nothing, failures are recorded."""

from __future__ import annotations

import gzip
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from rmipp.sim.commands import cli as rmipp_cli
from rmipp.sim.experiments.runner import (
    MANIFEST,
    RESULTS,
    TIMINGS,
    by_seed,
    execute,
    read_results,
    run_experiment,
    run_task,
)
from rmipp.sim.mission.scenario import load_scenario, scenario_to_dict, with_overrides

ROOT = Path(__file__).resolve().parents[3]
QUICKSTART = ROOT / "scenarios" / "quickstart.toml"
RUNS = 2

#: quickstart on the kinematic backend: about half a second per mission.
FAST = {"motion.backend": "kinematic"}


@pytest.fixture(scope="module")
def cache_dir(tmp_path_factory):
    path = tmp_path_factory.mktemp("commcache")
    old = os.environ.get("RMIPP_CACHE")
    os.environ["RMIPP_CACHE"] = str(path)  # inherited by pool and cluster workers
    yield path
    if old is None:
        os.environ.pop("RMIPP_CACHE", None)
    else:
        os.environ["RMIPP_CACHE"] = old


@pytest.fixture(scope="module")
def scenario():
    return with_overrides(load_scenario(QUICKSTART), FAST)


@pytest.fixture(scope="module")
def reference(tmp_path_factory, scenario, cache_dir):
    """An uninterrupted in-process experiment: the bytes every other run must reproduce."""
    out = tmp_path_factory.mktemp("reference")
    result = run_experiment(scenario, runs=RUNS, out=out, workers=1, progress=False)
    assert result.complete
    assert result.ok == 2 * RUNS
    return out


def test_reference_file_is_canonical_and_complete(reference, scenario):
    lines = read_results(reference / RESULTS)
    assert [(d["seed"], d["rule"]) for d in lines] == [
        (s, r) for s in range(RUNS) for r in ("linear", "wmsr")
    ]
    for line in lines:
        assert line["status"] == "ok"
        assert line["scenario"] == "quickstart"
        assert line["key"] == f"{line['seed']}/{line['rule']}"
        record = line["record"]
        assert record["seed"] == line["seed"]
        assert record["rule"] == line["rule"]
        assert "timings" not in record
    # Paired runs share the field; different seeds draw different fields.
    assert lines[0]["record"]["true_signal"] == lines[1]["record"]["true_signal"]
    assert lines[0]["record"]["true_signal"] != lines[2]["record"]["true_signal"]
    manifest = json.loads((reference / MANIFEST).read_text())
    assert manifest["scenario"]["name"] == "quickstart"
    assert manifest["scenario"]["motion"]["backend"] == "kinematic"
    timings = [json.loads(t) for t in (reference / TIMINGS).read_text().splitlines()]
    assert len(timings) == 2 * RUNS
    assert all(t["seconds"] > 0 for t in timings)


def test_local_pool_and_dask_cluster_give_identical_records(reference, scenario, tmp_path):
    distributed = pytest.importorskip("distributed")
    pool = run_experiment(scenario, runs=RUNS, out=tmp_path / "pool", workers=2, progress=False)
    assert pool.results_path.read_bytes() == (reference / RESULTS).read_bytes()
    with (
        distributed.LocalCluster(
            n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None
        ) as cluster,
    ):
        dask = run_experiment(
            scenario,
            runs=RUNS,
            out=tmp_path / "dask",
            scheduler=cluster.scheduler_address,
            progress=False,
        )
    assert dask.complete
    assert dask.results_path.read_bytes() == (reference / RESULTS).read_bytes()
    pids = {json.loads(t)["pid"] for t in (tmp_path / "dask" / TIMINGS).read_text().splitlines()}
    assert os.getpid() not in pids  # the work ran on the cluster


def test_resume_after_a_torn_line_gives_the_same_file(reference, scenario, tmp_path):
    out = tmp_path / "resumed"
    out.mkdir()
    (out / MANIFEST).write_bytes((reference / MANIFEST).read_bytes())
    lines = (reference / RESULTS).read_bytes().splitlines(keepends=True)
    # What a crash leaves: some runs in completion order, then half a line.
    torn = lines[3][: len(lines[3]) // 2]
    (out / RESULTS).write_bytes(lines[2] + lines[0] + torn)
    assert len(read_results(out / RESULTS)) == 2  # the torn line is dropped
    result = run_experiment(scenario, runs=RUNS, out=out, workers=1, resume=True, progress=False)
    assert result.skipped == 2
    assert result.ran == 2
    assert (out / RESULTS).read_bytes() == (reference / RESULTS).read_bytes()
    # Resuming a finished experiment runs nothing and leaves the bytes alone.
    again = run_experiment(scenario, runs=RUNS, out=out, workers=1, resume=True, progress=False)
    assert again.ran == 0
    assert (out / RESULTS).read_bytes() == (reference / RESULTS).read_bytes()


KILL_SCRIPT = """
import sys
from rmipp.sim.experiments.runner import run_experiment
from rmipp.sim.mission.scenario import load_scenario, with_overrides
if __name__ == "__main__":
    sc = with_overrides(load_scenario(sys.argv[1]), {"motion.backend": "kinematic"})
    run_experiment(sc, runs=int(sys.argv[3]), out=sys.argv[2], workers=1, progress=False)
"""


def test_killed_experiment_resumes_to_the_same_file(reference, scenario, tmp_path, cache_dir):
    out = tmp_path / "killed"
    script = tmp_path / "experiment.py"
    script.write_text(KILL_SCRIPT)
    proc = subprocess.Popen(
        [sys.executable, str(script), str(QUICKSTART), str(out), str(RUNS)],
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    results = out / RESULTS
    deadline = time.monotonic() + 120
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            if results.exists() and results.read_bytes().count(b"\n") >= 1:
                break
            time.sleep(0.02)
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
    written = read_results(results)
    assert 1 <= len(written) < 2 * RUNS, "the experiment was not interrupted part way"
    result = run_experiment(scenario, runs=RUNS, out=out, workers=1, resume=True, progress=False)
    assert result.skipped == len(written)
    assert results.read_bytes() == (reference / RESULTS).read_bytes()


# ------------------------------------------------------------------------------ failures
def flaky_task(scenario, seed, rule):
    """A stand-in mission: fails on seed 1 (module level, so that a pool can pickle it)."""
    if seed == 1:
        raise RuntimeError(f"injected failure at seed {seed}")
    return {"seed": seed, "rule": rule, "value": seed * 10 + len(rule)}, {"all": 0.0}


def test_failing_run_is_recorded_and_the_experiment_goes_on(scenario, tmp_path):
    result = run_experiment(
        scenario, runs=3, out=tmp_path, workers=1, task=flaky_task, progress=False
    )
    assert result.complete
    assert result.ok == 4
    assert result.failed == 2
    assert sorted(result.failed_keys) == ["1/linear", "1/wmsr"]
    failed = [d for d in read_results(tmp_path / RESULTS) if d["status"] == "error"]
    assert [d["seed"] for d in failed] == [1, 1]
    assert failed[0]["error"] == "RuntimeError: injected failure at seed 1"
    assert "flaky_task" in failed[0]["traceback"]
    assert "record" not in failed[0]
    ok = [d for d in read_results(tmp_path / RESULTS) if d["status"] == "ok"]
    assert {d["record"]["value"] for d in ok} == {4, 6, 24, 26}


def test_failures_in_a_process_pool_are_recorded_too(scenario, tmp_path):
    result = run_experiment(
        scenario, runs=2, out=tmp_path, workers=2, task=flaky_task, progress=False
    )
    assert result.failed == 2
    assert result.ok == 2


def pid_task(scenario, seed, rule):
    """A stand-in mission that reports the process it ran in (slow enough to use both)."""
    time.sleep(0.2)
    return {"pid": os.getpid()}, {"all": 0.0}


def test_a_pool_runs_every_rule_of_a_seed_in_one_worker(scenario, tmp_path):
    # The rules of one seed share what is memoised per field (the oracle fit), so they must
    # meet in one process; across seeds the work still spreads over both workers.
    result = run_experiment(scenario, runs=6, out=tmp_path, workers=2, task=pid_task,
                            progress=False)
    pids: dict[int, set[int]] = {}
    for line in result.lines:
        pids.setdefault(line["seed"], set()).add(line["record"]["pid"])
    assert len(pids) == 6
    assert all(len(p) == 1 for p in pids.values()), pids
    used = set().union(*pids.values())
    assert os.getpid() not in used
    assert len(used) == 2  # both workers took seeds


def test_by_seed_groups_keep_first_appearance_and_rule_order():
    jobs = [({}, 3, "wmsr"), ({}, 1, "wmsr"), ({}, 3, "linear"), ({}, 1, "linear")]
    groups = by_seed(jobs)
    assert [[(j[1], j[2]) for j in g] for g in groups] == [
        [(3, "wmsr"), (3, "linear")], [(1, "wmsr"), (1, "linear")]
    ]
    assert sorted(j for g in groups for j in g) == sorted(jobs)


def test_retry_failed_runs_them_again(scenario, tmp_path):
    run_experiment(scenario, runs=2, out=tmp_path, workers=1, task=flaky_task, progress=False)
    again = run_experiment(
        scenario,
        runs=2,
        out=tmp_path,
        workers=1,
        resume=True,
        retry_failed=True,
        task=flaky_task,
        progress=False,
    )
    assert again.ran == 2
    lines = read_results(tmp_path / RESULTS)
    assert len(lines) == 4  # compaction keeps the latest line of each run


def test_execute_turns_exceptions_into_lines():
    line, timing = execute(flaky_task, {"name": "x"}, 1, "wmsr")
    assert line["status"] == "error"
    assert line["key"] == "1/wmsr"
    assert timing["key"] == "1/wmsr"
    line, _ = execute(flaky_task, {"name": "x"}, 2, "wmsr")
    assert line["status"] == "ok"
    assert line["record"]["value"] == 24


def test_real_mission_failure_is_recorded(scenario, tmp_path):
    """A mission that raises at run time (a negative seed is rejected by run_mission)."""
    line, _ = execute(run_task, scenario_to_dict(scenario), -1, "wmsr")
    assert line["status"] == "error"
    assert "seed must be a non-negative integer" in line["error"]


# ------------------------------------------------------------------------------ guards
def test_refuses_to_mix_scenarios_on_resume(scenario, tmp_path):
    run_experiment(scenario, runs=1, out=tmp_path, workers=1, task=flaky_task, progress=False)
    other = with_overrides(scenario, {"motion.noise_scale": 0.5})
    with pytest.raises(ValueError, match=r"different scenario.*motion\.noise_scale"):
        run_experiment(
            other, runs=1, out=tmp_path, workers=1, resume=True, task=flaky_task, progress=False
        )
    with pytest.raises(ValueError, match="already holds an experiment"):
        run_experiment(scenario, runs=1, out=tmp_path, workers=1, task=flaky_task)


def test_damaged_middle_line_is_an_error(tmp_path):
    path = tmp_path / RESULTS
    path.write_text(
        '{"key": "0/wmsr", "status": "ok"}\nnot json\n{"key": "1/wmsr", "status": "ok"}\n'
    )
    with pytest.raises(ValueError, match="line 2 is damaged"):
        read_results(path)


def test_torn_line_is_truncated_on_repair(tmp_path):
    path = tmp_path / RESULTS
    good = '{"key": "0/wmsr", "status": "ok"}\n'
    path.write_text(good + '{"key": "1/wm')
    assert len(read_results(path, repair=True)) == 1
    assert path.read_text() == good


def test_compressed_results_read_like_the_plain_file(tmp_path):
    plain = tmp_path / RESULTS
    plain.write_text('{"key": "0/wmsr", "status": "ok"}\n{"key": "0/linear", "status": "ok"}\n')
    packed = tmp_path / (RESULTS + ".gz")
    packed.write_bytes(gzip.compress(plain.read_bytes()))
    assert read_results(packed) == read_results(plain)
    assert len(read_results(packed)) == 2
    with pytest.raises(ValueError, match="cannot be repaired"):
        read_results(packed, repair=True)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"runs": 0}, "--runs must be at least 1"),
        ({"runs": 1, "workers": 0}, "--workers must be at least 1"),
        ({"runs": 1, "seed_start": -2}, "--seed-start"),
        ({"runs": 1, "rules": ("wmsr", "majority")}, "rules must be among"),
    ],
)
def test_bad_settings(scenario, tmp_path, kwargs, match):
    with pytest.raises(ValueError, match=match):
        run_experiment(scenario, out=tmp_path, task=flaky_task, **kwargs)


# ------------------------------------------------------------------------------ progress
# ------------------------------------------------------------------------------ CLI
@pytest.fixture
def cli():
    assert {"montecarlo", "reproduce", "sweep"} <= set(rmipp_cli.COMMANDS)
    return rmipp_cli.main


def test_montecarlo_command(cli, tmp_path, capsys, reference):
    out = tmp_path / "mc"
    code = cli(
        [
            "montecarlo",
            str(QUICKSTART),
            "--runs",
            str(RUNS),
            "--workers",
            "1",
            "--backend",
            "kinematic",
            "--out",
            str(out),
            "--no-progress",
        ]
    )
    assert code == 0
    assert (out / RESULTS).read_bytes() == (reference / RESULTS).read_bytes()
    text = capsys.readouterr().out
    assert "# Monte Carlo: quickstart" in text
    assert "wmsr" in text
    assert "linear" in text
    assert (out / "summary.md").read_text().startswith("# Monte Carlo: quickstart")
    code = cli(["montecarlo", str(QUICKSTART), "--runs", "1", "--out", str(out)])
    assert code == 2
    assert "already holds an experiment" in capsys.readouterr().err


def test_montecarlo_command_bad_rules(cli, tmp_path, capsys):
    code = cli(["montecarlo", str(QUICKSTART), "--runs", "1", "--rules", "wmsr,nope"])
    assert code == 2
    assert "--rules" in capsys.readouterr().err


def test_the_rules_of_a_seed_parse_the_scenario_once(scenario, cache_dir, monkeypatch):
    """run_task keeps the last parsed scenario; the records are those of run_mission on it
    (maps on in the scenario, as they are: no observer listens, so none is computed)."""
    from rmipp.sim.experiments import runner, tasks
    from rmipp.sim.mission.loop import run_mission

    parses = []
    parse = tasks.parse_scenario

    def counting(data, source="<string>"):
        parses.append(source)
        return parse(data, source=source)

    monkeypatch.setattr(tasks, "parse_scenario", counting)
    monkeypatch.setattr(tasks, "_PARSED", {})
    maps_on = with_overrides(scenario, {"recording.maps_every_area": True})
    data = scenario_to_dict(maps_on)
    lines = runner.execute_seed(run_task, [(data, 5, "wmsr"), (data, 5, "linear")])
    assert len(parses) == 1
    for (line, _), rule in zip(lines, ("wmsr", "linear"), strict=True):
        direct = run_mission(maps_on, seed=5, rule=rule).numbers()
        assert line["record"] == json.loads(json.dumps(runner.jsonable(direct)))
    other = scenario_to_dict(with_overrides(scenario, {"field.noise": 0.1}))
    runner.execute_seed(run_task, [(other, 5, "wmsr")])
    assert len(parses) == 2  # another scenario is parsed anew
