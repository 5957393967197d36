"""GP hyperparameter fit against scikit-learn, side by side at equal likelihood.

Data: a zero-mean SE GP with s_k = 2, l_k = 3 m, noise 0.05 at n uniform points of a 20 x 20 m
square (seeded). Both fits maximise the same likelihood (noise fixed at 0.05, the same bounds)
from a start at (1, 1) plus 5 random restarts; scikit-learn's GaussianProcessRegressor with
``n_restarts_optimizer=5``. Both are timed in this process as CPU time (``time.process_time``,
best of a few rounds, one BLAS thread), so that other jobs on the machine change the ratio less
than wall time would. Target (issue 32): >= 10x at 100-300 points, with a log likelihood equal to
or better than scikit-learn's (asserted). The mission-size group fits 22-150 readings with the
missions' 2 restarts.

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

NOISE = 0.05


def _data(n: int):
    rng = np.random.default_rng(0)
    x = rng.uniform(0.0, 20.0, size=(n, 2))
    k = se_kernel(x, None, 2.0, 3.0) + NOISE**2 * np.eye(n)
    y = np.linalg.cholesky(k) @ rng.standard_normal(n)
    return x, y


def _cpu_seconds(fn, rounds: int):
    best, out = np.inf, None
    for _ in range(rounds):
        start = time.process_time()
        out = fn()
        best = min(best, time.process_time() - start)
    return best, out


def _sklearn_fit(x, y, restarts: int):
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import RBF, WhiteKernel
    from sklearn.gaussian_process.kernels import ConstantKernel as C

    (slo, shi), (llo, lhi) = DEFAULT_BOUNDS["signal"], DEFAULT_BOUNDS["length"]
    kernel = C(1.0, (slo**2, shi**2)) * RBF(1.0, (llo, lhi)) + WhiteKernel(
        NOISE**2 - 1e-12, "fixed"
    )

    def fit():
        gpr = GaussianProcessRegressor(
            kernel, alpha=1e-12, n_restarts_optimizer=restarts, random_state=0
        )
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            gpr.fit(x, y)
        return gpr

    return fit


def _side_by_side(benchmark, n: int, restarts: int, rounds: int, sk_rounds: int) -> None:
    x, y = _data(n)
    initial = Hyperparameters(1.0, 1.0, NOISE)
    fit = benchmark.pedantic(
        fit_hyperparameters,
        args=(x, y),
        kwargs={"initial": initial, "restarts": restarts, "seed": 0},
        rounds=1,
    )
    ours, fit = _cpu_seconds(
        lambda: fit_hyperparameters(x, y, initial=initial, restarts=restarts, seed=0), rounds)
    theirs, gpr = _cpu_seconds(_sklearn_fit(x, y, restarts), sk_rounds)
    sk_lml = float(gpr.log_marginal_likelihood_value_)
    assert fit.log_likelihood >= sk_lml - 1e-6
    assert fit.log_likelihood == pytest.approx(log_marginal_likelihood(x, y, fit.hyper), abs=1e-9)
    ratio = theirs / ours
    benchmark.extra_info.update(
        n=n, restarts=restarts, cpu_ms=round(ours * 1e3, 2), sklearn_cpu_ms=round(theirs * 1e3, 1),
        ratio=round(ratio, 1), lml=fit.log_likelihood, sklearn_lml=sk_lml,
        hyper=repr(fit.hyper), sklearn_kernel=str(gpr.kernel_),
    )
    print(
        f"\nfit {n} points, {restarts} restarts: ours {ours * 1e3:.1f} ms CPU"
        f" (lml {fit.log_likelihood:.6f}), scikit-learn {theirs * 1e3:.1f} ms CPU"
        f" (lml {sk_lml:.6f}): {ratio:.1f}x"
    )


@pytest.mark.parametrize(("n", "rounds", "sk_rounds"), [(100, 9, 3), (300, 5, 2), (600, 3, 1)])
def test_fit_vs_sklearn(benchmark, n, rounds, sk_rounds):
    _side_by_side(benchmark, n, 5, rounds, sk_rounds)


@pytest.mark.parametrize("n", [22, 50, 150])
def test_mission_size_fit_vs_sklearn(benchmark, n):
    _side_by_side(benchmark, n, 2, 9, 3)


def test_lml_and_hessian_300(benchmark):
    x, y = _data(300)
    benchmark(log_marginal_likelihood, x, y, Hyperparameters(1.5, 2.5, NOISE), hessian=True,
              fit_noise=False)
