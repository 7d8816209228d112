"""Graphs of slm_lab/lib/plot.py: PNG files written atomically, robust to nan columns."""

import math

import numpy as np
import pandas as pd
import pytest

from slm_lab.experiment.analysis import COLUMNS
from slm_lab.lib import plot

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def session_df(n: int = 6, scale: float = 1.0) -> pd.DataFrame:
    df = pd.DataFrame({col: np.linspace(0, scale, n) for col in COLUMNS})
    df["frame"] = np.arange(n) * 100
    df.loc[0, ["total_reward", "total_reward_ma"]] = np.nan  # no finished episode yet
    return df


def assert_png(path):
    data = path.read_bytes()
    assert len(data) > 1000 and data.startswith(PNG_MAGIC)
    assert [p.name for p in path.parent.iterdir()] == [path.name]  # no temp file left


def test_plot_session(tmp_path):
    path = tmp_path / "session.png"
    plot.plot_session(session_df(), path, "ppo cartpole t0 s0")
    assert_png(path)


def test_plot_session_all_nan_columns(tmp_path):
    df = session_df()
    df[["total_reward", "total_reward_ma", "loss", "explore_var", "entropy"]] = np.nan
    path = tmp_path / "session.png"
    plot.plot_session(df.drop(columns=["entropy_coef"]), path, "nothing yet")
    assert_png(path)


def test_plot_trial(tmp_path):
    path = tmp_path / "trial.png"
    plot.plot_trial([session_df(), session_df(scale=2.0)], path, "ppo cartpole t0")
    assert_png(path)


def test_plot_trial_single_session(tmp_path):
    path = tmp_path / "trial.png"
    plot.plot_trial([session_df()], path, "one session")
    assert_png(path)


def test_trial_curve_interpolates_onto_shortest_grid():
    a = pd.DataFrame({"frame": [0, 100, 200], "total_reward_ma": [0.0, 2.0, 4.0]})
    b = pd.DataFrame({"frame": [0, 50, 100, 150], "total_reward_ma": [2.0, 2.0, 2.0, 2.0]})
    curve = plot.trial_curve([a, b])
    # b ends first: grid [0,50,100,150]; a interpolated to [0,1,2,3]; mean of (a, b) and the
    # sample std of a pair, |a-b|/sqrt(2)
    np.testing.assert_allclose(curve["frame"], [0, 50, 100, 150])
    np.testing.assert_allclose(curve["total_reward_ma"], [1.0, 1.5, 2.0, 2.5])
    np.testing.assert_allclose(curve["total_reward_ma_std"], np.array([2, 1, 0, 1]) / math.sqrt(2))


def test_trial_curve_missing_outside_session_range():
    a = pd.DataFrame({"frame": [0, 100, 200], "total_reward_ma": [np.nan, 2.0, 4.0]})
    b = pd.DataFrame({"frame": [0, 100, 200], "total_reward_ma": [1.0, 1.0, 1.0]})
    curve = plot.trial_curve([a, b])
    # at frame 0 only b has a value
    np.testing.assert_allclose(curve["total_reward_ma"], [1.0, 1.5, 2.5])
    assert math.isnan(curve["total_reward_ma_std"][0])


def test_plot_multi_trial(tmp_path):
    path = tmp_path / "experiment.png"
    curves = {"t0": plot.trial_curve([session_df(), session_df(scale=2.0)]), "t1": session_df(scale=3.0)}
    plot.plot_multi_trial(curves, path, "experiment")
    assert_png(path)


def test_plot_trial_needs_sessions(tmp_path):
    with pytest.raises(ValueError):
        plot.plot_trial([], tmp_path / "x.png", "none")
