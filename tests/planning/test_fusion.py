"""Map fusion math (planning.fusion): gains against the GP, the screening (convictions, growth,
disputes), the designed adversary's scale, the failing per-location W-MSR baseline and the
flooding of block versions."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmipp.planning.fusion import (
    BYTES_PER_READING,
    HEADER_BYTES,
    GainCache,
    Source,
    content_digest,
    equivocators,
    flood,
    influence,
    pointwise_wmsr,
    screen,
    subthreshold_scale,
)
from rmipp.planning.fusion.adversary import attack_shape
from rmipp.planning.fusion.exchange import DIGEST_ENTRY_BYTES
from rmipp.planning.fusion.screening import EPS
from rmipp.planning.gp import Hyperparameters, condition, se_kernel
from rmipp.resilience.consensus import wmsr_step

HYPER = Hyperparameters(1.0, 2.5, 0.05)
TAU = 5.0
CONVICT = 10.0


def _cells(size: int = 16) -> np.ndarray:
    g = np.arange(size) + 0.5
    xx, yy = np.meshgrid(g, g)
    return np.column_stack([xx.ravel(), yy.ravel()])


def _field(rng: np.random.Generator, cells: np.ndarray) -> np.ndarray:
    k = se_kernel(cells, cells, HYPER.signal, HYPER.length) + 1e-8 * np.eye(len(cells))
    return np.linalg.cholesky(k) @ rng.standard_normal(len(cells))


def _team(seed: int = 0, n: int = 4, per: int = 40):
    """A 16 x 16 world, each robot sensing a horizontal band plus a shared strip (the meeting
    area) and pilot readings; readings are the field at cells plus sensor noise."""
    rng = np.random.default_rng(seed)
    cells = _cells()
    truth = _field(rng, cells)
    pilot_idx = rng.choice(len(cells), 10, replace=False)
    pilot = Source("pilot", cells[pilot_idx],
                   truth[pilot_idx] + HYPER.noise * rng.standard_normal(10))
    band = len(cells) // n
    sources = []
    for i in range(n):
        own = rng.choice(np.arange(i * band, (i + 1) * band), per, replace=False)
        meet = rng.choice(np.flatnonzero(cells[:, 0] > 13), 6, replace=False)
        idx = np.concatenate([own, meet])
        sources.append(Source(i, cells[idx], truth[idx] + HYPER.noise * rng.standard_normal(
            len(idx))))
    return cells, truth, pilot, sources


def test_gain_matches_gp_posterior():
    cells, _, pilot, sources = _team()
    cache = GainCache(cells, HYPER)
    g = cache.gain([pilot, *sources])
    x = np.concatenate([s.x for s in sorted([pilot, *sources], key=lambda s: repr(s.key))])
    y = cache.stack(g, {s.key: s.y for s in [pilot, *sources]})
    mean, var = condition(x, y, HYPER).predict(cells, return_var=True)
    np.testing.assert_allclose(g.mean(y), mean, atol=1e-9)
    np.testing.assert_allclose(g.variance, var, atol=1e-9)
    assert cache.gain(list(reversed([pilot, *sources]))) is g  # memoised, order-free


def test_influence_of_honest_data_is_standard_normal():
    """Monte Carlo: D_B(x) / sd(x) ~ N(0, 1) at a cell under the model (law of total variance)."""
    rng = np.random.default_rng(3)
    cells = _cells(10)
    cache = GainCache(cells, HYPER)
    xr, xb = cells[::7], cells[3::11]
    k = se_kernel(np.vstack([xr, xb]), None, HYPER.signal, HYPER.length)
    chol = np.linalg.cholesky(k + HYPER.noise**2 * np.eye(len(k)))
    zs = []
    for _ in range(400):
        y = chol @ rng.standard_normal(len(k))
        rest, extra = Source("r", xr, y[: len(xr)]), Source("b", xb, y[len(xr):])
        g_r, g_a = cache.gain([rest]), cache.gain([rest, extra])
        d = g_a.mean(cache.stack(g_a, {"r": rest.y, "b": extra.y}))[40] - g_r.mean(rest.y)[40]
        zs.append(d / np.sqrt(g_r.variance[40] - g_a.variance[40] + EPS))
    zs = np.array(zs)
    assert abs(zs.mean()) < 0.2
    assert 0.85 < zs.std() < 1.15


def test_screening_accepts_honest_team_and_equals_the_pooled_gp():
    cells, _, pilot, sources = _team(seed=1)
    cache = GainCache(cells, HYPER)
    result = screen(cache, [pilot, sources[0]], {s.key: s for s in sources[1:]}, F=1, tau=TAU)
    assert result.accepted == (1, 2, 3)
    assert result.removed == ()
    pooled = cache.gain([pilot, *sources])
    np.testing.assert_allclose(
        result.mean, pooled.mean(cache.stack(pooled, {s.key: s.y for s in [pilot, *sources]})),
        atol=1e-12)


@pytest.mark.parametrize(("F", "bad"), [(1, (2,)), (2, (1, 3))])
def test_screening_convicts_the_papers_attackers(F, bad):
    """False-data injection eps ~ U(2, 4) on every reading (paper III-A), colluding for F=2:
    the attackers fail against the anchor alone by far more than the conviction threshold, so
    nobody can remain (budget 0) and the proposal is the honest GP."""
    cells, _truth, pilot, sources = _team(seed=2, n=5)
    rng = np.random.default_rng(9)
    sent = [Source(s.key, s.x, s.y + rng.uniform(2, 4, s.size)) if s.key in bad else s
            for s in sources]
    cache = GainCache(cells, HYPER)
    result = screen(cache, [pilot, sent[0]], {s.key: s for s in sent[1:]}, F=F, tau=TAU,
                    conviction=CONVICT)
    assert set(result.convicted) == set(bad)
    assert result.budget == 0
    assert set(result.accepted) == {s.key for s in sources[1:]} - set(bad)
    assert all(result.statistics[k] > CONVICT for k in bad)
    honest = [pilot, *(s for s in sources if s.key not in bad)]
    g = cache.gain(honest)
    np.testing.assert_allclose(result.mean, g.mean(cache.stack(g, {s.key: s.y for s in honest})))


def test_proven_peers_count_against_F():
    cells, _truth, pilot, sources = _team(seed=2, n=5)
    cache = GainCache(cells, HYPER)
    peers = {s.key: s for s in sources[1:] if s.key != 3}
    result = screen(cache, [pilot, sources[0]], peers, F=2, tau=TAU, conviction=CONVICT,
                    convicted=[3])
    assert result.convicted == (3,)
    assert result.budget == 1
    assert result.accepted == (1, 2, 4)


def _framed(seed: int = 11):
    """Peer 1 (the attacker) fabricates readings at peer 2's positions, valued
    mu_{H-2} - 0.8 (y_2 - mu_{H-2}) (the issue's frame); peer 2 is honest."""
    cells, _truth, pilot, sources = _team(seed=seed, n=4)
    cache = GainCache(cells, HYPER)
    rest = [pilot, sources[0], sources[3]]
    post = condition(np.concatenate([s.x for s in rest]), np.concatenate([s.y for s in rest]),
                     HYPER)
    mu = post.predict(sources[2].x, return_var=False)
    fake = Source(1, sources[2].x, mu - 0.8 * (sources[2].y - mu))
    return cache, pilot, sources, fake


def test_growth_admits_a_framer_first_and_the_dispute_drops_it():
    cache, pilot, sources, fake = _framed()
    peers = {1: fake, 2: sources[2], 3: sources[3]}
    anchor = [pilot, sources[0]]
    # the framer is closer to the anchor than its victim ...
    z_fake = influence(cache, anchor, [fake]).max()
    z_true = influence(cache, anchor, [sources[2]]).max()
    assert z_fake < z_true
    result = screen(cache, anchor, peers, F=1, tau=TAU, conviction=CONVICT)
    # ... and once admitted makes the victim look like the liar; the two contradict each
    # other, so neither stays in the pool
    assert 2 in result.removed
    assert 1 in result.disputed
    assert 1 not in result.accepted
    assert 3 in result.accepted


def test_screening_work_does_not_grow_with_F():
    """The screening is polynomial in the peers and independent of F (no subsets)."""
    cells, _truth, pilot, sources = _team(seed=3, n=7, per=20)
    counts = []
    for F in (1, 2, 3):
        cache = GainCache(cells, HYPER)
        screen(cache, [pilot, sources[0]], {s.key: s for s in sources[1:]}, F=F, tau=TAU,
               conviction=CONVICT)
        counts.append(cache.factorisations)
    p = len(sources) - 1
    assert counts[0] == counts[1] == counts[2]
    assert counts[0] <= 1 + p + p * (p + 1) // 2 + 2 * p * p


def test_naive_pooling_is_poisoned_where_screening_is_not():
    cells, truth, pilot, sources = _team(seed=4)
    rng = np.random.default_rng(5)
    sent = [Source(1, sources[1].x, sources[1].y + rng.uniform(2, 4, sources[1].size)),
            *[s for s in sources if s.key != 1]]
    cache = GainCache(cells, HYPER)
    naive = cache.gain([pilot, *sent])
    naive_mean = naive.mean(cache.stack(naive, {s.key: s.y for s in [pilot, *sent]}))
    fused = screen(cache, [pilot, sources[0]], {s.key: s for s in sent if s.key != 0}, 1, TAU)
    rmse = lambda m: float(np.sqrt(np.mean((m - truth) ** 2)))  # noqa: E731
    assert rmse(fused.mean) < 0.5 * rmse(naive_mean)


def _views(cells, pilot, sources, bad, shape):
    cache = GainCache(cells, HYPER)
    honest = [pilot, *(s for s in sources if s.key not in bad)]
    views = []
    for me in (s for s in sources if s.key not in bad):
        peers = {s.key: s for s in sources if s.key != me.key}
        direction = {b: attack_shape(shape, honest, peers[b].x, cache) for b in bad}
        views.append(([pilot, me], peers, direction))
    return cache, views


@pytest.mark.parametrize("shape", ["unverifiable", "constant"])
def test_designed_adversary_is_admitted_and_its_scale_is_tight(shape):
    """The subthreshold attacker is pooled by every honest robot (the tests it was scaled on
    are those growth decides on); 50 % more offset is rejected by some robot."""
    cells, _truth, pilot, sources = _team(seed=6)
    bad = (2,)
    cache, views = _views(cells, pilot, sources, bad, shape)
    c = subthreshold_scale(cache, views, bad, tau=TAU)
    assert abs(c) > 0.1
    for anchor, peers, direction in views:
        lied = dict(peers)
        lied[2] = Source(2, peers[2].x, peers[2].y + c * direction[2], version=1)
        result = screen(cache, anchor, lied, F=1, tau=TAU, conviction=CONVICT)
        assert 2 in result.accepted
        assert result.worst <= TAU
    caught = 0
    for anchor, peers, direction in views:
        lied = dict(peers)
        lied[2] = Source(2, peers[2].x, peers[2].y + 1.5 * c * direction[2], version=2)
        caught += 2 not in screen(cache, anchor, lied, F=1, tau=TAU).accepted
    assert caught >= 1


def test_pointwise_wmsr_trims_the_one_informative_value():
    """One robot sensed the cell (value 2.0), three predict their prior ~0: W-MSR with F=1
    drops exactly the informative value at every receiver that is not its owner."""
    means = np.array([[2.0], [0.01], [-0.02], [0.0]])
    adj = np.ones((4, 4), bool)
    step = wmsr_step(means, adj, 1)
    assert np.all(np.abs(step[1:, 0]) < 0.02)  # receivers 1..3 discarded 2.0
    fused, _ = pointwise_wmsr(means, np.ones_like(means), adj, 1, iterations=50)
    assert np.all(np.abs(fused[:, 0]) < 0.05)  # everyone ends near the uninformed value


def test_pointwise_wmsr_fails_on_a_team_map():
    cells, truth, pilot, sources = _team(seed=7)
    cache = GainCache(cells, HYPER)
    maps = []
    for s in sources:
        g = cache.gain([pilot, s])
        maps.append((g.mean(cache.stack(g, {"pilot": pilot.y, s.key: s.y})), g.variance))
    means, variances = np.array([m for m, _ in maps]), np.array([v for _, v in maps])
    fused, _ = pointwise_wmsr(means, variances, np.ones((4, 4), bool), 1)
    rmse = lambda m: float(np.sqrt(np.mean((m - truth) ** 2)))  # noqa: E731
    pooled = cache.gain([pilot, *sources])
    best = rmse(pooled.mean(cache.stack(pooled, {s.key: s.y for s in [pilot, *sources]})))
    # resilient, but more than twice the pooled GP's error: the informative values are gone
    assert min(rmse(f) for f in fused) > 2 * best


def test_flood_relays_and_counts_bytes():
    # 0 -> 1 -> 2 and 2 -> 1 -> 0; robot 1 is compromised and relays nothing
    adj = np.zeros((3, 3), bool)
    adj[0, 1] = adj[1, 2] = adj[2, 1] = adj[1, 0] = True
    sizes = {(0, 0, "a"): 100, (1, 0, "b"): 50, (2, 0, "c"): 30}
    start = [{(0, 0, "a")}, {(1, 0, "b")}, {(2, 0, "c")}]
    held, link = flood(start, adj, sizes, relays=[True, False, True])
    assert held[2] == {(1, 0, "b"), (2, 0, "c")}
    assert held[0] == {(0, 0, "a"), (1, 0, "b")}
    digest = HEADER_BYTES + DIGEST_ENTRY_BYTES * 3
    assert link[0, 1] == digest + 100
    assert link[1, 2] == digest + 50
    assert link[0, 2] == 0
    held, _ = flood(start, adj, sizes, relays=[True] * 3)
    assert all(h == set(sizes) for h in held)
    _, link = flood(start, adj, sizes, relays=[True] * 3, digests="presence")
    assert link[0, 1] == HEADER_BYTES + 1 + 100  # one bit per block, then 0's block
    assert link[1, 0] == HEADER_BYTES + 1 + 50 + 30  # 1's own, then 2's relayed
    assert BYTES_PER_READING == 12


def test_equivocation_is_seen_with_content_digests_only():
    """Robot 0 signs two versions of its block and sends one to each of 1 and 2, which hear
    each other: with content digests both versions reach both, and two versions of one block
    prove the originator faulty; with presence digests each keeps the first it got."""
    rng = np.random.default_rng(0)
    x = rng.random((5, 2))
    y = rng.standard_normal(5)
    a, b = (0, 0, content_digest(x, y)), (0, 0, content_digest(x, y + 1.0))
    assert a != b
    assert content_digest(x, y) == content_digest(x.copy(), y.copy())
    adj = np.ones((3, 3), bool)
    sends = {0: {1: {a}, 2: {b}}}
    start = [{a, b}, set(), set()]
    sizes = {a: 100, b: 100}
    held, _ = flood(start, adj, sizes, relays=[False, True, True], sends=sends)
    assert held[1] == held[2] == {a, b}
    assert equivocators(held[1]) == equivocators(held[2]) == {0}
    held, _ = flood(start, adj, sizes, relays=[False, True, True], sends=sends,
                    digests="presence")
    assert held[1] == {a}
    assert held[2] == {b}
    assert not equivocators(held[1])
    assert not equivocators(held[2])
    with pytest.raises(ValueError, match="digests"):
        flood(start, adj, sizes, relays=[True] * 3, digests="bits")


@settings(max_examples=40, deadline=None)
@given(st.integers(2, 6), st.integers(0, 2**16))
def test_flood_reaches_exactly_the_reachable(n, seed):
    rng = np.random.default_rng(seed)
    adj = rng.random((n, n)) < 0.4
    np.fill_diagonal(adj, False)
    sizes = {(i, 0, "v"): 10 for i in range(n)}
    held, link = flood([{(i, 0, "v")} for i in range(n)], adj, sizes, relays=[True] * n)
    reach = adj | np.eye(n, dtype=bool)
    for _ in range(n):
        reach = reach | ((reach.astype(int) @ reach.astype(int)) > 0)
    for v in range(n):
        assert held[v] == {(u, 0, "v") for u in range(n) if reach[u, v]}
    assert np.all(link[~adj] == 0)


def test_screen_rejects_bad_arguments():
    cells, _, pilot, _sources = _team()
    cache = GainCache(cells, HYPER)
    with pytest.raises(ValueError, match="tau"):
        screen(cache, [pilot], {}, 1, 0.0)
    with pytest.raises(ValueError, match="F="):
        screen(cache, [pilot], {}, -1, 1.0)
    with pytest.raises(ValueError, match="conviction"):
        screen(cache, [pilot], {}, 1, 5.0, conviction=4.0)
    with pytest.raises(ValueError, match="locations"):
        Source("x", np.zeros((3, 2)), np.zeros(2))
    assert influence(cache, [pilot], []).max() < 1e-6


@pytest.mark.parametrize("seed", range(3))
def test_conditional_update_equals_the_whole_set_posterior(seed):
    """What B adds to R by the two-stage update (no factorisation of R + B) equals the
    difference of the two posteriors computed from scratch, mean and variance."""
    cells, _, pilot, sources = _team(seed=seed)
    cache = GainCache(cells, HYPER)
    rest, extra = [pilot, sources[0], sources[1]], [sources[3], sources[2]]
    values = {s.key: s.y for s in [*rest, *extra]}
    step = cache.conditional(rest, extra)
    x_r = np.concatenate([s.x for s in rest])
    y_r = np.concatenate([s.y for s in rest])
    before = condition(x_r, y_r, HYPER).predict(cells, return_var=True)
    after = condition(np.concatenate([x_r, *(s.x for s in extra)]),
                      np.concatenate([y_r, *(s.y for s in extra)]), HYPER).predict(
        cells, return_var=True)
    np.testing.assert_allclose(step.change(values), after[0] - before[0], atol=1e-8)
    np.testing.assert_allclose(step.reduction, before[1] - after[1], atol=1e-8)
    empty = cache.conditional([], [sources[2]])  # from the prior
    alone = condition(sources[2].x, sources[2].y, HYPER).predict(cells, return_var=True)
    np.testing.assert_allclose(empty.change(values), alone[0], atol=1e-8)
    np.testing.assert_allclose(empty.reduction, HYPER.signal**2 - alone[1], atol=1e-8)


def test_extended_gain_equals_the_gain_from_scratch():
    """A gain grown by a block (Cholesky factor extended) predicts as the gain of the whole set
    computed from scratch, and its factor serves the next conditional alike."""
    cells, _, pilot, sources = _team(seed=5)
    grown, fresh = GainCache(cells, HYPER), GainCache(cells, HYPER)
    rest = [pilot, sources[0]]
    g = grown.extend(rest, [sources[2]])
    h = fresh.gain([*rest, sources[2]])
    values = {s.key: s.y for s in [pilot, *sources]}
    np.testing.assert_allclose(g.mean(grown.stack(g, values)), h.mean(fresh.stack(h, values)),
                               atol=1e-9)
    np.testing.assert_allclose(g.variance, h.variance, atol=1e-9)
    assert grown.gain([sources[2], *rest]) is g  # memoised under the set
    a = grown.conditional([*rest, sources[2]], [sources[3]])
    b = fresh.conditional([*rest, sources[2]], [sources[3]])
    np.testing.assert_allclose(a.change(values), b.change(values), atol=1e-9)
    np.testing.assert_allclose(a.reduction, b.reduction, atol=1e-9)
