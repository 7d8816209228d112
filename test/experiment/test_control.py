import json

import numpy as np
import pandas as pd
import pytest
import torch

from slm_lab.env import make_env
from slm_lab.experiment.control import Trial, session_seeds
from slm_lab.experiment.run_data import RunDir
from slm_lab.lib.error import LabError
from slm_lab.spec.validate import load_spec_dict, spec_to_dict


def spec(max_session, seed, env="test.experiment.crash_env:CrashOnSeed1001"):
    return load_spec_dict({
        "name": "c",
        "agent": {"name": "Reinforce", "algorithm": {"name": "Reinforce"}, "memory": {"name": "OnPolicyReplay"},
                  "net": {"type": "MLPNet", "hid_layers": [4], "optim_spec": {"name": "Adam", "lr": 0.01}}},
        "env": {"name": env, "max_frame": 200},
        "meta": {"eval_frequency": 50, "max_session": max_session, "random_seed": seed},
    })


def test_a_crashing_session_is_reported_and_the_others_kept(tmp_path, caplog):
    run_dir = RunDir.create("c", tmp_path)
    metrics = Trial(spec(2, seed=1000), run_dir).run()  # s1 has seed 1001: it crashes
    assert metrics["sessions"] == [0]
    assert metrics["frame"] == 200
    df = pd.read_csv(run_dir.session_df("c_t0_s0", "eval"))
    assert df["frame"].tolist() == [50, 100, 150, 200]
    assert (df["total_reward"] >= 0).all()
    assert "crash on purpose" in run_dir.log_file("c_t0_s1").read_text()
    assert json.loads(run_dir.trial_metrics("c_t0", top=True).read_text())["num_sessions"] == 1


def test_a_trial_whose_sessions_all_crash_is_an_error(tmp_path):
    with pytest.raises(LabError, match="crash on purpose"):
        Trial(spec(1, seed=1001), RunDir.create("c", tmp_path)).run()


def test_session_seeds_are_recorded(tmp_path):
    run_dir = RunDir.create("c", tmp_path)
    Trial(spec(1, seed=4), run_dir).run()
    record = json.loads(run_dir.spec_file("c_t0_s0").read_text())["_run"]
    assert record["seed"] == 4 and record["session"] == 0
    assert json.loads(run_dir.spec_file("c_t0").read_text())["_run"]["seeds"] == [4]


def test_each_session_gets_a_block_of_env_seeds_of_its_own():
    assert session_seeds(10, 3, 1) == [10, 11, 12]  # one env per session: seed + s, as before
    assert session_seeds(10, 3, 4) == [10, 14, 18]
    env_spec = load_spec_dict({**spec_to_dict(spec(2, seed=7)), "env": {"name": "CartPole-v1", "num_envs": 4,
                                                                       "max_frame": 200}}).env
    first_obs = np.concatenate([make_env(env_spec, s).reset() for s in session_seeds(7, 2, 4)])
    # with seeds 7 and 8, session 1's first three copies would replay session 0's last three
    assert len({tuple(row) for row in first_obs}) == 8


def test_a_session_flushes_subnormal_floats_to_zero(tmp_path):
    from slm_lab.experiment.control import Session

    torch.set_flush_denormal(False)
    assert torch.tensor([1e-40]).item() != 0
    Session(spec(1, seed=4, env="CartPole-v1"), RunDir.create("c", tmp_path), 0, 0, seed=4)
    assert torch.tensor([1e-40]).item() == 0


def hogwild_spec(distributed, max_session=2, max_frame=800):
    return load_spec_dict({
        "name": "h",
        "agent": {"name": "A3C", "algorithm": {"name": "ActorCritic", "lam": 0.95, "training_frequency": 32},
                  "memory": {"name": "OnPolicyBatchReplay"},
                  "net": {"type": "MLPNet", "hid_layers": [16], "shared": True,
                          "optim_spec": {"name": "GlobalAdam", "lr": 0.01}}},
        "env": {"name": "CartPole-v1", "max_frame": max_frame},
        "meta": {"distributed": distributed, "eval_frequency": 100, "max_session": max_session,
                 "random_seed": 3},
    })


@pytest.mark.parametrize("distributed", ["shared", "synced"])
def test_a_hogwild_trial_trains_one_global_agent_on_a_split_frame_budget(tmp_path, distributed):
    import multiprocessing as mp

    run_dir = RunDir.create("h", tmp_path)
    metrics = Trial(hogwild_spec(distributed), run_dir).run()
    assert not mp.active_children()  # every worker process has exited
    for s in (0, 1):  # each worker ran half of max_frame
        assert pd.read_csv(run_dir.session_df(f"h_t0_s{s}", "eval"))["frame"].iloc[-1] == 400
    global_df = pd.read_csv(run_dir.global_df("h_t0"))
    assert global_df["frame"].iloc[-1] == 800 and global_df["opt_step"].iloc[-1] > 0
    assert metrics["frame"] == 800 and metrics["num_sessions"] == 2
    assert run_dir.trial_graph("h_t0", top=True).exists()


def test_without_rigorous_eval_the_metrics_come_from_the_log_rows(tmp_path):
    from slm_lab.experiment.control import Session

    s = spec(1, seed=4, env="CartPole-v1")
    s.env.max_frame, s.meta.log_frequency, s.meta.eval_frequency = 300, 20, 100
    session = Session(s, RunDir.create("c", tmp_path), 0, 0, seed=4)
    metrics = session.run()
    # the eval rows are the train rows: saved once, as the eval dataframe and graph
    train = pd.read_csv(next(tmp_path.glob("c_*/info/c_t0_s0_session_df_eval.csv")))
    assert train["frame"].tolist() == list(range(20, 301, 20))
    assert not list(tmp_path.glob("c_*/*/c_t0_s0_session_*_train.*"))
    assert next(tmp_path.glob("c_*/graph/c_t0_s0_session_graph_eval.png")).stat().st_size
    assert metrics["total_reward_ma"] == pytest.approx(train["total_reward"].mean())
    assert metrics["final_return"] == pytest.approx(train["total_reward"].iloc[-1])


def test_no_loss_is_logged_before_the_first_update_and_a_run_without_one_warns(tmp_path, caplog):
    from slm_lab.experiment.control import Session

    s = spec(1, seed=4, env="CartPole-v1")
    s.agent.algorithm.training_frequency = 1000  # episodes: far more than 100 frames hold
    s.env.max_frame, s.meta.eval_frequency = 100, 50
    with caplog.at_level("INFO"):
        Session(s, RunDir.create("c", tmp_path), 0, 0, seed=4).run()
    lines = [r.getMessage() for r in caplog.records if "frame" in r.getMessage()]
    assert lines and all("no update yet" in m for m in lines if " | fps " in m)
    assert not any("loss nan" in m for m in lines)
    assert any("ended at frame 100 without a single update" in m for m in lines)
