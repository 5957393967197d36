"""GP hyperparameter fit on 300 points, against scikit-learn on the same data.

Data: a zero-mean SE GP with s_k = 2, l_k = 3 m, noise 0.05 on a 20 x 20 m square (seeded).
Both fits maximise the same likelihood (noise fixed at 0.05, same bounds) with 3 random
restarts besides the first start. Target: under 100 ms, with a log likelihood equal to or
better than scikit-learn's; the ratio of the two fit times and both log likelihoods are
recorded in ``extra_info`` and printed.

Run: ``.venv/bin/python -m pytest benchmarks/bench_gp.py --benchmark-enable -p no:cacheprovider
-s``.
"""

from __future__ import annotations

import time
import warnings

import numpy as np
import pytest

from rmipp.planning.gp import (
    DEFAULT_BOUNDS,
    Hyperparameters,
    fit_hyperparameters,
    log_marginal_likelihood,
    se_kernel,
)

N = 300
NOISE = 0.05
RESTARTS = 3


@pytest.fixture(scope="module")
def data():
    rng = np.random.default_rng(0)
    x = rng.uniform(0.0, 20.0, size=(N, 2))
    k = se_kernel(x, None, 2.0, 3.0) + NOISE**2 * np.eye(N)
    y = np.linalg.cholesky(k) @ rng.standard_normal(N)
    return x, y


def _sklearn_fit(x, y):
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import RBF, WhiteKernel
    from sklearn.gaussian_process.kernels import ConstantKernel as C

    (slo, shi), (llo, lhi) = DEFAULT_BOUNDS["signal"], DEFAULT_BOUNDS["length"]
    kernel = C(1.0, (slo**2, shi**2)) * RBF(1.0, (llo, lhi)) + WhiteKernel(
        NOISE**2 - 1e-12, "fixed"
    )
    gpr = GaussianProcessRegressor(
        kernel, alpha=1e-12, n_restarts_optimizer=RESTARTS, random_state=0
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        start = time.perf_counter()
        gpr.fit(x, y)
        seconds = time.perf_counter() - start
    return gpr, seconds


def test_lml_and_gradient_300(benchmark, data):
    x, y = data
    benchmark(log_marginal_likelihood, x, y, Hyperparameters(1.5, 2.5, NOISE), gradient=True)


def test_fit_300_vs_sklearn(benchmark, data):
    x, y = data
    initial = Hyperparameters(1.0, 1.0, NOISE)
    fit = benchmark.pedantic(
        fit_hyperparameters,
        args=(x, y),
        kwargs={"initial": initial, "restarts": RESTARTS, "seed": 0},
        rounds=5,
    )
    gpr, sk_seconds = _sklearn_fit(x, y)
    ours = benchmark.stats.stats.min
    sk_lml = float(gpr.log_marginal_likelihood_value_)
    assert fit.log_likelihood >= sk_lml - 1e-6
    benchmark.extra_info.update(
        target_ms=100, lml=fit.log_likelihood, sklearn_lml=sk_lml,
        sklearn_ms=round(sk_seconds * 1e3, 1), ratio=round(sk_seconds / ours, 1),
        hyper=repr(fit.hyper), sklearn_kernel=str(gpr.kernel_),
    )
    print(
        f"\nfit {N} points, {RESTARTS} restarts: ours {ours * 1e3:.0f} ms"
        f" (lml {fit.log_likelihood:.6f}, {fit.hyper}),"
        f" scikit-learn {sk_seconds * 1e3:.0f} ms (lml {sk_lml:.6f}, {gpr.kernel_}),"
        f" {sk_seconds / ours:.1f}x faster"
    )
