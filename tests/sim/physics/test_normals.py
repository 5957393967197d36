"""Tests for sim.physics.normals: block draws equal one-at-a-time draws, and sync rewinds."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmipp.sim.physics.normals import BufferedNormals


@pytest.mark.parametrize("seed", [0, 1, 12345])
@pytest.mark.parametrize("size", [1, 2, 5, 7])
def test_block_draw_equals_successive_small_draws(seed: int, size: int) -> None:
    # 20,000 values reach the ziggurat's rare slow paths (wedges and tail) many times
    k = 20_000 - 20_000 % size
    block = np.random.default_rng(seed).standard_normal(k)
    rng = np.random.default_rng(seed)
    small = np.concatenate([rng.standard_normal(size) for _ in range(k // size)])
    assert block.tobytes() == small.tobytes()
    assert np.any(np.abs(block) > 3.5)  # the tail was sampled


def _reference(seed: int, counts: list[int]) -> tuple[list[float], dict]:
    rng = np.random.default_rng(seed)
    values = [v for c in counts for v in rng.standard_normal(c).tolist()]
    return values, rng.bit_generator.state


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    counts=st.lists(st.sampled_from([1, 2, 5]), min_size=0, max_size=60),
    block=st.integers(5, 23),
)
def test_buffered_draws_and_sync_match_unbuffered(seed: int, counts: list[int], block: int) -> None:
    expected, state = _reference(seed, counts)
    rng = np.random.default_rng(seed)
    buf = BufferedNormals(rng, block)
    values: list[float] = []
    data: list[float] = []
    k = 0
    for c in counts:  # the consumption pattern of the team driver
        if k + c > len(data):
            data = buf.refill(k).tolist()
            k = 0
        values += data[k : k + c]
        k += c
    buf.sync(k)
    assert values == expected
    assert rng.bit_generator.state == state
    # the stream goes on as if it had never been buffered
    ref = np.random.default_rng(seed)
    for c in counts:
        ref.standard_normal(c)
    assert rng.standard_normal(3).tolist() == ref.standard_normal(3).tolist()


def test_sync_without_a_block_is_a_no_op_and_twice_is_harmless() -> None:
    rng = np.random.default_rng(3)
    state = rng.bit_generator.state
    buf = BufferedNormals(rng, 8)
    buf.sync(0)
    assert rng.bit_generator.state == state
    buf.refill(0)
    buf.sync(8)
    after = rng.bit_generator.state
    buf.sync(5)  # no block any more: nothing happens
    assert rng.bit_generator.state == after
    np.random.default_rng(3).standard_normal(8)
    ref = np.random.default_rng(3)
    ref.standard_normal(8)
    assert after == ref.bit_generator.state


@pytest.mark.parametrize("block", [0, -1, 2.5])
def test_bad_block_raises(block: object) -> None:
    with pytest.raises(ValueError, match="block"):
        BufferedNormals(np.random.default_rng(0), block)  # type: ignore[arg-type]


def test_bad_rng_and_used_raise() -> None:
    with pytest.raises(ValueError, match="Generator"):
        BufferedNormals(np.random.RandomState(0))  # type: ignore[arg-type]
    buf = BufferedNormals(np.random.default_rng(0), 4)
    buf.refill(0)
    with pytest.raises(ValueError, match="used"):
        buf.sync(5)
