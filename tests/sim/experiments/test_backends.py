"""Physics against kinematic (rmipp.sim.experiments.backends).

Oracle: scipy's paired t-test (ttest_rel) for the intervals, hand-made records for the pairing.
"""

from __future__ import annotations

import gzip
import json
import subprocess
import sys
from pathlib import Path

import matplotlib.image
import numpy as np
import pytest
from scipy import stats

from rmipp.sim.experiments.backends import compare_backends, conclusions, verdict
from rmipp.sim.experiments.tables import Estimate, read_csv


def _line(config, seed, rule, err, status="ok"):
    robot = {"attacked": False, "err_signal": err, "err_length": 2 * err, "err_field": err / 2,
             "rmse": err, "tracking_error": 0.1, "localization_error": 0.2}
    bad = {**robot, "attacked": True, "err_signal": 99.0}
    record = {"robots": [robot, bad], "meetings": [{"subarea": 1, "rounds": 1.0}]}
    return {"scenario": config, "seed": seed, "rule": rule, "status": status, "record": record}


def test_paired_difference_matches_a_paired_t_test_on_common_seeds():
    rng = np.random.default_rng(0)
    kin_err = rng.uniform(0.1, 0.5, 12)
    phy_err = kin_err + rng.normal(0.02, 0.01, 12)
    kin = [_line("c", s, "wmsr", float(e)) for s, e in enumerate(kin_err)]
    phy = [_line("c", s, "wmsr", float(e)) for s, e in enumerate(phy_err)]
    phy.append(_line("c", 50, "wmsr", 9.0))  # no kinematic partner: left out
    phy[3] = _line("c", 3, "wmsr", 9.0, status="error")  # failed: left out
    rows = {r.metric: r for r in compare_backends(kin, phy)}
    keep = [s for s in range(12) if s != 3]
    ci = stats.ttest_rel(phy_err[keep], kin_err[keep]).confidence_interval(0.95)
    d = rows["err_signal"].difference
    assert d.n == 11
    assert d.mean == pytest.approx(float(np.mean(phy_err[keep] - kin_err[keep])))
    assert (d.low, d.high) == (pytest.approx(ci.low), pytest.approx(ci.high))
    assert rows["err_signal"].kinematic.n == 11  # the attacked robot's 99 never enters
    assert rows["err_signal"].kinematic.mean == pytest.approx(float(np.mean(kin_err[keep])))
    assert rows["err_length"].difference.mean == pytest.approx(2 * d.mean)


def test_conclusions_compare_nr_minus_r_on_both_backends():
    rng = np.random.default_rng(1)
    lines = {"kin": [], "phy": []}
    for s in range(10):
        r = float(rng.uniform(0.1, 0.2))
        lines["kin"] += [_line("c", s, "wmsr", r), _line("c", s, "linear", r + 0.3)]
        # physics: NR no better or worse than R on err_signal (noise around zero)
        lines["phy"] += [_line("c", s, "wmsr", r),
                         _line("c", s, "linear", r + float(rng.normal(0, 0.05)))]
    rows = {r.metric: r for r in conclusions(lines["kin"], lines["phy"])}
    row = rows["err_signal"]
    assert verdict(row.kinematic) == "> 0"
    assert verdict(row.physics) == "includes 0"
    assert not row.same_verdict


def test_change_of_the_effect_is_a_paired_t_interval_of_the_two_effects():
    """(NR - R)_physics - (NR - R)_kinematic seed by seed; oracle: scipy's one-sample t-test."""
    rng = np.random.default_rng(2)
    kin, phy, change = [], [], []
    for s in range(15):
        r_k, r_p = rng.uniform(0.1, 0.2, 2)
        e_k, e_p = 0.3 + rng.normal(0, 0.05), 0.25 + rng.normal(0, 0.05)
        kin += [_line("c", s, "wmsr", float(r_k)), _line("c", s, "linear", float(r_k + e_k))]
        phy += [_line("c", s, "wmsr", float(r_p)), _line("c", s, "linear", float(r_p + e_p))]
        change.append(e_p - e_k)
    kin.append(_line("c", 99, "wmsr", 0.1))  # one rule only: not a seed of the comparison
    row = {r.metric: r for r in conclusions(kin, phy)}["err_signal"]
    test = stats.ttest_1samp(change, 0.0)
    ci = test.confidence_interval(0.95)
    assert row.change.n == 15
    assert row.change.mean == pytest.approx(float(np.mean(change)), abs=1e-12)
    assert (row.change.low, row.change.high) == (pytest.approx(ci.low), pytest.approx(ci.high))
    # err(l_k) is 2 err(s_k) in these records, so its change is twice as large
    lengths = {r.metric: r for r in conclusions(kin, phy)}["err_length"]
    assert lengths.change.mean == pytest.approx(2 * row.change.mean)


def test_verdict_of_degenerate_intervals():
    nan = float("nan")
    assert verdict(Estimate(1.0, nan, nan, 1, nan)) == "no interval"
    assert verdict(Estimate(-1.0, -2.0, -0.5, 5, 1.0)) == "< 0"
    assert verdict(Estimate(0.1, -0.1, 0.3, 5, 1.0)) == "includes 0"


def test_script_reads_plain_and_compressed_directories(tmp_path):
    """scripts/backend_comparison.py on a plain KIN and a gzipped PHYS directory (as committed)."""
    def write(directory, lines, packed):
        sub = directory / "c"
        sub.mkdir(parents=True)
        body = "".join(json.dumps({"key": f"{d['seed']}/{d['rule']}", **d}) + "\n" for d in lines)
        if packed:
            (sub / "results.jsonl.gz").write_bytes(gzip.compress(body.encode()))
        else:
            (sub / "results.jsonl").write_text(body)

    kin = [_line("c", s, rule, 0.1 + 0.01 * s + (0.3 if rule == "linear" else 0.0))
           for s in range(6) for rule in ("wmsr", "linear")]
    phy = [{**d, "record": {**d["record"], "robots": [
        {**d["record"]["robots"][0], "err_signal": d["record"]["robots"][0]["err_signal"] + 0.02},
        d["record"]["robots"][1]]}} for d in kin]
    write(tmp_path / "kin", kin, packed=False)
    write(tmp_path / "phy", phy, packed=True)
    script = Path(__file__).resolve().parents[3] / "scripts" / "backend_comparison.py"
    subprocess.run([sys.executable, str(script), str(tmp_path / "kin"), str(tmp_path / "phy"),
                    "--out", str(tmp_path / "out")], check=True, capture_output=True)
    rows = [r for r in read_csv(tmp_path / "out" / "backends.csv")
            if r["metric"] == "err_signal"]
    assert {r["rule"] for r in rows} == {"wmsr", "linear"}
    for r in rows:
        assert r["pairs"] == 6
        assert r["difference_mean"] == pytest.approx(0.02)
    assert "same verdict" in (tmp_path / "out" / "backends.md").read_text()
    figure = tmp_path / "out" / "backends.png"
    assert figure.read_bytes().startswith(b"\x89PNG\r\n\x1a\n")
    assert min(matplotlib.image.imread(figure).shape[:2]) > 100
