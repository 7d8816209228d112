"""MetricsTracker: rows per checkpoint, the 100-row moving average, eval rows with and without rigorous eval."""

from types import SimpleNamespace

import numpy as np
import pytest

from slm_lab.agent.metrics import MetricsTracker


class FakeEnv:
    def __init__(self):
        self.clock = SimpleNamespace(frame=0, wall_t=0.0, epi=0, t=0, opt_step=0)
        self.total_reward = np.nan


class FakeAlgorithm:
    def metrics(self) -> dict:
        return {"loss": 0.5, "lr": 0.01, "grad_norm": np.nan}


def log_returns(tracker, env, returns):
    for i, ret in enumerate(returns, 1):
        env.clock.frame, env.clock.wall_t, env.total_reward = 10 * i, float(i), ret
        tracker.add_row("train")


def test_total_reward_ma_averages_the_last_100_rows_and_skips_nan():
    env = FakeEnv()
    tracker = MetricsTracker(env, FakeAlgorithm())
    log_returns(tracker, env, [np.nan, *range(1, 102)])  # 102 rows: NaN (no episode finished yet), 1 ... 101
    df = tracker.df("train")
    assert df["total_reward_ma"].iloc[1] == 1.0  # the NaN is skipped
    assert df["total_reward_ma"].iloc[-1] == pytest.approx(np.mean(range(2, 102)))  # 51.5
    assert df["fps"].iloc[-1] == pytest.approx(10.0)  # 10 frames in 1 s since the last row


def test_without_a_separate_eval_the_eval_rows_are_the_train_rows():
    env = FakeEnv()
    tracker = MetricsTracker(env, FakeAlgorithm(), separate_eval=False)
    log_returns(tracker, env, [3.0, 5.0])
    assert tracker.df("eval").equals(tracker.df("train"))
    with pytest.raises(AssertionError):
        tracker.add_row("eval", total_reward=1.0)
    tracker.load_df("train", tracker.df("train").iloc[:1])  # a resume keeps them one list
    assert tracker.df("eval")["total_reward"].tolist() == [3.0]


def test_a_separate_eval_keeps_its_own_rows_and_returns():
    env = FakeEnv()
    tracker = MetricsTracker(env, FakeAlgorithm(), separate_eval=True)
    log_returns(tracker, env, [3.0, 5.0])
    tracker.add_row("eval", total_reward=1.0)
    tracker.add_row("eval", total_reward=2.0)
    assert tracker.df("eval")["total_reward_ma"].tolist() == [1.0, 1.5]
    assert tracker.df("train")["total_reward_ma"].tolist() == [3.0, 4.0]
