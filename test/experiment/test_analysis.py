"""Metric formulas of slm_lab/experiment/analysis.py against hand-computed numbers."""

import json
import math

import numpy as np
import pandas as pd
import pytest

from slm_lab.experiment import analysis
from slm_lab.experiment.analysis import (
    calc_consistency, calc_efficiency, calc_session_metrics, calc_stability, calc_strength,
    calc_trial_metrics,
)

STRENGTHS = [1.0, 3.0, 2.0, 4.0]
FRAMES = [100, 200, 300, 400]
RANDOM_RETURN = -1.0


def make_eval_df(returns, frames=FRAMES, opt_steps=(0, 10, 20, 30)) -> pd.DataFrame:
    """A session's eval dataframe with a leading checkpoint at frame 0 before any episode ended."""
    n = len(returns)
    rewards = [np.nan, *returns]
    df = pd.DataFrame({col: np.full(n + 1, np.nan) for col in analysis.COLUMNS})
    df["frame"] = [0, *frames[:n]]
    df["opt_step"] = [0, *opt_steps[:n]]
    df["total_reward"] = rewards
    df["total_reward_ma"] = pd.Series(rewards).expanding().mean()
    return df


def test_columns_match_design():
    assert analysis.COLUMNS == ["epi", "t", "wall_t", "opt_step", "frame", "fps", "total_reward",
                                "total_reward_ma", "loss", "lr", "explore_var", "entropy_coef",
                                "entropy", "grad_norm"]


def test_strength():
    # returns [0, 2, 1, 3] minus random -1
    np.testing.assert_allclose(calc_strength([0, 2, 1, 3], RANDOM_RETURN), STRENGTHS)


def test_sample_efficiency():
    # (1/100 + 3/200 + 2/300 + 4/400) / (1+3+2+4) = (1/24) / 10 = 1/240
    assert calc_efficiency(STRENGTHS, FRAMES) == pytest.approx(1 / 240)


def test_training_efficiency_skips_t0_in_numerator():
    # opt_steps [0, 10, 20, 30]: (3/10 + 2/20 + 4/30) / 10 = (8/15) / 10 = 4/75
    assert calc_efficiency(STRENGTHS, [0, 10, 20, 30]) == pytest.approx(4 / 75)


def test_stability():
    # diffs [2, -1, 2] -> drops [0, -1, 0], sum -1; denominator 1+3+2 (checkpoints with a
    # successor) = 6; 1 - |-1/6| = 5/6
    assert calc_stability(STRENGTHS) == pytest.approx(5 / 6)
    assert calc_stability([1.0, 2.0, 3.0]) == 1.0  # never drops


def test_consistency_two_sessions():
    # sessions [1,3,2,4] and [3,3,4,6]: means [2,3,3,5], sum 13; sample std of a pair is
    # |a-b|/sqrt(2): [2,0,2,2]/sqrt(2), sum 6/sqrt(2) = 3 sqrt(2); 1 - 2*3 sqrt(2)/13
    assert calc_consistency([STRENGTHS, [3, 3, 4, 6]]) == pytest.approx(1 - 6 * math.sqrt(2) / 13)
    assert calc_consistency([STRENGTHS, STRENGTHS]) == 1.0


def test_consistency_truncates_to_shortest():
    # [1,3,2] vs [3,3,4]: means [2,3,3] sum 8, stds [sqrt2, 0, sqrt2]; 1 - 2*2 sqrt2/8
    assert calc_consistency([STRENGTHS, [3, 3, 4]]) == pytest.approx(1 - math.sqrt(2) / 2)


@pytest.mark.parametrize("value", [
    calc_efficiency([1.0, -1.0], [1, 2]),        # Σ strength = 0
    calc_efficiency([], []),
    calc_stability([1.0, -1.0, 5.0]),            # Σ strength over i<N = 0
    calc_stability([3.0]),                       # no successor
    calc_stability([]),
    calc_consistency([[1.0, -1.0], [-1.0, 1.0]]),  # Σ mean = 0
    calc_consistency([STRENGTHS]),               # one session: no spread
    calc_consistency([[], STRENGTHS]),
])
def test_undefined_metrics_are_nan(value):
    assert isinstance(value, float) and math.isnan(value)


def test_session_metrics_drop_early_nan_rows():
    df = make_eval_df([0.0, 2.0, 1.0, 3.0])  # strengths [1,3,2,4] after the nan row at frame 0
    m = calc_session_metrics(df, RANDOM_RETURN)
    assert list(m) == analysis.SESSION_METRICS
    assert m == pytest.approx({
        "frame": 400, "total_reward_ma": 1.5, "final_return": 3.0,
        "strength": 2.5, "max_strength": 4.0, "final_strength": 4.0,
        "sample_efficiency": 1 / 240, "training_efficiency": 4 / 75, "stability": 5 / 6,
    })
    assert all(type(v) is float for v in m.values())


def test_session_metrics_without_any_return():
    df = make_eval_df([np.nan, np.nan])
    m = calc_session_metrics(df, RANDOM_RETURN)
    assert m["frame"] == 200
    assert all(math.isnan(m[k]) for k in analysis.SESSION_METRICS if k != "frame")


def test_trial_metrics_two_sessions():
    dfs = [make_eval_df([0.0, 2.0, 1.0, 3.0]), make_eval_df([2.0, 2.0, 3.0, 5.0])]
    sessions = [calc_session_metrics(df, RANDOM_RETURN) for df in dfs]
    # session B: strengths [3,3,4,6]: mean 4, final 6, efficiency (3/100+3/200+4/300+6/400)/16
    # = (11/150)/16, stability 1 (never drops), final return 5, total_reward_ma mean(2,2,3,5) = 3
    t = calc_trial_metrics(sessions, dfs)
    assert list(t)[:len(analysis.TRIAL_METRICS)] == analysis.TRIAL_METRICS
    means = {k: t[k] for k in analysis.TRIAL_METRICS}
    assert means == pytest.approx({
        "frame": 400, "total_reward_ma": (1.5 + 3) / 2, "final_return": (3 + 5) / 2,
        "strength": (2.5 + 4) / 2, "max_strength": (4 + 6) / 2, "final_strength": (4 + 6) / 2,
        "sample_efficiency": (1 / 240 + 11 / 150 / 16) / 2,
        "training_efficiency": (4 / 75 + (3 / 10 + 4 / 20 + 6 / 30) / 16) / 2,
        "stability": (5 / 6 + 1) / 2,
        "consistency": 1 - 6 * math.sqrt(2) / 13,
        "num_sessions": 2,
    })
    # two sessions a, b: the IQM drops nothing (floor(2/4) = 0), so it is the mean; a resample
    # is (a, a), (a, b) or (b, b), each with chance ≥ 1/4, so the 95% interval is [min, max]
    for key in analysis.INTERVAL_METRICS:
        a, b = sessions[0][key], sessions[1][key]
        assert (t[f"{key}_iqm"], t[f"{key}_ci_low"], t[f"{key}_ci_high"]) == pytest.approx(
            ((a + b) / 2, min(a, b), max(a, b))), key


def test_trial_interval_with_four_sessions():
    # strengths of four flat sessions 1, 2, 3, 10: mean 4, IQM (2 + 3) / 2 = 2.5, the outlier
    # session dropped; the interval spans it
    dfs = [make_eval_df([x + RANDOM_RETURN] * 4) for x in (1.0, 2.0, 3.0, 10.0)]
    t = calc_trial_metrics([calc_session_metrics(df, RANDOM_RETURN) for df in dfs], dfs)
    assert (t["strength"], t["strength_iqm"]) == pytest.approx((4.0, 2.5))
    assert t["strength_ci_low"] < 2.5 < t["strength_ci_high"]
    assert (t["strength_ci_low"], t["strength_ci_high"]) == (1.0, 10.0)


def test_one_session_has_no_interval_and_notes_say_why():
    df = make_eval_df([-2.0, -2.0, -2.0])  # flat below the random baseline (-1)
    t = calc_trial_metrics([calc_session_metrics(df, RANDOM_RETURN)], [df])
    assert t["strength_iqm"] == t["strength"] == -1.0
    assert math.isnan(t["strength_ci_low"]) and math.isnan(t["strength_ci_high"])
    assert t["stability"] == 1.0  # no drop: the number alone would read as perfectly stable
    notes = analysis.metric_notes(t)
    assert set(notes) == {"consistency", "stability"} and "one session" in notes["consistency"]
    headline, *rest = analysis.format_summary(t, ["strength", "stability", "consistency"])
    assert headline == "strength -1, stability 1*, consistency –*"
    assert rest == [f"* stability: {notes['stability']}", f"* consistency: {notes['consistency']}"]
    # the same metrics read back from their JSON file, where the nan bounds are null
    read_back = json.loads(json.dumps({k: None if isinstance(v, float) and math.isnan(v) else v for k, v in t.items()}))
    assert analysis.format_summary(read_back, ["strength", "stability", "consistency"]) == [headline, *rest]


def test_summary_of_a_learning_trial_shows_intervals_and_no_notes():
    dfs = [make_eval_df([0.0, 2.0, 1.0, 3.0]), make_eval_df([2.0, 2.0, 3.0, 5.0])]
    t = calc_trial_metrics([calc_session_metrics(df, RANDOM_RETURN) for df in dfs], dfs)
    assert analysis.metric_notes(t) == {}
    headline, intervals = analysis.format_summary(t, ["strength", "consistency"])
    assert headline == f"strength 3.25, consistency {1 - 6 * math.sqrt(2) / 13:.4g}"
    assert intervals == "IQM over 2 sessions [95% bootstrap CI]: strength 3.25 [2.5, 4]"


def test_stability_note_for_a_flat_curve_above_random():
    dfs = [make_eval_df([5.0] * 4), make_eval_df([6.0] * 4)]
    t = calc_trial_metrics([calc_session_metrics(df, RANDOM_RETURN) for df in dfs], dfs)
    assert list(analysis.metric_notes(t)) == ["stability"]


def test_trial_means_skip_nan_sessions():
    dfs = [make_eval_df([0.0, 2.0, 1.0, 3.0]), make_eval_df([np.nan, np.nan, np.nan, np.nan])]
    sessions = [calc_session_metrics(df, RANDOM_RETURN) for df in dfs]
    t = calc_trial_metrics(sessions, dfs)
    assert t["strength"] == pytest.approx(2.5)
    assert math.isnan(t["consistency"])  # the second session has no strength series


def test_trial_metrics_reject_mismatched_inputs():
    with pytest.raises(ValueError):
        calc_trial_metrics([], [])
    with pytest.raises(ValueError):
        calc_trial_metrics([calc_session_metrics(make_eval_df([1.0]), 0.0)], [])


def test_global_agent_df_merges_hogwild_workers_checkpoint_by_checkpoint():
    w0 = make_eval_df([1.0, float("nan"), 3.0], frames=[10, 20, 30], opt_steps=(1, 2, 3))
    w1 = make_eval_df([3.0, 5.0, 7.0, 9.0], frames=[10, 20, 30, 40], opt_steps=(4, 5, 6, 7))
    w0["wall_t"], w1["wall_t"] = [0.0, 1.0, 2.0, 9.0], [0.0, 2.0, 3.0, 4.0, 5.0]
    df = analysis.global_agent_df([w0, w1])
    assert df["frame"].tolist() == [0, 20, 40, 60]  # the shortest worker's 4 checkpoints, frames added
    assert df["opt_step"].tolist() == [0, 5, 7, 9]
    assert df["wall_t"].tolist() == [0.0, 2.0, 3.0, 9.0]
    np.testing.assert_array_equal(df["total_reward"], [np.nan, 2.0, 5.0, 5.0])  # nan-skipping means
    np.testing.assert_array_equal(df["total_reward_ma"], [np.nan, 2.0, 3.5, 4.0])


def test_global_trial_metrics_are_the_global_curves_with_consistency_over_workers():
    w0 = make_eval_df([0.0, 2.0, 1.0, 3.0])
    w1 = make_eval_df([2.0, 4.0, 3.0, 5.0])
    global_df = analysis.global_agent_df([w0, w1])
    metrics = analysis.calc_global_trial_metrics(global_df, [w0, w1], RANDOM_RETURN)
    assert metrics["frame"] == 800 and metrics["num_sessions"] == 2
    assert metrics["strength"] == pytest.approx(np.mean([2, 4, 3, 5]))  # global returns 1, 3, 2, 4
    assert metrics["final_return"] == 4.0
    # strengths per checkpoint: w0 1,3,2,4; w1 3,5,4,6 → sample std √2 each, means 2,4,3,5 sum 14
    assert metrics["consistency"] == pytest.approx(1 - 2 * 4 * math.sqrt(2) / 14)
