"""Map scores against independent references: scipy's normal density, numpy's direct forms."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.stats import norm

from rmipp.planning.scores import VARIANCE_FLOOR, map_scores


def test_scores_equal_the_reference_forms():
    rng = np.random.default_rng(3)
    truth = rng.normal(size=200)
    mean = truth + rng.normal(scale=0.3, size=200)
    var = rng.uniform(0.05, 1.0, size=200)
    s = map_scores(mean, var, truth)
    assert s.mae == pytest.approx(np.mean(np.abs(mean - truth)), rel=1e-14)
    assert s.rmse == pytest.approx(math.sqrt(np.mean((mean - truth) ** 2)), rel=1e-14)
    assert s.smse == pytest.approx(np.mean((mean - truth) ** 2) / np.var(truth), rel=1e-14)
    reference = -np.mean(norm.logpdf(truth, loc=mean, scale=np.sqrt(var)))
    assert s.nlpd == pytest.approx(reference, rel=1e-12)


def test_smse_is_one_for_the_truths_mean_and_zero_for_the_truth():
    truth = np.linspace(-2, 3, 50)
    assert map_scores(np.full(50, truth.mean()), np.ones(50), truth).smse == pytest.approx(1.0)
    assert map_scores(truth, np.ones(50), truth).smse == 0.0


def test_certain_but_wrong_is_finite_and_bad():
    truth = np.zeros(4)
    s = map_scores(np.ones(4), np.zeros(4), truth)
    assert math.isfinite(s.nlpd)
    assert s.nlpd == pytest.approx(0.5 * math.log(2 * math.pi * VARIANCE_FLOOR)
                                   + 1 / (2 * VARIANCE_FLOOR))


def test_as_dict_suffixes_every_name():
    s = map_scores([0.0, 1.0], [1.0, 1.0], [0.0, 0.0])
    assert set(s.as_dict("_fused")) == {"mae_fused", "rmse_fused", "smse_fused", "nlpd_fused"}


@pytest.mark.parametrize(
    ("mean", "var", "truth", "match"),
    [([0.0], [1.0, 1.0], [0.0], "one shape"), ([], [], [], "zero locations"),
     ([np.nan], [1.0], [0.0], "mean holds non-finite"), ([0.0], [-1.0], [0.0], "non-negative")],
)
def test_bad_input_names_the_problem(mean, var, truth, match):
    with pytest.raises(ValueError, match=match):
        map_scores(mean, var, truth)


finite = st.floats(-1e3, 1e3, allow_nan=False)


@given(arrays(float, 20, elements=finite), arrays(float, 20, elements=finite),
       st.floats(0.01, 10.0))
def test_laws(truth, mean, v):
    s = map_scores(mean, np.full(20, v), truth)
    assert 0.0 <= s.mae <= s.rmse + 1e-9 * (1 + s.rmse)  # mean |e| <= sqrt(mean e^2)
    assert s.smse >= 0.0
    # NLPD is minimised over a constant variance at var = MSE (when the MSE is not tiny)
    mse = s.rmse**2
    if mse > 0.01:
        at_mse = map_scores(mean, np.full(20, mse), truth).nlpd
        assert at_mse <= s.nlpd + 1e-9 * (1 + abs(s.nlpd))
