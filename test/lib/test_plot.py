"""Graphs of slm_lab/lib/plot.py and plot_search.py: titles, axes, panels and reference lines
read back from the figure objects; PNG files written atomically, robust to nan columns."""

import math

import numpy as np
import pandas as pd
import pytest

from slm_lab.experiment.analysis import COLUMNS
from slm_lab.lib import plot, plot_search

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
INFO = plot.GraphInfo(name="ppo_cartpole_t0", algorithm="PPO", env="CartPole-v1", max_frame=100_000,
                      sessions=4, random_return=22.0, reward_threshold=475.0)


def session_df(n: int = 6, scale: float = 1.0) -> pd.DataFrame:
    df = pd.DataFrame({col: np.linspace(0, scale, n) for col in COLUMNS})
    df["frame"] = np.arange(n) * 100
    df.loc[0, ["total_reward", "total_reward_ma"]] = np.nan  # no finished episode yet
    return df


def assert_png(path):
    data = path.read_bytes()
    assert len(data) > 1000 and data.startswith(PNG_MAGIC)
    assert [p.name for p in path.parent.iterdir()] == [path.name]  # no temp file left


def title(fig) -> str:
    return fig._suptitle.get_text()


def legend(ax) -> list[str]:
    return [t.get_text() for t in ax.get_legend().get_texts()]


def test_title_says_algorithm_env_frames_and_sessions():
    assert INFO.title("trial") == "PPO on CartPole-v1, 100k frames, 4 sessions\nppo_cartpole_t0: trial"
    assert plot.GraphInfo("x", env="Pong", max_frame=1_500_000, sessions=1).title() == "Pong, 1.5M frames, 1 session\nx"
    assert [plot.format_frames(f) for f in (750, 2000, 30_000, 10_000_000)] == ["750", "2k", "30k", "10M"]


def test_smooth_is_centred_and_does_not_lag():
    # window 3: each point the mean of itself and its neighbours (two at the ends)
    np.testing.assert_allclose(plot.smooth([0, 0, 9, 0, 0], window=3), [0, 3, 3, 3, 0])
    assert [plot.smooth_window(n) for n in (5, 19, 20, 100)] == [1, 1, 3, 11]
    # a step to 500 at checkpoint 20 of 100: the centred curve is at 500 five checkpoints later,
    # where a trailing mean of the last 100 checkpoints would still read 100 · 6/26 ≈ 115
    step = np.r_[np.zeros(20), np.full(80, 500.0)]
    assert plot.smooth(step)[25] == 500.0 and plot.smooth(step)[-1] == 500.0


def test_plot_session_panels_axes_and_references(tmp_path):
    df = session_df(n=40)
    df["loss"] = np.r_[np.full(39, 0.01), 1000.0]  # one spike
    df["entropy_coef"] = 0.0  # constant: no panel line
    df["explore_var"] = np.nan
    fig = plot.plot_session(df, tmp_path / "session.png", INFO, "train checkpoints")
    assert_png(tmp_path / "session.png")
    assert title(fig) == "PPO on CartPole-v1, 100k frames, 4 sessions\nppo_cartpole_t0: train checkpoints"
    axes = fig.get_axes()
    assert [ax.get_ylabel() for ax in axes] == ["return", "loss", "entropy"]  # no exploration panel
    assert axes[1].get_yscale() == "symlog" and axes[0].get_yscale() == "linear"
    assert axes[-1].get_xlabel() == "frame"
    assert legend(axes[0]) == ["checkpoint return", "centred mean of 3 checkpoints", "total_reward_ma (last 100)",
                               "random policy 22", "solved 475"]
    assert [line.get_ydata()[0] for line in axes[0].get_lines()[-2:]] == [22.0, 475.0]


def test_plot_session_all_nan_columns(tmp_path):
    df = session_df()
    df[["total_reward", "total_reward_ma", "loss", "explore_var", "entropy"]] = np.nan
    path = tmp_path / "session.png"
    fig = plot.plot_session(df.drop(columns=["entropy_coef"]), path, plot.GraphInfo("nothing yet"))
    assert_png(path)
    assert [ax.get_ylabel() for ax in fig.get_axes()] == ["return"]


def test_plot_trial(tmp_path):
    path = tmp_path / "trial.png"
    fig = plot.plot_trial([session_df(), session_df(scale=2.0)], path, INFO)
    assert_png(path)
    assert title(fig).endswith("ppo_cartpole_t0: mean ± std over 2 sessions")
    axes = fig.get_axes()
    assert [ax.get_ylabel() for ax in axes] == ["return (centred mean)", "total_reward_ma (last 100)"]
    assert legend(axes[1]) == ["mean ± std", "random policy 22", "solved 475"]
    assert len(axes[1].collections) == 1  # the band


def test_plot_trial_single_session_has_no_band(tmp_path):
    fig = plot.plot_trial([session_df()], tmp_path / "trial.png", plot.GraphInfo("one"))
    assert title(fig) == "one: trial" and not fig.get_axes()[1].collections


def test_trial_curve_interpolates_onto_shortest_grid():
    a = pd.DataFrame({"frame": [0, 100, 200], "total_reward_ma": [0.0, 2.0, 4.0]})
    b = pd.DataFrame({"frame": [0, 50, 100, 150], "total_reward_ma": [2.0, 2.0, 2.0, 2.0]})
    curve = plot.trial_curve([a, b])
    # b ends first: grid [0,50,100,150]; a interpolated to [0,1,2,3]; mean of (a, b) ± the
    # sample std of a pair, |a-b|/sqrt(2)
    std = np.array([2, 1, 0, 1]) / math.sqrt(2)
    np.testing.assert_allclose(curve["frame"], [0, 50, 100, 150])
    np.testing.assert_allclose(curve["total_reward_ma"], [1.0, 1.5, 2.0, 2.5])
    np.testing.assert_allclose(curve["total_reward_ma_low"], curve["total_reward_ma"] - std)
    np.testing.assert_allclose(curve["total_reward_ma_high"], curve["total_reward_ma"] + std)


def test_trial_curve_bands():
    a = pd.DataFrame({"frame": [0, 100], "total_reward": [0.0, 4.0]})
    b = pd.DataFrame({"frame": [0, 100], "total_reward": [2.0, 4.0]})
    minmax = plot.trial_curve([a, b], "total_reward", band="minmax")
    np.testing.assert_allclose(minmax[["total_reward_low", "total_reward_high"]], [[0, 2], [4, 4]])
    # two sessions: a bootstrap resample is (a, a), (a, b) or (b, b), so the 95% interval of the
    # mean runs from the smaller to the larger session value
    ci = plot.trial_curve([a, b], "total_reward", band="ci")
    np.testing.assert_allclose(ci[["total_reward_low", "total_reward_high"]], [[0, 2], [4, 4]])
    assert plot.trial_curve([a, b], "total_reward", band="none")["total_reward_low"].isna().all()
    with pytest.raises(ValueError, match="band must be one of"):
        plot.trial_curve([a, b], band="iqr")


def test_trial_curve_missing_outside_session_range():
    a = pd.DataFrame({"frame": [0, 100, 200], "total_reward_ma": [np.nan, 2.0, 4.0]})
    b = pd.DataFrame({"frame": [0, 100, 200], "total_reward_ma": [1.0, 1.0, 1.0]})
    curve = plot.trial_curve([a, b])
    # at frame 0 only b has a value
    np.testing.assert_allclose(curve["total_reward_ma"], [1.0, 1.5, 2.5])
    assert math.isnan(curve["total_reward_ma_low"][0])


def test_plot_multi_trial_legend_is_the_names(tmp_path):
    path = tmp_path / "experiment.png"
    curves = {"gamma=0.9": plot.trial_curve([session_df(), session_df(scale=2.0)]), "gamma=0.99": session_df(scale=3.0)}
    fig = plot.plot_multi_trial(curves, path, "experiment", references=INFO)
    assert_png(path)
    ax = fig.get_axes()[0]
    assert legend(ax) == ["gamma=0.9", "gamma=0.99", "random policy 22", "solved 475"]
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("frame", "total_reward_ma")


def test_plot_trial_needs_sessions(tmp_path):
    with pytest.raises(ValueError):
        plot.plot_trial([], tmp_path / "x.png", INFO)


def experiment_df() -> pd.DataFrame:
    return pd.DataFrame({
        "agent.algorithm.normalize": [True, False, True], "agent.net.lr": [1e-4, 3e-3, 1e-2],
        "agent.net.hid_layers": ["[64]", "[32, 32]", "[64]"], "agent.algorithm.gamma": [0.9, 0.95, 0.99],
        "strength": [1.0, 2.0, 3.0], "consistency": [np.nan] * 3})


def test_plot_experiment_axes_follow_the_search_kinds(tmp_path):
    kinds = {"agent.algorithm.normalize": "choice", "agent.net.lr": "loguniform",
             "agent.net.hid_layers": "choice", "agent.algorithm.gamma": "uniform"}
    long_title = "PPO on CartPole-v1, 100k frames, 4 sessions\nppo_cartpole: search, 3 of 3 trials with results"
    fig = plot_search.plot_experiment(experiment_df(), kinds, ["strength", "consistency"], tmp_path / "e.png", long_title)
    assert_png(tmp_path / "e.png")
    axes = fig.get_axes()
    assert len(axes) == 4  # one row: consistency has no value in any trial
    normalize, lr, hid, gamma = axes
    assert [t.get_text() for t in normalize.get_xticklabels()] == ["False", "True"]
    assert [t.get_text() for t in hid.get_xticklabels()] == ["[32, 32]", "[64]"]
    assert lr.get_xscale() == "log" and gamma.get_xscale() == "linear"
    assert [ax.get_xlabel() for ax in axes] == ["normalize (choice)", "lr (loguniform)", "hid_layers (choice)",
                                                "gamma (uniform)"]
    assert normalize.get_ylabel() == "strength"
    # the title fits the figure: its rendered width is within the figure's
    fig.canvas.draw()
    box = fig._suptitle.get_window_extent()
    assert box.x0 >= 0 and box.x1 <= fig.bbox.width


def test_plot_experiment_boolean_values_are_categories_even_unlabelled(tmp_path):
    df = experiment_df()[["agent.algorithm.normalize", "strength"]]
    fig = plot_search.plot_experiment(df, {"agent.algorithm.normalize": "grid_search"}, ["strength"],
                                      tmp_path / "e.png", "t")
    assert [t.get_text() for t in fig.get_axes()[0].get_xticklabels()] == ["False", "True"]


def test_plot_profiles(tmp_path):
    taus = np.linspace(0, 4, 5)
    profile = (taus, np.array([1, 0.75, 0.5, 0.25, 0]), np.zeros(5), np.ones(5))
    fig = plot_search.plot_profiles({"a": profile, "b": profile}, tmp_path / "p.png", "profile", "strength")
    assert_png(tmp_path / "p.png")
    ax = fig.get_axes()[0]
    assert (ax.get_xlabel(), ax.get_ylabel(), legend(ax)) == ("strength", "fraction of sessions above", ["a", "b"])
    assert title(fig) == "profile"


def test_plot_experiment_before_any_result(tmp_path):
    df = experiment_df().iloc[:0]
    fig = plot_search.plot_experiment(df, {"agent.net.lr": "loguniform"}, ["strength"], tmp_path / "e.png", "none yet")
    assert_png(tmp_path / "e.png")
    assert fig.get_axes()[0].get_xlabel() == "lr (loguniform)"
