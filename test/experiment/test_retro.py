"""Retro-analysis of slm_lab/experiment/retro.py on small hand-made run folders (no training)."""

import math

import pandas as pd
import pytest

from slm_lab.experiment import analysis, retro
from slm_lab.experiment.random_baseline import get_random_baseline
from slm_lab.experiment.run_data import RunDir
from slm_lab.lib import util
from slm_lab.lib.error import LabError
from slm_lab.spec.validate import load_spec_dict, spec_to_dict
from test.experiment.test_analysis import make_eval_df
from test.test_cli import GOOD

SPEC = spec_to_dict(load_spec_dict({"name": "s", **GOOD}))  # Reinforce on CartPole-v1, as a run folder saves it


def run_folder(tmp_path, trials=(0,)) -> RunDir:
    """A run folder of spec `s` as the lab writes it, with trial spec files but no session data yet."""
    run_dir = RunDir.create("s", tmp_path)
    run_dir.write_spec("s", SPEC, "s", mode="train")
    for t in trials:
        run_dir.write_spec("s", SPEC, RunDir.prename("s", t), seeds=[0, 1], trial=t)
        run_dir.write_spec("s", SPEC, RunDir.prename("s", t, 0), seed=0, trial=t, session=0)
    return run_dir


def write_session(run_dir, trial, session, strengths, kind="eval"):
    """A session dataframe whose returns are the random baseline plus `strengths` (frames 100, 200, ...)."""
    random_return = get_random_baseline("CartPole-v1")
    df = make_eval_df([random_return + x for x in strengths])
    util.atomic_write_csv(df, run_dir.session_df(f"s_t{trial}_s{session}", kind))


def test_find_spec_name_reads_the_top_level_spec_file(tmp_path):
    run_dir = run_folder(tmp_path)
    util.atomic_write_json(run_dir.spec_file("a"), {"b": {}})  # names another spec
    util.atomic_write_json(run_dir.spec_file("notes"), {"notes": {}, "more": {}})  # two specs
    assert retro.find_spec_name(run_dir) == "s"


def test_find_spec_name_without_a_top_level_spec_file(tmp_path):
    run_dir = run_folder(tmp_path)
    run_dir.spec_file("s").unlink()  # the trial and session spec files do not count
    with pytest.raises(LabError, match="is not a run folder: no {spec_name}_spec.json"):
        retro.find_spec_name(run_dir)


def test_trial_indices_are_numeric_and_of_this_spec_only(tmp_path):
    run_dir = run_folder(tmp_path, trials=(10, 0, 2))
    util.atomic_write_json(run_dir.spec_file("s_b_t3"), {"s_b": {}})  # another spec's trial
    assert run_dir.trial_indices("s") == [0, 2, 10]


def test_analyse_trial_recomputes_the_metrics_from_the_session_files(tmp_path):
    run_dir = run_folder(tmp_path, trials=(0, 1))
    write_session(run_dir, 0, 0, [1, 3, 2, 4])
    write_session(run_dir, 0, 0, [1, 3, 2, 4], kind="train")
    write_session(run_dir, 0, 1, [3, 3, 4, 6])
    run_dir.session_df("s_t0_s2", "eval").touch()  # a session killed before its first write
    write_session(run_dir, 1, 0, [100, 100, 100, 100])  # another trial's: not mixed in
    metrics = retro.analyse_trial(run_dir, "s", 0)
    assert metrics.pop("sessions") == [0, 1]  # the empty s2 is left out
    random_return = get_random_baseline("CartPole-v1")
    # strengths [1,3,2,4] and [3,3,4,6] at frames 100..400 (as test_analysis computes them by hand):
    # means 2.5 and 4; stability 5/6 and 1; consistency 1 - 2·Σ std / Σ mean = 1 - 6√2/13
    assert {k: metrics[k] for k in analysis.TRIAL_METRICS} == pytest.approx({
        "frame": 400, "total_reward_ma": random_return + (2.5 + 4) / 2, "final_return": random_return + 5,
        "strength": 3.25, "max_strength": 5.0, "final_strength": 5.0,
        "sample_efficiency": (1 / 240 + 11 / 150 / 16) / 2,
        "training_efficiency": (4 / 75 + (3 / 10 + 4 / 20 + 6 / 30) / 16) / 2,
        "stability": (5 / 6 + 1) / 2, "consistency": 1 - 6 * math.sqrt(2) / 13,
        "num_sessions": 2,
    })
    assert (metrics["strength_iqm"], metrics["strength_ci_low"], metrics["strength_ci_high"]) == \
        pytest.approx((3.25, 2.5, 4.0))  # two sessions: their mean, [min, max] (test_analysis)
    session0 = util.read_json(run_dir.session_metrics("s_t0_s0"))
    assert session0["strength"] == pytest.approx(2.5) and session0["stability"] == pytest.approx(5 / 6)
    assert not run_dir.session_metrics("s_t0_s2").exists()
    saved = util.read_json(run_dir.trial_metrics("s_t0", top=True))
    assert saved.pop("sessions") == [0, 1] and saved == pytest.approx(metrics)
    for name in ("s_t0_s0_session_graph_eval.png", "s_t0_s0_session_graph_train.png",
                 "s_t0_s1_session_graph_eval.png", "s_t0_trial_graph_mean_returns.png"):
        assert run_dir.path("graph", name).stat().st_size > 0, name
    assert not run_dir.session_graph("s_t0_s1", "train").exists()  # no train dataframe


def test_a_trial_without_session_data_gives_none(tmp_path):
    run_dir = run_folder(tmp_path)
    assert retro.analyse_trial(run_dir, "s", 0) is None  # no session dataframe at all
    run_dir.session_df("s_t0_s0", "eval").touch()
    assert retro.analyse_trial(run_dir, "s", 0) is None  # only an empty one
    assert retro.trial_mean_curve(run_dir, "s_t0") is None
    assert not run_dir.trial_metrics("s_t0", top=True).exists()


def test_retro_analyse_a_train_run(tmp_path):
    run_dir = run_folder(tmp_path)
    write_session(run_dir, 0, 0, [1, 3, 2, 4])
    write_session(run_dir, 0, 1, [3, 3, 4, 6])
    summary = retro.retro_analyse(run_dir.root)
    assert summary["spec_name"] == "s" and list(summary["trials"]) == [0]
    assert summary["trials"][0]["strength"] == pytest.approx(3.25)
    assert "experiment_df" not in summary  # not a search run: no search trial records


def test_retro_of_a_crashed_run_says_what_is_missing(tmp_path):
    run_dir = run_folder(tmp_path, trials=(0, 1))
    write_session(run_dir, 0, 0, [1, 3, 2, 4])  # s1 never wrote; trial 1 has no data at all
    with pytest.raises(retro.IncompleteRun) as err:
        retro.retro_analyse(run_dir.root)
    assert err.value.exit_code == 2
    assert "1 trial(s) analysed, but the run is incomplete: s_t0_s1: no session dataframe in info/; " \
           "s_t1_s0: no session dataframe in info/; s_t1_s1: no session dataframe in info/" in str(err.value)
    assert run_dir.trial_metrics("s_t0", top=True).exists()  # what there is was analysed


def test_retro_of_a_run_stopped_short_names_the_frame_and_the_resume(tmp_path):
    run_dir = run_folder(tmp_path)
    write_session(run_dir, 0, 0, [1, 3, 2, 4])
    write_session(run_dir, 0, 1, [3])  # stops at frame 100 of the spec's 300
    run_dir.resume_file("s_t0_s1").write_bytes(b"state")
    with pytest.raises(retro.IncompleteRun, match=f"s_t0_s1: data stops at frame 100 of 300 "
                                                  f"\\(resume with train@{run_dir.root}\\)"):
        retro.retro_analyse(run_dir.root)


def test_retro_of_a_run_that_never_started_a_trial(tmp_path):
    run_dir = RunDir.create("s", tmp_path)
    run_dir.write_spec("s", SPEC, "s", mode="train")
    with pytest.raises(retro.IncompleteRun, match="0 trial\\(s\\) analysed.*no trial started"):
        retro.retro_analyse(run_dir.root)


def test_retro_analyse_needs_a_run_folder(tmp_path):
    with pytest.raises(LabError, match="is not a run folder \\(no info/ in it\\)"):
        retro.retro_analyse(tmp_path)
    with pytest.raises(LabError, match="is not a run folder"):
        retro.plot_runs([tmp_path], tmp_path / "all.png")


def search_folder(tmp_path, trials) -> RunDir:
    """A search run folder: per trial a search record and (if it has a strength) its trial metrics."""
    run_dir = RunDir.create("s", tmp_path)
    run_dir.write_spec("s", SPEC, "s", mode="search")
    for t, (status, strength) in trials.items():
        record = {"trial": t, "values": {"agent.algorithm.gamma": 0.9 + t / 100, "agent.net.hid_layers": [4] * t},
                  "status": status, "error": "boom" if status == "failed" else None}
        util.atomic_write_json(run_dir.search_trial(f"s_t{t}"), record)
        if strength is not None:
            util.atomic_write_json(run_dir.trial_metrics(f"s_t{t}"),
                                   {"strength": strength, "frame": 300, "strength_iqm": strength + 0.5,
                                    "strength_ci_low": strength - 1, "strength_ci_high": strength + 1})
    return run_dir


def test_experiment_df_is_one_row_per_trial_strongest_first(tmp_path):
    run_dir = search_folder(tmp_path, {0: ("done", 5.0), 1: ("failed", None), 2: ("running", 7.0), 3: ("done", 1.0)})
    df = retro.experiment_df(run_dir, "s")
    assert list(df.columns[:5]) == ["trial", "agent.algorithm.gamma", "agent.net.hid_layers", "status", "error"]
    assert df["trial"].tolist() == [2, 0, 3, 1]  # by strength, the failed trial (no strength) last
    assert df["status"].tolist() == ["stopped", "done", "done", "failed"]  # Tune stopped the running one
    assert df["agent.net.hid_layers"].tolist() == ["[4, 4]", "[]", "[4, 4, 4]", "[4]"]  # lists as JSON text
    assert df.loc[3, "error"] == "boom" and math.isnan(df.loc[3, "strength"])
    assert df.loc[0, "frame"] == 300 and math.isnan(df.loc[0, "consistency"])  # missing metrics are nan
    # the ranking metric's IQM and interval over sessions stand beside its mean
    assert df.loc[0, ["strength", "strength_iqm", "strength_ci_low", "strength_ci_high"]].tolist() == [7, 7.5, 6, 8]
    assert math.isnan(df.loc[0, "total_reward_ma_iqm"])
    assert util.read_json(run_dir.search_trial("s_t2"))["status"] == "stopped"  # on disk too


def test_experiment_df_of_a_folder_without_search_records(tmp_path):
    with pytest.raises(LabError, match="no search trial records in info/; is it a search run?"):
        retro.experiment_df(run_folder(tmp_path), "s")


def test_analyse_experiment_keeps_the_models_of_the_strongest_trials(tmp_path):
    strengths = {0: 2.0, 1: 4.0, 2: 1.0, 3: 3.0, 4: None}
    run_dir = search_folder(tmp_path, {t: ("done" if s is not None else "failed", s) for t, s in strengths.items()})
    for t in strengths:
        for name in ("net_model.pt", "ckpt-best_net_model.pt"):
            run_dir.path("model", f"s_t{t}_s0_{name}").write_bytes(b"weights")
    df = retro.analyse_experiment(run_dir, "s")
    assert df["trial"].tolist()[:retro.KEEP_MODELS] == [1, 3, 0]
    kept = sorted(p.name for p in run_dir.root.joinpath("model").iterdir())
    assert kept == [f"s_t{t}_s0_{name}" for t in (0, 1, 3) for name in ("ckpt-best_net_model.pt", "net_model.pt")]
    saved = pd.read_csv(run_dir.experiment_df("s"))
    assert saved["trial"].tolist() == [1, 3, 0, 2, 4]
    assert run_dir.experiment_graph("s", top=True).read_bytes() == \
        run_dir.experiment_graph("s").read_bytes()


def test_plot_runs_draws_one_curve_per_trial_with_data(tmp_path):
    run_dir = run_folder(tmp_path, trials=(0, 1))
    with pytest.raises(LabError, match="no trial curves in the run folders given"):
        retro.plot_runs([run_dir.root], tmp_path / "all.png")
    write_session(run_dir, 0, 0, [1, 3, 2, 4])  # trial 1 stays without data
    assert retro.plot_runs([run_dir.root], tmp_path / "all.png") == 1
    assert (tmp_path / "all.png").stat().st_size > 0


def test_find_spec_name_of_a_spec_named_like_a_trial(tmp_path):
    run_dir = RunDir.create("ppo_t1", tmp_path)
    for prename in ("ppo_t1", "ppo_t1_t0", "ppo_t1_t0_s0"):
        run_dir.write_spec("ppo_t1", SPEC, prename)
    assert retro.find_spec_name(run_dir) == "ppo_t1"


def test_values_label_names_curves_by_their_searched_values():
    assert retro.values_label({"agent.algorithm.gamma": 0.99, "agent.net.hid_layers": [64, 64]}) == \
        "gamma=0.99, hid_layers=[64, 64]"
    # two variables with the same last part keep their whole paths
    assert retro.values_label({"agent.net.optim_spec.lr": 0.001, "agent.critic_net.optim_spec.lr": 0.01}) == \
        "agent.net.optim_spec.lr=0.001, agent.critic_net.optim_spec.lr=0.01"


def test_analyse_experiment_draws_by_search_kind_with_values_in_the_legend(tmp_path, monkeypatch):
    run_dir = search_folder(tmp_path, {0: ("done", 5.0), 1: ("done", 7.0)})
    spec = {**SPEC, "search": {"agent.algorithm.gamma__uniform": [0.9, 0.99], "agent.net.hid_layers__choice": [[], [4]]}}
    run_dir.write_spec("s", spec, "s", mode="search")
    for t in (0, 1):
        run_dir.write_spec("s", SPEC, RunDir.prename("s", t), seeds=[0], trial=t)
        write_session(run_dir, t, 0, [1, 2, 3])
    drawn, experiment, multi = {}, retro.plot_search.plot_experiment, retro.plot.plot_multi_trial
    monkeypatch.setattr(retro.plot_search, "plot_experiment",
                        lambda df, kinds, *a: drawn.update(kinds=kinds, fig=experiment(df, kinds, *a)))
    monkeypatch.setattr(retro.plot, "plot_multi_trial",
                        lambda curves, *a, **k: drawn.update(names=list(curves), multi=multi(curves, *a, **k)))
    retro.analyse_experiment(run_dir, "s")
    assert drawn["fig"]._suptitle.get_text() == \
        "Reinforce on CartPole-v1, 300 frames, 1 session\ns: search, 2 of 2 trials with results"
    assert len(drawn["fig"].get_axes()) == 2  # the consistency row is left out: no trial has one
    assert drawn["kinds"] == {"agent.algorithm.gamma": "uniform", "agent.net.hid_layers": "choice"}
    assert drawn["names"] == ["t1: gamma=0.91, hid_layers=[4]", "t0: gamma=0.9, hid_layers=[]"]  # strongest first


def test_plot_runs_metric_labels_and_band(tmp_path):
    run_dir = run_folder(tmp_path)
    write_session(run_dir, 0, 0, [1, 3, 2, 4])
    assert retro.plot_runs([run_dir.root, run_dir.root], tmp_path / "two.png", metric="total_reward",
                           labels=["first", "second"], band="minmax") == 2
    with pytest.raises(LabError, match="1 --label given for 2 curves: s \\(s_.*\\), s \\(s_.*\\)"):
        retro.plot_runs([run_dir.root, run_dir.root], tmp_path / "x.png", labels=["one"])
    with pytest.raises(LabError, match="--metric 'total_rewrd' is not a session dataframe column.*did you mean"):
        retro.plot_runs([run_dir.root], tmp_path / "x.png", metric="total_rewrd")
    with pytest.raises(LabError, match="--band 'iqr': expected one of std, ci, minmax, none"):
        retro.plot_runs([run_dir.root], tmp_path / "x.png", band="iqr")


def test_retro_command_of_a_crashed_run_exits_2(tmp_path):
    from test.test_cli import run_cli

    run_dir = run_folder(tmp_path)
    write_session(run_dir, 0, 0, [1, 3, 2, 4])  # s1 crashed before its first checkpoint
    result = run_cli("retro", str(run_dir.root), cwd=tmp_path, cli=True)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "s_t0_s1: no session dataframe in info/" in result.stderr


def test_analyse_experiment_without_the_top_level_spec_file(tmp_path):
    # search.Experiment run from code, not the lab's search mode: only the trials' spec files
    run_dir = search_folder(tmp_path, {0: ("done", 5.0), 1: ("failed", None)})
    run_dir.spec_file("s").unlink()
    run_dir.write_spec("s", SPEC, RunDir.prename("s", 0), seeds=[0], trial=0)
    assert retro.analyse_experiment(run_dir, "s")["trial"].tolist() == [0, 1]
    assert run_dir.experiment_graph("s").stat().st_size


def test_a_failed_search_trial_does_not_fail_retro(tmp_path):
    run_dir = search_folder(tmp_path, {0: ("done", 5.0), 1: ("failed", None)})
    for t in (0, 1):
        run_dir.write_spec("s", SPEC, RunDir.prename("s", t), seeds=[0], trial=t)
    write_session(run_dir, 0, 0, [1, 2, 3])
    summary = retro.retro_analyse(run_dir.root)  # trial 1's failure is in the experiment dataframe
    assert summary["experiment_df"].set_index("trial").loc[1, "error"] == "boom"
