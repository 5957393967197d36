"""Tests for resilience.consensus: naive per-robot oracles, hull and convergence laws, limits."""

from __future__ import annotations

import itertools

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmipp.resilience.consensus import (
    ByzantineAttacker,
    PaperAttacker,
    StubbornAttacker,
    linear_step,
    run_consensus,
    wmsr_step,
)
from rmipp.resilience.robustness import is_rs_robust

EPS = 1e-9  # slack for floating-point averages at the hull boundary


# ----------------------------------------------------------------------------- naive oracles


def wmsr_step_loop(values, adjacency, F, messages=None):
    """One W-MSR round written directly from the definition, one robot and component at a time."""
    n, d = values.shape
    out = np.empty((n, d))
    for i in range(n):
        for k in range(d):
            own = values[i, k]
            received = []
            for j in range(n):
                if j != i and adjacency[j][i]:
                    received.append(values[j, k] if messages is None else messages[j, i, k])
            above = sorted(v for v in received if v > own)
            below = sorted(v for v in received if v < own)
            equal = [v for v in received if v == own]
            kept = above[: max(len(above) - F, 0)] + below[F:] + equal
            out[i, k] = (own + sum(kept)) / (1 + len(kept))
    return out


def linear_step_loop(values, adjacency, messages=None):
    """Equal-weight linear consensus, one robot at a time."""
    n, _ = values.shape
    out = np.empty_like(values)
    for i in range(n):
        got = [
            values[j] if messages is None else messages[j, i]
            for j in range(n)
            if j != i and adjacency[j][i]
        ]
        out[i] = (values[i] + sum(got, np.zeros_like(values[i]))) / (1 + len(got))
    return out


def rs_robust_brute(adjacency, r, s):
    """(r, s)-robustness by enumerating every pair of disjoint nonempty subsets (LeBlanc Def. 5)."""
    a = np.asarray(adjacency, dtype=bool)
    n = a.shape[0]

    def reachable_count(subset):
        # |X_S^r|: members of S with at least r in-neighbours outside S
        return sum(
            1 for i in subset if sum(1 for j in range(n) if j != i and j not in subset and a[j, i])
            >= r
        )

    for labels in itertools.product((0, 1, 2), repeat=n):
        s1 = {i for i in range(n) if labels[i] == 1}
        s2 = {i for i in range(n) if labels[i] == 2}
        if not s1 or not s2:
            continue
        x1, x2 = reachable_count(s1), reachable_count(s2)
        if not (x1 == len(s1) or x2 == len(s2) or x1 + x2 >= s):
            return False
    return True


def complete(n):
    return ~np.eye(n, dtype=bool)


def random_robust_graph(n, F, seed, p=0.85):
    """A random digraph verified (F+1, F+1)-robust by is_rs_robust (rejection sampling)."""
    rng = np.random.default_rng(seed)
    for _ in range(1000):
        a = rng.random((n, n)) < p
        np.fill_diagonal(a, False)
        if not a.all() and is_rs_robust(a, F + 1, F + 1):
            return a
    raise AssertionError("no robust graph sampled")


def assert_in_normal_hull(result, initial):
    normal = result.normal
    lo = initial[normal].min(axis=0) - EPS
    hi = initial[normal].max(axis=0) + EPS
    states = result.history[:, normal]  # (rounds + 1, normals, d)
    assert (states >= lo).all()
    assert (states <= hi).all()


# ----------------------------------------------------------------------------- one step vs loop


@st.composite
def step_cases(draw):
    n = draw(st.integers(1, 8))
    d = draw(st.integers(1, 3))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    levels = draw(st.integers(1, 6))  # few distinct levels -> many ties
    values = rng.integers(0, levels, size=(n, d)).astype(float)
    adjacency = rng.random((n, n)) < draw(st.floats(0.0, 1.0))
    messages = rng.integers(-2, levels + 2, size=(n, n, d)).astype(float)
    F = draw(st.integers(0, 4))
    return values, adjacency, messages, F


@settings(max_examples=200, deadline=None)
@given(step_cases())
def test_wmsr_step_equals_loop(case):
    values, adjacency, messages, F = case
    np.testing.assert_allclose(
        wmsr_step(values, adjacency, F), wmsr_step_loop(values, adjacency, F), rtol=1e-12
    )
    np.testing.assert_allclose(
        wmsr_step(values, adjacency, F, messages=messages),
        wmsr_step_loop(values, adjacency, F, messages),
        rtol=1e-12,
        atol=1e-12,
    )


@settings(max_examples=100, deadline=None)
@given(step_cases())
def test_linear_step_equals_loop_and_wmsr_with_no_trimming(case):
    values, adjacency, messages, _ = case
    expected = linear_step_loop(values, adjacency, messages)
    got = linear_step(values, adjacency, messages=messages)
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12)
    # W-MSR with F = 0 trims nothing: it is linear consensus with equal weights
    np.testing.assert_allclose(
        wmsr_step(values, adjacency, 0, messages=messages), got, rtol=1e-12, atol=1e-12
    )


def test_wmsr_step_trims_per_component_and_keeps_ties():
    # robot 0 hears 1..4; component 0: two above, one equal, one below; component 1 all equal
    values = np.array([[1.0, 5.0], [3.0, 5.0], [9.0, 5.0], [1.0, 5.0], [0.0, 5.0]])
    adjacency = np.zeros((5, 5), dtype=bool)
    adjacency[1:, 0] = True
    new = wmsr_step(values, adjacency, 1)
    # component 0: drop 9 (largest above) and 0 (smallest below), keep 3 and the tie 1
    assert new[0, 0] == pytest.approx((1.0 + 3.0 + 1.0) / 3)
    assert new[0, 1] == pytest.approx(5.0)
    np.testing.assert_array_equal(new[1:], values[1:])  # nobody else hears anything


def test_linear_step_weights_move_missing_mass_to_self():
    values = np.array([[0.0], [1.0], [2.0]])
    weights = np.full((3, 3), 1 / 3)
    adjacency = np.zeros((3, 3), dtype=bool)
    adjacency[1, 0] = True  # robot 0 hears only robot 1
    new = linear_step(values, adjacency, weights=weights)
    assert new[0, 0] == pytest.approx(2 / 3 * 0.0 + 1 / 3 * 1.0)
    np.testing.assert_allclose(new[1:], values[1:])


# ----------------------------------------------------------------------------- W-MSR laws


def _graph(kind, n, F, seed):
    return complete(n) if kind == "complete" else random_robust_graph(n, F, seed)


@pytest.mark.parametrize("F", [1, 2])
@pytest.mark.parametrize("kind", ["complete", "random"])
@pytest.mark.parametrize("attack", ["stubborn", "paper"])
def test_wmsr_stays_in_hull_and_converges_on_robust_graphs(F, kind, attack):
    n = 2 * F + 3
    rng = np.random.default_rng(10 * F + len(kind))
    initial = rng.normal(size=(n, 2))
    adjacency = _graph(kind, n, F, seed=F)
    if attack == "stubborn":
        attackers = {i: StubbornAttacker(value=[50.0, -50.0]) for i in range(F)}
    else:
        attackers = {i: PaperAttacker(offset=[40.0, 40.0]) for i in range(F)}
    result = run_consensus(initial, adjacency, F=F, attackers=attackers, tol=1e-9, seed=0)
    assert result.robust_condition_met is True
    assert result.converged
    assert result.spread[-1].max() <= 1e-9
    assert_in_normal_hull(result, initial)
    np.testing.assert_allclose(result.consensus_value, result.final[result.normal].mean(axis=0))


def test_random_robust_graphs_agree_with_brute_force_oracle():
    for F in (1, 2):
        a = random_robust_graph(2 * F + 3, F, seed=F)
        assert rs_robust_brute(a, F + 1, F + 1)


def test_linear_is_dragged_by_one_stubborn_robot_but_wmsr_is_not():
    n = 7
    rng = np.random.default_rng(3)
    initial = rng.uniform(0.0, 1.0, size=(n, 2))
    adjacency = random_robust_graph(n, 1, seed=5)
    stubborn = np.array([100.0, -100.0])
    attackers = {0: StubbornAttacker(value=stubborn)}
    linear = run_consensus(
        initial, adjacency, F=1, rule="linear", attackers=attackers, tol=1e-13, max_rounds=5000
    )
    normals = linear.final[linear.normal]
    np.testing.assert_allclose(normals, np.broadcast_to(stubborn, normals.shape), atol=1e-6)
    # the distance of the normals to the stubborn value shrinks over the rounds
    dist = np.abs(linear.history[:, linear.normal] - stubborn).max(axis=(1, 2))
    assert dist[-1] < 1e-6 * dist[0]

    resilient = run_consensus(initial, adjacency, F=1, attackers=attackers, tol=1e-9)
    assert resilient.converged
    assert_in_normal_hull(resilient, initial)


@pytest.mark.parametrize("split", [None, frozenset({2, 4, 6})])
def test_byzantine_attackers_keep_normals_in_hull(split):
    n, F = 7, 2
    rng = np.random.default_rng(7)
    initial = rng.normal(size=(n, 2))
    attackers = {
        0: ByzantineAttacker(low=[-100.0, -100.0], high=[100.0, 100.0], split=split),
        1: ByzantineAttacker(low=-1e3, high=1e3, split=split),
    }
    for adjacency in (complete(n), random_robust_graph(n, F, seed=11)):
        result = run_consensus(initial, adjacency, F=F, attackers=attackers, tol=1e-9, seed=4)
        assert_in_normal_hull(result, initial)
        assert result.converged
    # the linear rule is pushed out of the hull by the same attackers
    linear = run_consensus(
        initial, complete(n), F=F, rule="linear", attackers=attackers, max_rounds=20, seed=4
    )
    states = linear.history[:, linear.normal]
    outside = (states < initial[linear.normal].min(axis=0) - EPS) | (
        states > initial[linear.normal].max(axis=0) + EPS
    )
    assert outside.any()


def test_huge_attacker_values_are_trimmed_without_overflow():
    n, F = 7, 2
    initial = np.random.default_rng(8).normal(size=(n, 2))
    attackers = {3: ByzantineAttacker(low=-1e300, high=1e300), 5: StubbornAttacker(value=1e308)}
    result = run_consensus(
        initial, random_robust_graph(n, F, seed=3), F=F, attackers=attackers, tol=1e-9, seed=0
    )
    assert np.isfinite(result.history).all()
    assert_in_normal_hull(result, initial)
    assert result.converged


def test_byzantine_split_sends_high_to_split_robots_only():
    attacker = ByzantineAttacker(low=-1.0, high=[2.0, 3.0], split=[1, 3])
    sent = np.asarray(attacker.send(0, np.zeros(2), np.array([1, 2, 3]), np.random.default_rng(0)))
    np.testing.assert_array_equal(sent, [[2.0, 3.0], [-1.0, -1.0], [2.0, 3.0]])


def test_paper_attacker_without_offset_is_indistinguishable_from_a_normal_robot():
    n = 5
    initial = np.random.default_rng(1).normal(size=(n, 2))
    adjacency = random_robust_graph(n, 1, seed=2)
    clean = run_consensus(initial, adjacency, F=1)
    attacked = run_consensus(initial, adjacency, F=1, attackers={3: PaperAttacker()})
    np.testing.assert_array_equal(clean.history, attacked.history)


# ----------------------------------------------------------------------------- sliding window


def _split_edges(adjacency, parts, seed):
    """Assign every edge of ``adjacency`` to one of ``parts`` graphs, at random."""
    rng = np.random.default_rng(seed)
    owner = rng.integers(0, parts, size=adjacency.shape)
    return np.stack([adjacency & (owner == p) for p in range(parts)])


@pytest.mark.parametrize(("n", "F", "T"), [(5, 1, 3), (7, 2, 3), (7, 1, 4)])
def test_sliding_window_converges_when_only_window_unions_are_robust(n, F, T):
    base = complete(n)
    parts = _split_edges(base, T, seed=n + T)
    for part in parts:  # no single round is robust ...
        assert not is_rs_robust(part, F + 1, F + 1)
    assert is_rs_robust(parts.any(axis=0), F + 1, F + 1)  # ... but their union is

    def graphs(t):
        return parts[t % T]

    initial = np.random.default_rng(n).normal(size=(n, 2))
    attackers = {i: StubbornAttacker(value=[30.0, -30.0]) for i in range(F)}
    sw = run_consensus(
        initial, graphs, F=F, rule="sw-msr", window=T, attackers=attackers, tol=1e-9
    )
    assert sw.converged
    assert_in_normal_hull(sw, initial)
    assert sw.robust_condition_met is True
    assert not sw.robust[0]  # the first window holds one round only
    assert sw.robust[T - 1 :].all()

    plain = run_consensus(initial, graphs, F=F, attackers=attackers, max_rounds=50, tol=1e-9)
    assert plain.robust_condition_met is False
    assert not plain.robust.any()


def test_sliding_window_of_one_is_wmsr():
    n, F = 6, 1
    rng = np.random.default_rng(9)
    stack = rng.random((30, n, n)) < 0.6
    initial = rng.normal(size=(n, 3))
    attackers = {2: ByzantineAttacker(low=-5.0, high=5.0)}
    a = run_consensus(initial, stack, F=F, attackers=attackers, seed=1)
    b = run_consensus(initial, stack, F=F, rule="sw-msr", window=1, attackers=attackers, seed=1)
    np.testing.assert_array_equal(a.history, b.history)
    np.testing.assert_array_equal(a.robust, b.robust)


def test_sliding_window_uses_remembered_values():
    # robot 0 heard robot 1 in round 0 only; in round 1 it still averages with that value
    values = np.array([[0.0], [4.0], [8.0]])
    g0 = np.zeros((3, 3), dtype=bool)
    g0[1, 0] = True
    g1 = np.zeros((3, 3), dtype=bool)
    result = run_consensus(values, [g0, g1], F=0, rule="sw-msr", window=2, max_rounds=2)
    assert result.rounds == 2
    assert result.history[1, 0, 0] == pytest.approx(2.0)  # (0 + 4) / 2
    assert result.history[2, 0, 0] == pytest.approx(3.0)  # (2 + remembered 4) / 2
    window_one = run_consensus(values, [g0, g1], F=0, rule="sw-msr", window=1, max_rounds=2)
    assert window_one.history[2, 0, 0] == pytest.approx(2.0)  # nothing heard, nothing kept


@pytest.mark.parametrize(
    ("rule", "window", "p"), [("wmsr", 1, 0.65), ("sw-msr", 2, 0.4), ("sw-msr", 3, 0.4)]
)
def test_robust_flags_match_brute_force_oracle(rule, window, p):
    n, F = 5, 1
    rng = np.random.default_rng(window)
    stack = rng.random((12, n, n)) < p
    initial = rng.normal(size=(n, 1))
    result = run_consensus(initial, stack, F=F, rule=rule, window=window, tol=0.0)
    assert result.rounds == 12
    expected = [
        rs_robust_brute(stack[max(0, t - window + 1) : t + 1].any(axis=0), F + 1, F + 1)
        for t in range(12)
    ]
    assert any(expected)
    assert not all(expected)
    np.testing.assert_array_equal(result.robust, expected)
    assert result.robust_condition_met == all(expected[window - 1 :])


# ----------------------------------------------------------------------------- linear limits


def test_linear_doubly_stochastic_weights_reach_the_average():
    n = 8
    graph = nx.connected_watts_strogatz_graph(n, 4, 0.3, seed=2)
    adjacency = nx.to_numpy_array(graph, nodelist=range(n)) > 0
    # Metropolis-Hastings weights: symmetric, hence doubly stochastic
    deg = adjacency.sum(axis=0)
    weights = np.zeros((n, n))
    for i, j in zip(*np.nonzero(adjacency), strict=True):
        weights[i, j] = 1.0 / (1 + max(deg[i], deg[j]))
    weights[np.diag_indices(n)] = 1.0 - weights.sum(axis=1)
    initial = np.random.default_rng(0).normal(size=(n, 2))
    result = run_consensus(
        initial, adjacency, F=0, rule="linear", weights=weights, tol=1e-12, max_rounds=10_000
    )
    assert result.converged
    np.testing.assert_allclose(result.final, np.broadcast_to(initial.mean(axis=0), (n, 2)),
                               atol=1e-10)


def test_linear_equal_weights_on_regular_digraph_reach_the_average():
    n = 9
    adjacency = np.zeros((n, n), dtype=bool)
    for i in range(n):  # circulant: i hears i-1 and i-3; every in- and out-degree is 2
        adjacency[(i - 1) % n, i] = adjacency[(i - 3) % n, i] = True
    initial = np.random.default_rng(1).normal(size=(n, 3))
    result = run_consensus(initial, adjacency, F=0, rule="linear", tol=1e-12, max_rounds=10_000)
    assert result.converged
    np.testing.assert_allclose(result.final, np.broadcast_to(initial.mean(axis=0), (n, 3)),
                               atol=1e-10)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_linear_general_digraph_reaches_left_perron_limit(seed):
    n = 7
    rng = np.random.default_rng(seed)
    while True:
        adjacency = rng.random((n, n)) < 0.35
        np.fill_diagonal(adjacency, False)
        if nx.is_strongly_connected(nx.from_numpy_array(adjacency, create_using=nx.DiGraph)):
            break
    # W[i, j]: weight robot i gives robot j (itself and in-neighbours, equal)
    w = adjacency.T.astype(float) + np.eye(n)
    w /= w.sum(axis=1, keepdims=True)
    eigvals, eigvecs = np.linalg.eig(w.T)
    pi = np.real(eigvecs[:, np.argmin(np.abs(eigvals - 1.0))])
    pi /= pi.sum()
    initial = rng.normal(size=(n, 2))
    limit = pi @ initial
    result = run_consensus(initial, adjacency, F=0, rule="linear", tol=1e-12, max_rounds=20_000)
    assert result.converged
    np.testing.assert_allclose(result.final, np.broadcast_to(limit, (n, 2)), atol=1e-9)


# ----------------------------------------------------------------------------- the run itself


def test_same_seed_same_history_and_seed_matters():
    n, F = 7, 2
    initial = np.random.default_rng(0).normal(size=(n, 2))
    stack = np.random.default_rng(1).random((40, n, n)) < 0.7
    attackers = {0: ByzantineAttacker(-10.0, 10.0), 5: ByzantineAttacker(-3.0, 3.0)}
    a = run_consensus(initial, stack, F=F, attackers=attackers, seed=123)
    b = run_consensus(initial, stack, F=F, attackers=attackers, seed=123)
    c = run_consensus(initial, stack, F=F, attackers=attackers, seed=124)
    np.testing.assert_array_equal(a.history, b.history)
    assert not np.array_equal(a.history, c.history)


def test_graph_sources_agree_and_exhaustion_stops_the_run():
    n = 5
    rng = np.random.default_rng(2)
    stack = rng.random((6, n, n)) < 0.5
    initial = rng.normal(size=(n, 2))
    from_stack = run_consensus(initial, stack, F=1, tol=0.0)
    from_list = run_consensus(initial, list(stack), F=1, tol=0.0)
    from_iter = run_consensus(initial, iter(stack), F=1, tol=0.0)
    from_call = run_consensus(initial, lambda t: stack[t], F=1, tol=0.0, max_rounds=6)
    assert from_stack.rounds == 6
    assert not from_stack.converged
    for other in (from_list, from_iter, from_call):
        np.testing.assert_array_equal(other.history, from_stack.history)
    assert from_stack.history.shape == (7, n, 2)
    assert from_stack.spread.shape == (7, 2)
    np.testing.assert_allclose(
        from_stack.spread, np.ptp(from_stack.history[:, from_stack.normal], axis=1)
    )


def test_result_shapes_flags_and_read_only():
    n = 5
    initial = np.arange(2 * n, dtype=float).reshape(n, 2)
    result = run_consensus(initial, complete(n), F=2, attackers={4: StubbornAttacker()})
    assert result.converged
    assert result.rounds == len(result.robust) == result.history.shape[0] - 1
    np.testing.assert_array_equal(result.normal, [True, True, True, True, False])
    np.testing.assert_array_equal(result.final[4], initial[4])  # stubborn keeps its value
    with pytest.raises(ValueError, match="read-only"):
        result.final[0, 0] = 1.0
    unchecked = run_consensus(initial, complete(n), F=2, check_robustness=False)
    assert unchecked.robust is None
    assert unchecked.robust_condition_met is None
    already = run_consensus(np.ones((n, 2)), complete(n), F=1)
    assert already.rounds == 0
    assert already.converged
    assert already.robust_condition_met is True


def test_non_robust_graph_runs_and_says_so():
    n = 5
    path = np.zeros((n, n), dtype=bool)
    for i in range(n - 1):
        path[i, i + 1] = path[i + 1, i] = True
    result = run_consensus(np.random.default_rng(0).normal(size=(n, 1)), path, F=1, max_rounds=30)
    assert result.robust_condition_met is False
    assert not result.robust.any()


# ----------------------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"initial": [[0.0], [np.nan], [1.0]]}, "initial must be finite"),
        ({"initial": [0.0, 1.0, 2.0]}, "2-D array"),
        ({"graphs": complete(4)}, r"graph of round 0 must have shape \(3, 3\)"),
        ({"graphs": np.zeros((2, 2, 3, 3))}, "stack"),
        ({"graphs": 3}, "graphs must be"),
        ({"F": -1}, "F must be a non-negative integer"),
        ({"F": 1.5}, "F must be a non-negative integer"),
        ({"F": 2}, "2F\\+1=5 robots"),
        ({"window": 0}, "window must be an integer >= 1"),
        ({"rule": "sw-msr", "window": 0}, "window must be an integer >= 1"),
        ({"window": 3}, "only meaningful for rule 'sw-msr'"),
        ({"rule": "msr"}, "unknown rule 'msr'"),
        ({"attackers": {0: StubbornAttacker(), 1: StubbornAttacker()}}, r"2 attackers \[0, 1\]"),
        ({"attackers": {5: StubbornAttacker()}}, "attacker robot 5 is outside"),
        ({"attackers": {3: StubbornAttacker()}}, r"attacker robot 3 is outside the team 0..2"),
        ({"attackers": {"0": StubbornAttacker()}}, "attacker key must be a robot index"),
        ({"attackers": {True: StubbornAttacker()}}, "attacker key must be a robot index"),
        ({"initial": np.zeros((3, 0))}, "at least one robot and one component"),
        ({"attackers": {0: object()}}, "must provide start/send/update"),
        ({"attackers": {0: StubbornAttacker(value=[1.0, 2.0])}}, "start value has shape"),
        ({"attackers": {0: PaperAttacker(offset=np.inf)}}, "start value must be finite"),
        ({"tol": -1.0}, "tol must be finite"),
        ({"max_rounds": -3}, "max_rounds must be"),
        ({"weights": np.eye(3)}, "weights apply to rule 'linear' only"),
        ({"rule": "linear", "weights": np.ones((3, 3))}, "row-stochastic"),
        ({"graphs": np.full((3, 3), 2)}, "0/1"),
    ],
)
def test_bad_input_raises_value_error_naming_it(kwargs, match):
    args = {"initial": [[0.0], [1.0], [2.0]], "graphs": complete(3), "F": 1} | kwargs
    initial = args.pop("initial")
    graphs = args.pop("graphs")
    with pytest.raises(ValueError, match=match):
        run_consensus(initial, graphs, **args)


def test_bad_step_input_and_bad_attackers():
    values = np.zeros((3, 1))
    with pytest.raises(ValueError, match="messages must have shape"):
        wmsr_step(values, complete(3), 1, messages=np.zeros((3, 3)))
    with pytest.raises(ValueError, match="F must be a non-negative integer"):
        wmsr_step(values, complete(3), -2)
    with pytest.raises(ValueError, match="adjacency must have shape"):
        linear_step(values, complete(2))
    with pytest.raises(ValueError, match="ByzantineAttacker high must be finite"):
        ByzantineAttacker(low=0.0, high=np.nan)


def test_agreement_within_a_zero_tolerance_is_convergence():
    """``converged`` means a spread of at most ``tol``: equal states converge even at tol = 0."""
    result = run_consensus(np.full((4, 2), 0.5), complete(4), F=1, tol=0.0, max_rounds=5)
    assert result.converged
    np.testing.assert_array_equal(result.final, np.full((4, 2), 0.5))


# ----------------------------------------------------------------------------- exchanges


def wmsr_kept_loop(own, received, F):
    """The values W-MSR keeps from ``received`` (the definition, LeBlanc et al. 2013)."""
    above = sorted(v for v in received if v > own)
    below = sorted(v for v in received if v < own)
    return sorted(above[: max(len(above) - F, 0)] + below[F:] + [v for v in received if v == own])


@st.composite
def exchange_runs(draw):
    n = draw(st.integers(3, 7))
    F = draw(st.integers(0, (n - 1) // 2))
    rule = draw(st.sampled_from(["wmsr", "linear", "sw-msr"]))
    window = draw(st.integers(1, 3)) if rule == "sw-msr" else 1
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    stack = rng.random((8, n, n)) < draw(st.floats(0.2, 1.0))
    initial = rng.integers(0, draw(st.integers(1, 5)), size=(n, 2)).astype(float)  # ties
    kinds = draw(st.lists(st.sampled_from(["stubborn", "byzantine", "paper"]), max_size=F))
    attackers = {
        i: {"stubborn": StubbornAttacker(value=[9.0, -9.0]),
            "byzantine": ByzantineAttacker(low=-7.0, high=7.0),
            "paper": PaperAttacker(offset=[3.0, 3.0])}[kind]
        for i, kind in enumerate(kinds)
    }
    return initial, stack, F, rule, window, attackers, seed


@settings(max_examples=120, deadline=None)
@given(exchange_runs())
def test_exchanges_change_no_number_and_match_the_definition(case):
    initial, stack, F, rule, window, attackers, seed = case
    kwargs = dict(F=F, rule=rule, window=window, attackers=attackers, seed=seed, max_rounds=8)
    plain = run_consensus(initial, stack, **kwargs)
    traced = run_consensus(initial, stack, exchanges=True, **kwargs)
    assert plain.exchanges is None
    np.testing.assert_array_equal(plain.history, traced.history)  # bit for bit
    ex = traced.exchanges
    n, d = initial.shape
    assert ex.received.shape == ex.kept.shape == (traced.rounds, n, n, d)
    assert not ex.received.flags.writeable
    assert not ex.kept.flags.writeable
    assert np.isnan(ex.received[:, np.arange(n), np.arange(n)]).all()  # own value: not received
    assert not (ex.kept & np.isnan(ex.received)).any()
    for t in range(traced.rounds):
        own = traced.history[t]
        for i in range(n):
            for k in range(d):
                got = ex.received[t, :, i, k]
                got = got[np.isfinite(got)]
                kept = np.sort(ex.received[t, ex.kept[t, :, i, k], i, k])
                expected = sorted(got) if rule == "linear" else wmsr_kept_loop(own[i, k], got, F)
                np.testing.assert_array_equal(kept, expected)
                if i not in attackers and rule != "linear":  # the state is that average
                    assert traced.history[t + 1, i, k] == pytest.approx(
                        (own[i, k] + kept.sum()) / (1 + len(kept)), rel=1e-12, abs=1e-12)
    if rule == "linear":
        assert not ex.trimmed.any()


def test_exchanges_show_a_stubborn_attacker_trimmed_by_every_receiver():
    n, F = 5, 1
    initial = np.random.default_rng(4).uniform(1.0, 2.0, size=(n, 2))
    result = run_consensus(initial, complete(n), F=F, attackers={0: StubbornAttacker(value=50.0)},
                           tol=1e-9, exchanges=True)
    trimmed = result.exchanges.trimmed  # (rounds, sender, receiver, component)
    assert result.rounds > 3
    assert trimmed[:, 0, 1:].all()  # every normal robot drops the attacker's value every round
    # its one trim on the high side spent, a normal robot trims only the smallest value below
    # its own, if any
    own = result.history[:-1, 1:]  # (rounds, normal receivers, component)
    below = (own[:, None, :, :] < own[:, :, None, :]).any(axis=2)  # (t, i, k): some j below i
    np.testing.assert_array_equal(trimmed[:, 1:, 1:].sum(axis=1), below.astype(int))


def test_exchanges_of_a_run_without_rounds_are_empty():
    result = run_consensus(np.ones((3, 2)), complete(3), F=1, exchanges=True)
    assert result.rounds == 0
    assert result.exchanges.received.shape == (0, 3, 3, 2)
