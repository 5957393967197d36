"""Prior covariance of the mission's planner as the world grows (625 .. 2,500 locations).

* the per-robot prior covariance from the grid's cached squared distances
  (:func:`rmipp.planning.gp.se_kernel_from_sqdist`, what the mission does since the distances
  are cached per world) against rebuilding it with :func:`rmipp.planning.gp.se_kernel` (what
  it did before: the distance matrix was recomputed 21 times a paper_n4_f1 mission);
* :func:`rmipp.planning.information.information_gains` for one robot, the O(N^3) step of
  planning (Krause et al. 2008), at 625 and 2,500 locations.

Compare the two rows of one run as a ratio: the machine is shared and absolute times vary.
Run: ``.venv/bin/python -m pytest benchmarks/bench_scaling.py --benchmark-enable
-p no:cacheprovider -s``.
"""

from __future__ import annotations

import numpy as np
import pytest

from rmipp.planning.gp import se_kernel, se_kernel_from_sqdist, squared_distances
from rmipp.planning.grid import Grid
from rmipp.planning.information import information_gains


def _centres(side: int) -> np.ndarray:
    return Grid(side, side, 1.0).centres


@pytest.mark.parametrize("side", [25, 50])
def test_covariance_from_cached_distances(benchmark, side):
    c = _centres(side)
    d2 = squared_distances(c)
    cov = benchmark(se_kernel_from_sqdist, d2, 1.2, 3.0)
    assert np.array_equal(cov, se_kernel(c, c, 1.2, 3.0))


@pytest.mark.parametrize("side", [25, 50])
def test_covariance_rebuilt(benchmark, side):
    c = _centres(side)
    benchmark(se_kernel, c, c, 1.2, 3.0)


@pytest.mark.parametrize("side", [25, 50])
def test_information_gains_one_robot(benchmark, side):
    c = _centres(side)
    cov = se_kernel(c, c, 1.0, 3.0)
    cov[np.diag_indices_from(cov)] += 0.05**2
    area = np.flatnonzero(c[:, 0] < side / 3)
    sensed = np.arange(0, len(c), 7)
    gains = benchmark.pedantic(
        information_gains, args=(cov,), kwargs={"candidates": area, "sensed": sensed},
        rounds=1, iterations=1,
    )
    assert np.isfinite(gains[area]).any()
