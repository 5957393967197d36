"""Parsing of ``rmipp sweep --param`` and ``--plot`` (sim/commands/sweep.py)."""

from __future__ import annotations

import pytest

from rmipp.sim.commands.sweep import METRICS, parse_param, parse_plot, point_directory


def test_scalars_and_arrays() -> None:
    assert parse_param("motion.noise_scale=0,0.5,1") == ("motion.noise_scale", [0, 0.5, 1])
    assert parse_param("attack.injection=[0.5,1.0],[2, 4],8") == (
        "attack.injection",
        [[0.5, 1.0], [2, 4], 8],
    )
    assert parse_param("planning.meeting=planned,random")[1] == ["planned", "random"]
    assert point_directory({"attack.injection": [2.0, 4.0], "x": 1}) == (
        "attack.injection=2.0-4.0__x=1"
    )


def test_bad_values_are_refused() -> None:
    with pytest.raises(ValueError, match="repeated"):
        parse_param("a.b=[1,2],[1,2]")
    with pytest.raises(ValueError, match="not a scalar"):
        parse_param("a.b=[[1,2]]")
    with pytest.raises(ValueError, match="expected KEY"):
        parse_param("a.b")


def test_plot_metrics() -> None:
    assert list(parse_plot("err_signal,robust")) == ["err_signal", "robust"]
    assert set(parse_plot(None)) <= set(METRICS)
    with pytest.raises(ValueError, match="expected metrics"):
        parse_plot("err_sigma")
