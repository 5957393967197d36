"""The full-field oracle fit and the per-robot metrics beside the paper's.

Oracles: a brute-force grid of the log marginal likelihood (the fit must be at least as likely
as every grid point), scipy's normal density for the NLPD, and hand-written formulas for the
relative and oracle errors.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from rmipp.planning.gp import Hyperparameters, condition, log_marginal_likelihood, se_kernel
from rmipp.sim.mission.metrics import ERRORS, robot_errors, score_robot
from rmipp.sim.mission.oracle import OracleFit, fit_full_field
from rmipp.sim.mission.setup import RobotState


def _gp_draw(signal: float, length: float, side: int, seed: int):
    g = np.arange(side, dtype=float) + 0.5
    cells = np.array([(x, y) for y in g for x in g])
    k = se_kernel(cells, cells, signal, length) + 1e-8 * np.eye(len(cells))
    rng = np.random.default_rng(seed)
    return cells, np.linalg.cholesky(k) @ rng.standard_normal(len(cells))


def test_oracle_fit_beats_a_brute_force_likelihood_grid() -> None:
    cells, truth = _gp_draw(1.3, 3.0, 14, seed=1)
    noise = 0.05
    rng = np.random.default_rng(7)
    fit = fit_full_field(cells, truth, noise, Hyperparameters(1.3, 3.0, noise), rng)
    # The same noisy readings the fit saw (same generator state: the noise is drawn first).
    y = truth + np.random.default_rng(7).normal(0.0, noise, size=truth.shape)
    best = log_marginal_likelihood(cells, y, Hyperparameters(fit.signal, fit.length, noise))
    grid = [
        log_marginal_likelihood(cells, y, Hyperparameters(s, ell, noise))
        for s in np.geomspace(0.3, 5.0, 12)
        for ell in np.geomspace(0.5, 10.0, 12)
    ]
    assert best >= max(grid) - 1e-6
    assert fit.converged
    # One draw on 196 cells pins the length scale within tens of per cent, not exactly.
    assert 0.6 * 3.0 < fit.length < 1.6 * 3.0


def test_oracle_fit_is_deterministic_and_checks_shapes() -> None:
    cells, truth = _gp_draw(1.0, 2.0, 8, seed=2)
    hyper = Hyperparameters(1.0, 2.0, 0.05)
    a = fit_full_field(cells, truth, 0.05, hyper, np.random.default_rng(3))
    b = fit_full_field(cells, truth, 0.05, hyper, np.random.default_rng(3))
    assert a == b
    with pytest.raises(ValueError, match="cells must be"):
        fit_full_field(cells[:-1], truth, 0.05, hyper, np.random.default_rng(3))


def test_score_robot_metrics_match_independent_formulas() -> None:
    cells, truth = _gp_draw(1.0, 2.5, 8, seed=4)
    rng = np.random.default_rng(5)
    take = rng.choice(len(cells), 20, replace=False)
    hyper = Hyperparameters(0.8, 3.1, 0.05)
    x, y = cells[take], truth[take] + rng.normal(0, 0.05, 20)
    robot = RobotState("robot0", False, hyper, [x], [y])
    posterior = condition(x, y, hyper)
    oracle = OracleFit(signal=1.1, length=2.2, converged=True)
    out = score_robot(robot, posterior, cells, truth, 1.0, 2.5, oracle)

    mean = posterior.mean(cells)
    var = posterior.variance(cells)
    err = mean - truth
    assert out.err_field == pytest.approx(np.mean(np.abs(err)), rel=1e-12)
    assert out.rmse == pytest.approx(math.sqrt(np.mean(err**2)), rel=1e-12)
    assert out.smse == pytest.approx(np.mean(err**2) / np.var(truth), rel=1e-12)
    nlpd = -np.mean(stats.norm.logpdf(truth, loc=mean, scale=np.sqrt(var)))
    assert out.nlpd == pytest.approx(nlpd, rel=1e-9)
    assert out.err_signal_oracle == pytest.approx(abs(0.8 - 1.1))
    assert out.err_length_oracle == pytest.approx(abs(3.1 - 2.2))
    assert out.rel_err_signal == pytest.approx(0.2 / 1.0)
    assert out.rel_err_length == pytest.approx(0.6 / 2.5)
    errors = robot_errors(out)
    assert set(errors) == set(ERRORS)
    assert all(math.isfinite(v) for v in errors.values())


def test_score_robot_without_oracle_leaves_oracle_errors_nan() -> None:
    cells, truth = _gp_draw(1.0, 2.5, 5, seed=6)
    hyper = Hyperparameters(1.0, 2.5, 0.05)
    robot = RobotState("r", False, hyper, [cells[:5]], [truth[:5]])
    out = score_robot(robot, condition(cells[:5], truth[:5], hyper), cells, truth, 1.0, 2.5)
    assert math.isnan(out.err_signal_oracle)
    assert math.isnan(out.err_length_oracle)
    assert out.rel_err_signal == 0.0


def _quickstart():
    from pathlib import Path

    from rmipp.sim.mission.scenario import load_scenario

    return load_scenario(Path(__file__).resolve().parents[3] / "scenarios" / "quickstart.toml")


def test_the_oracle_fit_is_kept_on_disk_bit_for_bit(monkeypatch, tmp_path) -> None:
    """A second process (simulated by clearing the in-process memo) loads the stored fit and
    gets exactly the fit it would compute; a corrupt or foreign file is refitted."""
    from rmipp.sim.mission import cache, oracle

    monkeypatch.setenv("RMIPP_CACHE", str(tmp_path))
    cells, truth = _gp_draw(1.0, 2.0, 8, seed=6)
    sc = _quickstart()
    cache.clear()
    first = oracle.oracle_fit(sc, 11, cells, truth, 1.0, 2.0)
    files = list(tmp_path.glob("oracle-*.json"))
    assert len(files) == 1
    cache.clear()
    calls = []
    real = oracle.fit_full_field
    monkeypatch.setattr(oracle, "fit_full_field", lambda *a, **k: calls.append(1) or real(*a, **k))
    assert oracle.oracle_fit(sc, 11, cells, truth, 1.0, 2.0) == first
    assert calls == []  # loaded, not refitted
    files[0].write_text("{not json")
    cache.clear()
    assert oracle.oracle_fit(sc, 11, cells, truth, 1.0, 2.0) == first
    assert calls == [1]
    cache.clear()
    other = oracle.oracle_fit(sc, 12, cells, truth, 1.0, 2.0)  # another seed: another file
    assert len(list(tmp_path.glob("oracle-*.json"))) == 2
    assert other == real(cells, truth, float(sc.field.noise),
                         Hyperparameters(1.0, 2.0, float(sc.field.noise)),
                         np.random.default_rng(np.random.SeedSequence(
                             12, spawn_key=(oracle.ORACLE_SPAWN_KEY,))))
    cache.clear()


def test_the_oracle_key_covers_what_the_fit_reads() -> None:
    from rmipp.sim.mission.oracle import oracle_key

    cells, truth = _gp_draw(1.0, 2.0, 6, seed=7)
    base = oracle_key(cells, truth, 0.05, 1.0, 2.0, 3)
    bumped = truth.copy()
    bumped[5] = np.nextafter(bumped[5], np.inf)
    assert oracle_key(cells, bumped, 0.05, 1.0, 2.0, 3) != base
    assert oracle_key(cells[::-1], truth[::-1], 0.05, 1.0, 2.0, 3) != base
    assert oracle_key(cells, truth, 0.06, 1.0, 2.0, 3) != base
    assert oracle_key(cells, truth, 0.05, 1.1, 2.0, 3) != base
    assert oracle_key(cells, truth, 0.05, 1.0, 2.1, 3) != base
    assert oracle_key(cells, truth, 0.05, 1.0, 2.0, 4) != base
    assert oracle_key(cells, truth, 0.05, 1.0, 2.0, 3) == base


def test_no_oracle_file_without_the_survey_cache(monkeypatch, tmp_path) -> None:
    from rmipp.sim.mission import cache, oracle
    from rmipp.sim.mission.scenario import with_overrides

    monkeypatch.setenv("RMIPP_CACHE", str(tmp_path))
    cells, truth = _gp_draw(1.0, 2.0, 6, seed=8)
    cache.clear()
    oracle.oracle_fit(with_overrides(_quickstart(), {"survey.cache": False}), 1, cells, truth,
                      1.0, 2.0)
    cache.clear()
    assert list(tmp_path.iterdir()) == []
