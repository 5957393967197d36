"""Tests of the radio model and the communication GPs (sim/comms.py)."""

from __future__ import annotations

import logging
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import norm

import rmipp.sim.physics.comms as comms
from rmipp.planning.gp import Hyperparameters, condition
from rmipp.sim.physics.comms import CommunicationMap, RadioModel, clear_memory_cache

log = logging.getLogger(__name__)


# --------------------------------------------------------------------------- helpers


def grid_centres(nx: int, ny: int | None = None, cell: float = 1.0) -> np.ndarray:
    ny = nx if ny is None else ny
    xs, ys = np.meshgrid((np.arange(nx) + 0.5) * cell, (np.arange(ny) + 0.5) * cell)
    return np.column_stack([xs.ravel(), ys.ravel()])


def box_counter(boxes):
    """Analytic ``count_obstacles``: axis-aligned rectangles ``(lo, hi)`` each segment crosses.

    Slab method (Kay & Kajiya 1986): the segment a + t (b - a), t in [0, 1], meets the box when
    the intersection of the per-axis parameter intervals is non-empty.
    """
    boxes = [(np.asarray(lo, float), np.asarray(hi, float)) for lo, hi in boxes]

    def count(a, b):
        a = np.asarray(a, float)
        b = np.asarray(b, float)
        d = b - a
        total = np.zeros(len(a), dtype=np.int64)
        for lo, hi in boxes:
            inside = (a >= lo) & (a <= hi)
            with np.errstate(divide="ignore", invalid="ignore"):
                t1 = (lo - a) / d
                t2 = (hi - a) / d
            parallel = d == 0
            tmin = np.where(parallel, np.where(inside, -np.inf, np.inf), np.minimum(t1, t2))
            tmax = np.where(parallel, np.where(inside, np.inf, -np.inf), np.maximum(t1, t2))
            enter = np.maximum(tmin.max(axis=1), 0.0)
            leave = np.minimum(tmax.min(axis=1), 1.0)
            total += enter <= leave
        return total

    return count


def box_free_mask(centres, boxes):
    free = np.ones(len(centres), dtype=bool)
    for lo, hi in boxes:
        free &= ~np.all((centres >= lo) & (centres <= hi), axis=1)
    return free


def no_obstacles(a, b):
    return np.zeros(len(a), dtype=np.int64)


def hand_probability(d, walls, p_tx=0.0, s=-70.0, pl0=40.0, n=3.0, lw=6.0, sigma=4.0):
    """Closed form written out from the COST 231 formula for the default radio (d0 = 1 m)."""
    pl = pl0 + 10 * n * np.log10(np.maximum(d, 1.0)) + lw * walls
    return norm.cdf((p_tx - pl - s) / sigma)


@pytest.fixture(autouse=True)
def _fresh_cache():
    clear_memory_cache()
    yield
    clear_memory_cache()


# --------------------------------------------------------------------------- test helper oracle


def test_box_counter_matches_dense_sampling():
    boxes = [((2.0, 1.0), (3.0, 6.0)), ((5.0, 4.0), (7.0, 5.0))]
    count = box_counter(boxes)
    rng = np.random.default_rng(0)
    a = rng.uniform(0, 8, (300, 2))
    b = rng.uniform(0, 8, (300, 2))
    t = np.linspace(0, 1, 4001)[None, :, None]
    path = a[:, None, :] + t * (b - a)[:, None, :]
    brute = sum(
        np.any(np.all((path >= np.asarray(lo)) & (path <= np.asarray(hi)), axis=-1), axis=1)
        for lo, hi in boxes
    )
    # Dense sampling can only miss corner grazes shorter than the sampling step.
    assert np.mean(count(a, b) == brute) > 0.99
    assert np.all(count(a, b) >= brute)


# --------------------------------------------------------------------------- radio


def test_default_radio_matches_formula_and_documented_ranges():
    radio = RadioModel()
    d = np.array([0.0, 0.5, 1.0, 3.0, 5.0, 10.0, 15.0, 20.0, 30.0])
    for walls in (0, 1, 2):
        np.testing.assert_allclose(
            radio.success_probability(d, walls), hand_probability(d, walls), rtol=1e-12
        )
    p = radio.success_probability([3.0, 5.0, 10.0, 15.0, 20.0], 0)
    assert p[0] > 0.999
    assert p[1] > 0.98
    assert p[2] == pytest.approx(0.5)
    assert p[3] < 0.1
    assert p[4] < 0.02
    assert radio.success_probability(5.0, 1) == pytest.approx(0.77, abs=0.01)
    assert radio.success_probability(5.0, 2) == pytest.approx(0.23, abs=0.01)


def test_link_probability_uses_euclidean_distance():
    radio = RadioModel()
    a = np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 0.0]])
    b = np.array([[3.0, 4.0], [1.0, 9.0], [2.0, 12.0]])
    walls = np.array([0, 1, 2])
    np.testing.assert_allclose(
        radio.link_probability(a, b, walls), hand_probability(np.array([5.0, 8.0, 12.0]), walls)
    )


@settings(max_examples=60, deadline=None)
@given(
    d1=st.floats(0.0, 60.0),
    d2=st.floats(0.0, 60.0),
    w1=st.integers(0, 6),
    w2=st.integers(0, 6),
    exponent=st.floats(1.5, 4.5),
    wall=st.floats(0.5, 12.0),
    sigma=st.floats(1.0, 10.0),
)
def test_probability_monotone_in_distance_and_walls(d1, d2, w1, w2, exponent, wall, sigma):
    radio = RadioModel(path_loss_exponent=exponent, wall_loss_db=wall, shadowing_std_db=sigma)
    near, far = sorted((d1, d2))
    few, many = sorted((w1, w2))
    assert radio.success_probability(near, few) >= radio.success_probability(far, few)
    assert radio.success_probability(near, few) >= radio.success_probability(near, many)
    # strictly, where the probability is not saturated and the change is real
    margin_far = radio.margin(far, few) / sigma
    if far > 1.001 * max(near, radio.reference_distance) and abs(margin_far) < 5:
        assert radio.success_probability(near, few) > radio.success_probability(far, few)
    if many > few and abs(radio.margin(near, many) / sigma) < 5:
        assert radio.success_probability(near, few) > radio.success_probability(near, many)


@settings(max_examples=40, deadline=None)
@given(p=st.floats(0.01, 0.99), walls=st.integers(0, 3))
def test_range_for_inverts_probability(p, walls):
    radio = RadioModel()
    d = radio.range_for(p, walls)
    if d > radio.reference_distance:
        assert radio.success_probability(d, walls) == pytest.approx(p, abs=1e-9)


def test_closed_form_matches_shadowing_monte_carlo():
    """Simulate the shadowing model itself: received power vs sensitivity, per link."""
    radio = RadioModel()
    rng = np.random.default_rng(12)
    draws = 40000
    for d, walls in [(2.0, 0), (6.0, 1), (9.0, 0), (10.0, 1), (14.0, 0), (4.0, 3)]:
        pl = 40.0 + 30.0 * math.log10(d) + 6.0 * walls
        shadowing = rng.normal(0.0, 4.0, draws)
        received = 0.0 - pl - shadowing
        freq = np.mean(received >= -70.0)
        p = float(radio.link_probability([[0.0, 0.0]], [[d, 0.0]], [walls])[0])
        stderr = math.sqrt(max(p * (1 - p), 1e-12) / draws)
        assert abs(freq - p) < 4 * stderr + 1e-4, (d, walls, freq, p)


def test_probability_matrix_and_sample_graph_frequencies():
    radio = RadioModel()
    boxes = [((4.0, -1.0), (4.5, 3.0))]
    count = box_counter(boxes)
    pos = np.array([[0.0, 0.0], [3.0, 1.0], [6.0, 0.5], [9.0, 2.0], [2.0, 8.0], [12.0, 9.0]])
    prob = radio.probability_matrix(pos, count)
    assert prob.shape == (6, 6)
    assert np.all(np.diag(prob) == 0)
    np.testing.assert_array_equal(prob, prob.T)
    # oracle: pairwise closed form with the analytic counts
    for u in range(6):
        for v in range(6):
            if u != v:
                w = count(pos[[u]], pos[[v]])[0]
                d = np.linalg.norm(pos[u] - pos[v])
                assert prob[u, v] == pytest.approx(hand_probability(d, w), rel=1e-12)
    assert count(pos[[1]], pos[[2]])[0] == 1  # the wall really is between robots 1 and 2

    rounds = 20000
    graphs = radio.sample_graph(pos, count, np.random.default_rng(3), rounds=rounds)
    assert graphs.shape == (rounds, 6, 6)
    assert graphs.dtype == bool
    assert not graphs[:, np.arange(6), np.arange(6)].any()
    freq = graphs.mean(axis=0)
    stderr = np.sqrt(prob * (1 - prob) / rounds)
    off = ~np.eye(6, dtype=bool)
    assert np.all(np.abs(freq - prob)[off] < 4 * stderr[off] + 1e-3)
    # directions are independent (Assumption 1): P[u->v and v->u] = p^2
    both = (graphs & np.swapaxes(graphs, 1, 2)).mean(axis=0)
    assert np.all(np.abs(both - prob**2)[off] < 4 * np.sqrt(prob**2 * (1 - prob**2) / rounds)[off]
                  + 1e-3)
    one = radio.sample_graph(pos, count, np.random.default_rng(3))
    assert one.shape == (6, 6)
    again = radio.sample_graph(pos, count, np.random.default_rng(3))
    np.testing.assert_array_equal(one, again)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"path_loss_exponent": -2.0}, "path_loss_exponent"),
        ({"path_loss_exponent": 0.0}, "path_loss_exponent"),
        ({"shadowing_std_db": 0.0}, "shadowing_std_db"),
        ({"shadowing_std_db": -1.0}, "sigma > 0"),
        ({"reference_distance": 0.0}, "reference_distance"),
        ({"wall_loss_db": -3.0}, "wall_loss_db"),
        ({"tx_power_dbm": float("nan")}, "tx_power_dbm"),
        ({"sensitivity_dbm": "loud"}, "sensitivity_dbm"),
    ],
)
def test_radio_validation(kwargs, match):
    with pytest.raises(ValueError, match=match):
        RadioModel(**kwargs)


def test_radio_input_validation():
    radio = RadioModel()
    with pytest.raises(ValueError, match="distance"):
        radio.path_loss(-1.0)
    with pytest.raises(ValueError, match="walls"):
        radio.path_loss(1.0, -1)
    with pytest.raises(ValueError, match="same shape"):
        radio.link_probability(np.zeros((2, 2)), np.zeros((3, 2)), 0)
    with pytest.raises(ValueError, match="probability"):
        radio.range_for(1.0)
    with pytest.raises(ValueError, match="count_obstacles returned shape"):
        radio.probability_matrix(np.zeros((3, 2)), lambda a, b: np.zeros(len(a) + 1))
    with pytest.raises(ValueError, match="non-negative integer"):
        radio.probability_matrix(np.eye(3, 2), lambda a, b: np.full(len(a), 0.5))
    with pytest.raises(ValueError, match="rounds"):
        radio.sample_graph(np.eye(3, 2), no_obstacles, np.random.default_rng(0), rounds=0)
    with pytest.raises(ValueError, match="Generator"):
        radio.sample_graph(np.eye(3, 2), no_obstacles, 5)


# --------------------------------------------------------------------------- communication GPs


def test_batched_prediction_equals_single_location_gp():
    """Eq. 4 from the batched solve equals planning.gp.condition, location by location."""
    centres = grid_centres(10)
    radio = RadioModel()
    hyper = Hyperparameters(0.4, 5.0, 0.08)
    for mean in ("zero", "constant"):
        cmap = CommunicationMap.build(
            centres, radio, no_obstacles, pilot_samples=30, hyper=hyper, fit=False, seed=4,
            mean=mean,
        )
        assert cmap.hyper == hyper
        for row in (0, 37, 99):
            i = cmap.sources[row]
            z = cmap.observations[row]
            mu = z.mean() if mean == "constant" else 0.0
            post = condition(centres[cmap.targets[row]], z - mu, hyper)
            expected = np.clip(post.mean(centres) + mu, 0.0, 1.0)
            np.testing.assert_allclose(cmap.p[i], expected, atol=1e-9)
            assert i not in cmap.targets[row]
            assert len(set(cmap.targets[row].tolist())) == 30


def test_pilot_observations_are_binomial_fractions():
    centres = grid_centres(12)
    radio = RadioModel()
    pings = 25
    cmap = CommunicationMap.build(
        centres, radio, no_obstacles, pilot_samples=40, pings=pings, fit=False,
        hyper=Hyperparameters(0.4, 5.0, 0.08), seed=8,
    )
    z = cmap.observations
    np.testing.assert_allclose(z * pings, np.round(z * pings), atol=1e-9)
    src = np.repeat(centres[cmap.sources], cmap.targets.shape[1], axis=0)
    true = radio.link_probability(src, centres[cmap.targets.ravel()], 0).reshape(z.shape)
    # the mean residual of Binomial / pings is zero within its standard error
    resid = z - true
    stderr = math.sqrt(np.sum(true * (1 - true)) / pings) / resid.size
    assert abs(resid.mean()) < 4 * stderr


def test_open_grid_error_bound():
    """MAE against the true radio on an open 15 x 15 grid, fitted hyperparameters.

    Documented bound: < 0.06 (measured about 0.03 with the defaults).
    """
    centres = grid_centres(15)
    radio = RadioModel()
    true = radio.probability_matrix(centres, no_obstacles)
    cmap = CommunicationMap.build(centres, radio, no_obstacles, seed=1)
    mae = cmap.mean_absolute_error(true)
    log.info("comm GP MAE on open 15x15: %.4f, hyper %s", mae, cmap.hyper)
    assert mae < 0.06
    assert np.all((cmap.p >= 0) & (cmap.p <= 1))
    # the map is not trivially right: it beats the best constant predictor by far
    off = ~np.eye(len(centres), dtype=bool)
    assert mae < 0.3 * np.abs(true[off] - np.median(true[off])).mean()


def test_wall_lowers_true_and_predicted_probability():
    centres = grid_centres(15)
    wall = [((7.0, -1.0), (8.0, 16.0))]  # a full-height wall over the column x in [7, 8]
    count = box_counter(wall)
    free = box_free_mask(centres, wall)
    radio = RadioModel()
    walled = CommunicationMap.build(centres, radio, count, free=free, seed=5)
    open_ = CommunicationMap.build(centres, radio, no_obstacles, free=free, seed=5)
    assert not np.any(walled.p[~free])
    assert not np.any(walled.p[:, ~free])

    # one pair straight across the wall, 5 m apart
    a, b = np.array([[5.5, 7.5]]), np.array([[10.5, 7.5]])
    assert count(a, b)[0] == 1
    assert radio.link_probability(a, b, count(a, b)) < radio.link_probability(a, b, 0) - 0.15
    assert walled.link_probability(a, b)[0, 0] < open_.link_probability(a, b)[0, 0] - 0.1

    # all pairs 3-8 m apart that cross the wall
    idx = np.flatnonzero(free)
    iu, ju = np.meshgrid(idx, idx, indexing="ij")
    iu, ju = iu.ravel(), ju.ravel()
    d = np.linalg.norm(centres[iu] - centres[ju], axis=1)
    crossing = (count(centres[iu], centres[ju]) == 1) & (d > 3) & (d < 8)
    assert crossing.sum() > 100
    true_walled = radio.probability_matrix(centres, count)
    true_open = radio.probability_matrix(centres, no_obstacles)
    gap_true = (true_open[iu, ju] - true_walled[iu, ju])[crossing].mean()
    gap_pred = (open_.p[iu, ju] - walled.p[iu, ju])[crossing].mean()
    log.info("wall gap: true %.3f, predicted %.3f", gap_true, gap_pred)
    assert gap_true > 0.2
    assert gap_pred > 0.5 * gap_true
    mae = walled.mean_absolute_error(true_walled)
    log.info("comm GP MAE with a wall: %.4f", mae)
    assert mae < 0.08


def test_link_probability_maps_positions_to_nearest_free_cells():
    centres = grid_centres(6)
    wall = [((2.0, 2.0), (3.0, 3.0))]
    free = box_free_mask(centres, wall)
    cmap = CommunicationMap.build(
        centres, RadioModel(), box_counter(wall), free=free, fit=False,
        hyper=Hyperparameters(0.4, 3.0, 0.1), seed=0,
    )
    pa = centres[[0, 7]] + np.array([[0.3, -0.2], [0.1, 0.4]])
    pb = centres[[20, 35, 3]] + 0.2
    got = cmap.link_probability(pa, pb)
    assert got.shape == (2, 3)
    np.testing.assert_array_equal(got, cmap.p[np.ix_([0, 7], [20, 35, 3])])
    # cell 14 ((2.5, 2.5)) is inside the box: a position there maps to a free neighbour
    nearest = cmap.nearest_cells([[2.5, 2.55]])
    assert free[nearest[0]]
    assert np.linalg.norm(centres[nearest[0]] - [2.5, 2.55]) == pytest.approx(1.0, abs=0.06)


def test_same_seed_same_map_and_seed_matters():
    centres = grid_centres(8)
    radio = RadioModel()
    one = CommunicationMap.build(centres, radio, no_obstacles, seed=3)
    clear_memory_cache()
    two = CommunicationMap.build(centres, radio, no_obstacles, seed=3)
    assert one is not two
    np.testing.assert_array_equal(one.p, two.p)
    three = CommunicationMap.build(centres, radio, no_obstacles, seed=4)
    assert not np.array_equal(one.p, three.p)


def test_memory_and_disk_cache_round_trip(tmp_path, monkeypatch):
    centres = grid_centres(9)
    radio = RadioModel()
    wall = [((4.0, 0.0), (5.0, 6.0))]
    count = box_counter(wall)
    free = box_free_mask(centres, wall)
    first = CommunicationMap.build(centres, radio, count, free=free, seed=11, cache_dir=tmp_path)
    files = list(tmp_path.glob("commmap-*.npz"))
    assert len(files) == 1

    def no_fit(*args, **kwargs):
        raise AssertionError("the cached build refitted")

    monkeypatch.setattr(comms, "fit_hyperparameters", no_fit)
    # in memory: the same object
    assert CommunicationMap.build(centres, radio, count, free=free, seed=11) is first
    # from disk after forgetting the memory cache
    clear_memory_cache()
    second = CommunicationMap.build(
        centres, radio, count, free=free, seed=11, cache_dir=tmp_path
    )
    assert second is not first
    np.testing.assert_array_equal(second.p, first.p)
    np.testing.assert_array_equal(second.targets, first.targets)
    np.testing.assert_array_equal(second.observations, first.observations)
    np.testing.assert_array_equal(second.free, first.free)
    assert second.hyper == first.hyper
    # a different obstacle layout is a different key: it must refit
    with pytest.raises(AssertionError, match="refitted"):
        CommunicationMap.build(
            centres, radio, no_obstacles, free=free, seed=11, cache_dir=tmp_path
        )
    # a different radio too
    with pytest.raises(AssertionError, match="refitted"):
        CommunicationMap.build(
            centres, RadioModel(wall_loss_db=9.0), count, free=free, seed=11, cache_dir=tmp_path
        )


def test_no_cache_without_seed(monkeypatch):
    centres = grid_centres(6)
    one = CommunicationMap.build(centres, RadioModel(), no_obstacles, seed=None)
    two = CommunicationMap.build(centres, RadioModel(), no_obstacles, seed=None)
    assert one is not two


def test_mean_absolute_error_by_hand():
    centres = grid_centres(4)
    cmap = CommunicationMap.build(
        centres, RadioModel(), no_obstacles, fit=False, hyper=Hyperparameters(0.4, 2.0, 0.1),
        seed=0,
    )
    true = np.full((16, 16), 0.5)
    off = ~np.eye(16, dtype=bool)
    assert cmap.mean_absolute_error(true) == pytest.approx(np.abs(cmap.p - 0.5)[off].mean())
    with pytest.raises(ValueError, match="shape"):
        cmap.mean_absolute_error(np.zeros((3, 3)))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"pilot_samples": 0}, "pilot_samples"),
        ({"pings": -1}, "pings"),
        ({"mean": "median"}, "mean"),
        ({"fit": False}, "needs hyper"),
        ({"free": np.zeros(16, dtype=bool)}, "at least 2 free cells"),
        ({"free": np.ones(5, dtype=bool)}, "free has shape"),
        ({"seed": 1.5}, "seed"),
        ({"fit_locations": 0}, "fit_locations"),
    ],
)
def test_build_validation(kwargs, match):
    with pytest.raises(ValueError, match=match):
        CommunicationMap.build(grid_centres(4), RadioModel(), no_obstacles, **kwargs)


def test_build_validation_of_inputs():
    with pytest.raises(ValueError, match=r"centres must have shape \(k, 2\)"):
        CommunicationMap.build(np.zeros((4, 3)), RadioModel(), no_obstacles)
    with pytest.raises(ValueError, match="RadioModel"):
        CommunicationMap.build(grid_centres(3), object(), no_obstacles)


def test_world_counter_drives_the_radio_like_the_analytic_one():
    """The mission passes World.count_obstacles; it agrees with the slab test off the edges."""
    from rmipp.sim.physics.world import Box, World

    boxes = (Box(centre=(5.0, 5.0), half_extents=(0.5, 3.0), height=2.0),)
    rects = [((4.5, 2.0), (5.5, 8.0))]
    pos = np.array([[1.0, 5.2], [9.0, 4.7], [2.0, 1.0], [8.0, 9.3], [1.5, 9.0], [8.5, 1.5]])
    radio = RadioModel()
    with World(boxes, size=(10.0, 10.0)) as world:
        from_world = radio.probability_matrix(pos, world.count_obstacles)
        graphs = radio.sample_graph(pos, world.count_obstacles, np.random.default_rng(0), rounds=3)
    np.testing.assert_allclose(from_world, radio.probability_matrix(pos, box_counter(rects)))
    assert from_world[0, 1] < radio.success_probability(8.0, 0)  # robots 0 and 1: one wall
    assert graphs.shape == (3, 6, 6)
