"""Interval estimates of slm_lab/lib/stats.py against hand-computed values."""

import math

import numpy as np
import pytest

from slm_lab.lib import stats


def test_iqm_drops_a_quarter_at_each_end():
    assert stats.iqm([4, 1, 3, 2]) == 2.5  # middle two of 1..4
    # sorted [-50, 1, 2, 3, 4, 7, 8, 100]: two dropped at each end, mean of [2, 3, 4, 7]
    assert stats.iqm([100, 1, 2, 3, 4, 7, 8, -50]) == 4.0
    # n = 5: floor(5/4) = 1 dropped at each end, mean of [2, 3, 4]
    assert stats.iqm([5, 1, 4, 2, 3]) == 3.0
    assert stats.iqm([1, 3]) == 2.0  # fewer than four: the plain mean
    assert stats.iqm([7.0]) == 7.0


def test_iqm_leaves_out_undefined_scores():
    assert stats.iqm([1, np.nan, 3]) == 2.0
    assert math.isnan(stats.iqm([np.nan, np.nan]))
    assert math.isnan(stats.iqm([]))


def test_bootstrap_interval_of_the_iqm_matches_the_exact_bootstrap():
    # scores [0, 0, 0, 10]: a resample has K tens, K ~ Binomial(4, 1/4), and IQM 0 (K ≤ 1),
    # 5 (K = 2) or 10 (K ≥ 3). P(IQM = 0) = (81 + 108)/256 = 0.738, P(IQM ≤ 5) = 243/256 = 0.949:
    # the 2.5 % quantile is 0, the 97.5 % one 10; the 10 % and 90 % quantiles are 0 and 5
    scores = [0, 0, 0, 10]
    assert stats.bootstrap_interval([scores], reps=10_000, seed=1) == (0.0, 10.0)
    assert stats.bootstrap_interval([scores], confidence=0.8, reps=10_000, seed=1) == (0.0, 5.0)
    assert stats.iqm_interval(scores, reps=10_000, seed=1) == (0.0, 0.0, 10.0)


def test_bootstrap_interval_is_fixed_by_its_seed():
    scores = [3.1, 4.7, 1.2, 9.9, 5.5]
    first = stats.bootstrap_interval([scores], seed=7)
    assert stats.bootstrap_interval([scores], seed=7) == first
    assert first[0] < stats.iqm(scores) < first[1]


def test_bootstrap_interval_of_the_mean_of_two_values():
    # the mean of two draws from {0, 1} is 0, 0.5 or 1 with chances 1/4, 1/2, 1/4: the 30 %
    # and 70 % quantiles are both 0.5, the 2.5 % and 97.5 % ones 0 and 1
    def mean(samples):
        return np.concatenate(samples, axis=-1).mean(axis=-1)

    assert stats.bootstrap_interval([[0, 1]], mean, confidence=0.4, reps=10_000) == (0.5, 0.5)
    assert stats.bootstrap_interval([[0, 1]], mean, reps=10_000) == (0.0, 1.0)


def test_bootstrap_interval_is_stratified():
    # each task's runs are resampled within the task: constant tasks give a point interval,
    # however different the tasks are (an unstratified bootstrap would mix them): every resample
    # is [1, 1, 1, 9, 9], whose IQM drops one at each end: mean of [1, 1, 9] = 11/3
    assert stats.bootstrap_interval([[1, 1, 1], [9, 9]]) == (pytest.approx(11 / 3), pytest.approx(11 / 3))


def test_bootstrap_interval_needs_two_runs():
    assert all(math.isnan(v) for v in stats.bootstrap_interval([[5.0]]))
    assert all(math.isnan(v) for v in stats.bootstrap_interval([[5.0, np.nan]]))
    value, low, high = stats.iqm_interval([5.0])
    assert value == 5.0 and math.isnan(low) and math.isnan(high)


def test_probability_of_improvement_counts_pairs():
    # X [1,2,3] vs Y [2,2]: pairs won 0,0 (1<2), 0.5,0.5 (ties), 1,1 (3>2) → 3/6
    assert stats.probability_of_improvement([[1, 2, 3]], [[2, 2]]) == 0.5
    # X [3,4] vs Y [1,2,3]: 3 beats 1 and 2, ties 3; 4 beats all → 5.5/6
    assert stats.probability_of_improvement([[3, 4]], [[1, 2, 3]]) == pytest.approx(11 / 12)
    # two tasks: the mean of the two above
    assert stats.probability_of_improvement([[1, 2, 3], [3, 4]], [[2, 2], [1, 2, 3]]) == pytest.approx(17 / 24)
    assert stats.probability_of_improvement([[1, 2]], [[1, 2]]) == 0.5  # a run against itself


def test_improvement_interval():
    # every run of X above every run of Y: every resample says 1
    assert stats.improvement_interval([[5, 6, 7]], [[1, 2]]) == (1.0, 1.0, 1.0)
    # X [0, 1] vs Y [0.5, 0.5]: P = 1/2; a resample of X is {0,0}, {0,1} or {1,1} (1/4, 1/2, 1/4)
    # → P 0, 1/2, 1: the 95 % interval is [0, 1]
    assert stats.improvement_interval([[0, 1]], [[0.5, 0.5]], reps=10_000) == (0.5, 0.0, 1.0)
    point, low, high = stats.improvement_interval([[3.0]], [[1.0, 2.0]])
    assert point == 1.0 and math.isnan(low) and math.isnan(high)


def test_performance_profile():
    fraction, low, high = stats.performance_profile([[1, 2, 3, 4]], [0, 2, 4])
    np.testing.assert_allclose(fraction, [1.0, 0.5, 0.0])  # above 0: all; above 2: 3 and 4; above 4: none
    # below every score, every resample is above; at or past the maximum, none is
    assert (low[0], high[0], low[2], high[2]) == (1.0, 1.0, 0.0, 0.0)
    assert low[1] < 0.5 < high[1]
    # two tasks: the mean of their fractions
    fraction, _, _ = stats.performance_profile([[1, 2], [10, 20]], [1.5])
    np.testing.assert_allclose(fraction, [(0.5 + 1.0) / 2])
