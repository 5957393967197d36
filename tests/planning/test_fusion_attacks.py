"""The adversary suite (planning.fusion.attacks, .suite), admissibility and one robot's view
(.admissibility, .team): each attack does what it claims, on a small synthetic team with
announced plans, two areas and pilot readings."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.distance import cdist

from rmipp.planning.fusion import GainCache, Source, content_digest, flood
from rmipp.planning.fusion.admissibility import inadmissible, plan_distance
from rmipp.planning.fusion.attacks import (
    FRAME_SHRINK,
    exclusive_shape,
    honest_variance,
    smooth_bias,
    split_targets,
)
from rmipp.planning.fusion.suite import Setting, craft
from rmipp.planning.fusion.team import Received, screen_robot, view_of
from rmipp.planning.gp import Hyperparameters, condition, se_kernel

HYPER = Hyperparameters(1.0, 2.5, 0.1)
TAU, CONVICT, TOL = 5.0, 10.0, 1.0


def _team(seed: int = 0, n: int = 5, attackers=(1,), squad: bool = False):
    """n robots in a 16 x 16 world, two areas (x < 8, x >= 8); robot i's plan in area k is a
    row of cells at y = 1.5 + 3.5 i (every robot on robot 0's row when ``squad``), its readings
    the field there, tagged with positions off by up to 0.3 m."""
    rng = np.random.default_rng(seed)
    g = np.arange(16) + 0.5
    xx, yy = np.meshgrid(g, g)
    cells = np.column_stack([xx.ravel(), yy.ravel()])
    chol = np.linalg.cholesky(se_kernel(cells, cells, HYPER.signal, HYPER.length)
                              + 1e-8 * np.eye(len(cells)))
    truth = chol @ rng.standard_normal(len(cells))

    def field(x):
        return condition(cells, truth, Hyperparameters(1.0, 2.5, 1e-3)).predict(
            x, return_var=False)

    pilot_x = cells[rng.choice(len(cells), 12, replace=False)]
    pilot = Source("pilot", pilot_x, field(pilot_x) + 0.05 * rng.standard_normal(12))
    plans, versions = {}, {}
    for i in range(n):
        row = 1.5 + 3.5 * (0 if squad else i)
        for area in range(2):
            plan = np.column_stack([np.arange(8) + 0.5 + 8 * area, np.full(8, row)])
            plans[(i, area)] = plan
            x = plan + rng.uniform(-0.3, 0.3, plan.shape)
            y = field(x) + 0.05 * rng.standard_normal(len(x))
            versions[(i, area, content_digest(x, y))] = (x, y)
    truthful = Received(pilot, versions, plans, TOL)
    holdings = [set(versions) for _ in range(n)]
    honest = [i for i in range(n) if i not in attackers]
    setting = Setting(truthful, holdings, list(attackers), honest, GainCache(cells, HYPER), 1,
                      TAU, CONVICT, np.random.default_rng(seed + 1))
    return setting, cells, field


def _sent(setting, payload):
    """Every version sent (honest as they are, attackers' from the payload) and one robot's
    view per honest robot when everybody holds everything."""
    versions = {v: xy for v, xy in setting.truthful.versions.items()
                if v[0] not in setting.attackers}
    versions.update(payload.versions())
    data = Received(setting.truthful.pilot, versions, setting.truthful.plans, TOL)
    return data, {i: view_of(i, set(versions), data) for i in setting.honest}


# ------------------------------------------------------------------------------ admissibility
def test_plan_distance_matches_cdist_and_flags_off_plan_blocks():
    rng = np.random.default_rng(1)
    x, plan = rng.random((7, 2)) * 10, rng.random((5, 2)) * 10
    np.testing.assert_allclose(plan_distance(x, plan), cdist(x, plan).min(axis=1))
    assert np.all(np.isinf(plan_distance(x, np.zeros((0, 2)))))
    plans = {(0, 0): plan, (1, 0): plan}
    near = plan + 0.1
    assert inadmissible({(0, 0): near, (1, 0): near}, plans, 0.5) == set()
    assert inadmissible({(0, 0): near, (1, 0): near + 3.0}, plans, 0.5) == {1}
    assert inadmissible({(2, 0): near}, plans, 0.5) == {2}  # no plan announced
    assert inadmissible({(0, 1): near}, plans, 0.5) == {0}  # another area's time window
    with pytest.raises(ValueError, match="tolerance"):
        inadmissible({}, plans, 0.0)


def test_view_convicts_equivocation_and_off_plan_readings():
    setting, _, _ = _team()
    data = setting.truthful
    versions = dict(data.versions)
    (v, (x, y)) = next((v, xy) for v, xy in versions.items() if v[0] == 2)
    versions[(2, v[1], content_digest(x, y + 1))] = (x, y + 1)  # a second signed version
    (w, (x3, y3)) = next((w, xy) for w, xy in versions.items() if w[0] == 3)
    del versions[w]
    versions[(3, w[1], content_digest(x3 + 4, y3))] = (x3 + 4, y3)  # 4 m off its plan
    view = view_of(0, set(versions), Received(data.pilot, versions, data.plans, TOL))
    assert view.proven == {2, 3}
    assert set(view.peers) == {1, 4}
    result = screen_robot(setting.cache, view, 2, TAU, CONVICT)
    assert result.budget == 0
    assert set(result.convicted) == {2, 3}


def test_honest_readings_are_admissible_and_pooled():
    setting, _, _ = _team()
    for i in setting.honest:
        view = view_of(i, setting.holdings[i], setting.truthful)
        assert view.proven == set()
        result = screen_robot(setting.cache, view, 1, TAU, CONVICT)
        assert set(result.accepted) == set(range(5)) - {i}
        assert result.convicted == ()
        assert result.budget == 1


# ------------------------------------------------------------------------------ shapes
def test_smooth_bias_has_the_prior_covariance():
    """Monte Carlo: the draws' sample covariance is the unit-signal SE kernel (4000 draws,
    tolerance 0.08 about 5 standard errors)."""
    x = np.array([[0.0, 0.0], [1.0, 0.0], [3.0, 1.0], [6.0, 2.0]])
    rng = np.random.default_rng(2)
    draws = np.array([smooth_bias(x, HYPER, rng) for _ in range(4000)])
    np.testing.assert_allclose(np.cov(draws.T), se_kernel(x, x, 1.0, HYPER.length), atol=0.08)


def test_exclusive_shape_is_zero_where_honest_data_are_and_reflects_where_alone():
    honest = [Source("h", np.array([[0.5, 0.5], [1.5, 0.5]]), np.array([1.0, 1.2]))]
    x = np.array([[0.5, 0.5], [15.5, 15.5]])
    y = np.array([1.0, 0.7])
    v = exclusive_shape(honest, x, y, HYPER)
    assert v[0] == 0.0  # var_H there is about the noise: honest
    post = condition(honest[0].x, honest[0].y, HYPER)
    mu, var = post.predict(x[1:])
    w = np.clip(2 * var / HYPER.signal**2 - 1, 0, 1)
    assert v[1] == pytest.approx(float(w[0] * (mu[0] - y[1])))
    assert w[0] > 0.99


def test_split_targets_takes_the_larger_half():
    assert split_targets({3: 0.5, 1: -2.0, 4: 1.0}) == [1, 4]
    assert split_targets({2: 1.0, 5: 1.0}) == [2]


# ------------------------------------------------------------------------------ the suite
@pytest.mark.parametrize("attack", ["subthreshold", "smooth", "exclusive"])
def test_scaled_attacks_are_pooled_by_every_honest_robot(attack):
    setting, _, _ = _team(seed=3, attackers=(1, 3))
    setting = Setting(*[getattr(setting, f) for f in ("truthful", "holdings", "attackers",
                                                      "honest", "cache")], 2, TAU, CONVICT,
                      setting.rng)
    payload = craft(attack, setting)
    assert payload.info["scale"] != 0
    _, views = _sent(setting, payload)
    for view in views.values():
        result = screen_robot(setting.cache, view, 2, TAU, CONVICT)
        assert {1, 3} <= set(result.accepted)
    offsets = {b: vs[0][1] - setting.truthful.versions[next(
        v for v in setting.truthful.versions if v[:2] == b)][1] for b, vs in
        payload.blocks.items()}
    assert max(np.abs(o).max() for o in offsets.values()) > 1e-3
    if attack == "smooth":  # one bias, one scale, one taper shared by both attackers
        honest = [setting.truthful.pilot] + [Source(v, *xy) for v, xy in
                                             setting.truthful.versions.items()
                                             if v[0] not in (1, 3)]
        keys = sorted(offsets)
        xs = np.concatenate([payload.blocks[b][0][0] for b in keys])
        taper = honest_variance(honest, xs, setting.cache.hyper)
        bias = np.concatenate([offsets[b] for b in keys]) / (payload.info["scale"] * taper)
        # the quotient is one smooth field: it is a GP draw's values, not noise
        k = se_kernel(xs, xs, 1.0, setting.cache.hyper.length) + 1e-6 * np.eye(len(xs))
        assert float(bias @ np.linalg.solve(k, bias)) < 5 * len(xs)
    if attack == "exclusive":  # nothing where the honest team has already halved the prior
        for b, (x, _) in ((b, vs[0]) for b, vs in payload.blocks.items()):
            honest = [setting.truthful.pilot] + [Source(v, *xy) for v, xy in
                                                 setting.truthful.versions.items()
                                                 if v[0] not in (1, 3)]
            low = honest_variance(honest, x, setting.cache.hyper) < 0.5
            assert np.all(offsets[b][low] == 0)


def test_sleeper_lies_only_in_the_last_area():
    setting, _, _ = _team(seed=4)
    payload = craft("sleeper", setting)
    assert payload.info["scale"] != 0
    for (a, area), vs in payload.blocks.items():
        clean = next(xy for v, xy in setting.truthful.versions.items() if v[:2] == (a, area))
        moved = np.abs(vs[0][1] - clean[1]).max()
        assert (moved > 0) == (area == 1)


def test_frame_fabricates_at_its_targets_positions_within_its_plan():
    """Squads (every robot on one row): the framer's plan covers its target's positions, so it
    sends mu_{H-h} - 0.8 (y_h - mu_{H-h}) at all of them; spread robots: nothing is near its
    plan and it sends its true readings."""
    for squad in (True, False):
        setting, _, _ = _team(seed=5, squad=squad)
        payload = craft("frame", setting)
        target = int(payload.info["targets"]["1"])
        assert target == setting.honest[0]
        for (a, area), [(x, y)] in payload.blocks.items():
            mine = next(xy for v, xy in setting.truthful.versions.items() if v[:2] == (a, area))
            theirs = next(xy for v, xy in setting.truthful.versions.items()
                          if v[:2] == (target, area))
            if not squad:
                assert x is mine[0]
                assert y is mine[1]
                continue
            np.testing.assert_array_equal(x, theirs[0])
            rest = [setting.truthful.pilot] + [
                Source(v, *xy) for v, xy in setting.truthful.versions.items()
                if v[0] not in (1, target)]
            post = condition(np.concatenate([s.x for s in rest]),
                             np.concatenate([s.y for s in rest]), setting.cache.hyper)
            mu = post.predict(x, return_var=False)
            np.testing.assert_allclose(y, mu - FRAME_SHRINK * (theirs[1] - mu))
        assert (payload.info["fabricated"] > 0) == squad


def test_frame_without_plans_gets_its_target_rejected():
    """The scheme of main (no plan check): the framer's fabrications at its target's positions
    are pooled first and the target is left out (the harm the issue measured); with plans
    checked the fabrications convict the framer instead."""
    setting, _, _ = _team(seed=6)
    blind = Setting(Received(setting.truthful.pilot, setting.truthful.versions, None, TOL),
                    *[getattr(setting, f) for f in ("holdings", "attackers", "honest", "cache",
                                                    "F", "tau", "conviction", "rng")])
    payload = craft("frame", blind)
    target = int(payload.info["targets"]["1"])
    data, _ = _sent(blind, payload)
    left_out = 0
    for i in setting.honest:
        if i == target:
            continue
        result = screen_robot(setting.cache, view_of(i, set(data.versions), data), 1, TAU,
                              CONVICT)
        left_out += target not in result.accepted
    assert left_out >= 1
    checked = Received(data.pilot, data.versions, setting.truthful.plans, TOL)
    for i in setting.honest:
        assert 1 in view_of(i, set(data.versions), checked).proven


def test_equivocation_splits_the_team_with_presence_digests_and_convicts_with_content():
    setting, _, _ = _team(seed=7)
    payload = craft("equivocate", setting)
    targets = payload.info["targets"]
    assert 0 < len(targets) < len(setting.honest)
    assert all(len(vs) == 2 for vs in payload.blocks.values())
    versions = {v: xy for v, xy in setting.truthful.versions.items() if v[0] != 1}
    versions.update(payload.versions())
    n = 5
    adj = np.ones((n, n), bool)
    for mode, seen in (("presence", False), ("content", True)):
        held = [set() for _ in range(n)]
        for area in range(2):
            for v in versions:
                if v[1] == area:
                    held[v[0]].add(v)
            sends = {1: {r: {v for v in vs if v[1] == area} for r, vs in
                         payload.sends[1].items()}}
            sizes = {v: 100 for v in versions if v[1] <= area}
            held, _ = flood(held, adj, sizes, relays=[i != 1 for i in range(n)], sends=sends,
                            digests=mode)
        data = Received(setting.truthful.pilot, versions, setting.truthful.plans, TOL)
        for i in setting.honest:
            view = view_of(i, held[i], data)
            assert (1 in view.proven) == seen
            if not seen:  # each honest robot holds the version meant for it
                mine = {v for v in held[i] if v[0] == 1}
                assert mine == {v for v in payload.sends[1][i]}
