"""sim.experiments.readings: every reading next to the paper's value of the error it reads,
against hand computation on synthetic records."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rmipp.sim.experiments.readings import (
    READINGS,
    markdown_readings,
    readings_csv,
    table_readings,
)
from rmipp.sim.experiments.tables import load_paper_values, parse_markdown_tables


def _robot(attacked, bias, ref_err):
    return {"attacked": attacked, "err_field": 0.3 + ref_err, "rmse": 0.4 + ref_err,
            "err_mean_reference": ref_err, "err_signal": abs(bias), "bias_signal": bias,
            "err_length": abs(2 * bias), "bias_length": 2 * bias,
            "err_signal_oracle": 0.1, "err_length_oracle": 0.2}


def _lines():
    out = []
    rng = np.random.default_rng(0)
    for seed in range(6):
        for rule, bias, ref in (("wmsr", 0.01, 0.03), ("linear", -0.2, 0.12)):
            jitter = float(rng.normal(0, 0.01))
            robots = [_robot(True, 5.0, 5.0), _robot(False, bias + jitter, ref + jitter),
                      _robot(False, bias - jitter, ref - jitter)]
            out.append({"scenario": "paper_n4_f1", "seed": seed, "rule": rule, "status": "ok",
                        "record": {"robots": robots, "meetings": [],
                                   "baselines": {"centralised_rmse": 0.2 + 0.01 * seed}}})
    return out


def test_every_reading_gets_the_paper_value_of_the_error_it_reads():
    paper = load_paper_values()
    rows = table_readings(_lines(), paper)
    assert [r.metric for r in rows] == list(READINGS)
    ref = paper["configurations"]["paper_n4_f1"]["table1"]
    by = {r.metric: r for r in rows}
    for metric, (_, reads) in READINGS.items():
        assert by[metric].paper_resilient == ref[reads]["R"]
        assert by[metric].paper_non_resilient == ref[reads]["NR"]
    # hand computation: the jitters cancel over the two normal robots
    assert by["err_mean_reference"].resilient.mean == pytest.approx(0.03)
    assert by["err_mean_reference"].non_resilient.mean == pytest.approx(0.12)
    assert by["err_mean_reference"].difference.mean == pytest.approx(0.09)
    assert by["bias_signal"].non_resilient.mean == pytest.approx(-0.2)
    assert by["baselines.centralised_rmse"].resilient.mean == pytest.approx(0.225)


def test_ratios_compare_sizes_and_signed_readings_by_their_absolute_mean():
    paper = load_paper_values()
    rows = table_readings(_lines(), paper)
    csv = {d["reading"]: d for d in readings_csv(rows)}
    ref = paper["configurations"]["paper_n4_f1"]["table1"]
    assert csv["err_mean_reference"]["NR_over_R"] == pytest.approx(4.0)
    assert csv["err_mean_reference"]["NR_over_R_paper"] == pytest.approx(
        ref["err_field"]["NR"] / ref["err_field"]["R"])
    assert csv["bias_signal"]["NR_ratio"] == pytest.approx(0.2 / ref["err_signal"]["NR"])
    assert csv["bias_signal"]["NR_over_R"] == pytest.approx(20.0)
    text = markdown_readings(rows)
    (table,) = parse_markdown_tables(text)
    assert len(table) == 1 + len(READINGS)
    assert table[0][-2:] == ["NR/R ours", "NR/R paper"]


def test_old_records_without_a_reading_give_empty_cells():
    lines = _lines()
    for line in lines:
        for robot in line["record"]["robots"]:
            robot.pop("err_mean_reference")
        line["record"].pop("baselines")
    rows = {r.metric: r for r in table_readings(lines, None)}
    assert math.isnan(rows["err_mean_reference"].resilient.mean)
    assert rows["baselines.centralised_rmse"].resilient.n == 0
    assert "-" in markdown_readings(list(rows.values()))
