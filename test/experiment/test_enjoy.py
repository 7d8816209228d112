"""`enjoy@` and `eval@` of slm_lab/experiment/enjoy.py on tiny hand-made checkpoints (no training)."""

import json

import imageio.v2 as imageio
import numpy as np
import pytest
import torch

from slm_lab.agent.agent import Agent
from slm_lab.env import make_env
from slm_lab.experiment import checkpoint, enjoy
from slm_lab.experiment.random_baseline import get_random_baseline
from slm_lab.experiment.run_data import RunDir
from slm_lab.lib.error import LabError
from slm_lab.spec.validate import load_spec_dict, spec_to_dict
from test.experiment.test_control import spec as crash_spec
from test.test_cli import GOOD


def saved_session(tmp_path, spec, always=None, bias=None):
    """A run folder with session c_t0_s0's spec file and best checkpoint, as a Session leaves them.

    `always`: the saved policy picks that action with certainty (the crash env pays the action);
    `bias`: the policy's logits are these, whatever the state.
    """
    run_dir = RunDir.create(spec.name, tmp_path)
    prename = RunDir.prename(spec.name, 0, 0)
    spec_path = run_dir.write_spec(spec.name, spec_to_dict(spec), prename, seed=0, trial=0, session=0)
    env = make_env(spec.env, 0)
    agent = Agent(spec, env)
    if always is not None:
        bias = [-50.0, 50.0] if always else [50.0, -50.0]
    if bias is not None:
        head = agent.algorithm.net.heads[0]
        with torch.no_grad():
            head.weight.zero_()
            head.bias.copy_(torch.tensor(bias))
    agent.save(str(run_dir.model_prepath(prename, best=True)))
    return run_dir, spec_path, agent, env


def test_session_spec_path_from_a_prename_or_a_file(tmp_path):
    run_dir, spec_path, _, _ = saved_session(tmp_path, crash_spec(1, seed=0))
    trial_spec = str(run_dir.spec_file("c_t0"))
    assert enjoy.session_spec_path("enjoy@c_t0_s0", trial_spec) == spec_path  # beside SPEC_FILE
    assert enjoy.session_spec_path(f"eval@{spec_path}", "elsewhere/x.json") == spec_path  # a file
    with pytest.raises(LabError, match=r"enjoy@c_t0_s9: no session spec file c_t0_s9 \(nor c_t0_s9_spec.json "
                                       r"beside .*c_t0_spec.json\)"):
        enjoy.session_spec_path("enjoy@c_t0_s9", trial_spec)


def test_enjoy_plays_the_best_checkpoint(tmp_path, capsys):
    spec = crash_spec(1, seed=0)
    run_dir, spec_path, _, _ = saved_session(tmp_path, spec, always=1)
    returns = enjoy.enjoy(spec, spec_path, episodes=3, record=False)
    assert returns == [5.0, 5.0, 5.0]  # 5 steps of reward 1: the saved policy, not a fresh net's
    out = capsys.readouterr().out.splitlines()
    assert out == ["c_t0_s0: playing the best checkpoint greedily (the best-rated action; --stochastic samples "
                   "instead)", "c_t0_s0 episode 0: return 5.00", "c_t0_s0 episode 1: return 5.00",
                   "c_t0_s0 episode 2: return 5.00", "c_t0_s0: mean return 5.00 over 3 episodes"]
    assert not list(run_dir.root.glob("*.mp4"))  # no video without record


def test_evaluate_writes_the_eval_metrics(tmp_path):
    spec = crash_spec(1, seed=0)
    spec.env.num_envs = 2
    run_dir, spec_path, _, _ = saved_session(tmp_path, spec, always=0)
    metrics = enjoy.evaluate(spec, spec_path, episodes=4)
    assert metrics == pytest.approx({"episodes": 4, "greedy": True, "mean_return": 0.0, "std_return": 0.0, "min_return": 0.0,
                                     "max_return": 0.0, "strength": -get_random_baseline(spec.env.name)})
    assert metrics["strength"] < 0  # action 0 scores less than a random policy
    saved = run_dir.eval_metrics("c_t0_s0")
    assert saved.exists() and json.loads(saved.read_text()) == pytest.approx(metrics)


def test_greedy_by_default_stochastic_when_asked(tmp_path, capsys):
    """Logits (0, 0.4): greedy play always takes action 1 (return 5); sampling takes action 0 with
    probability 1 / (1 + e^0.4) = 0.40, so 20 episodes of 5 steps score well below 5 each."""
    spec = crash_spec(1, seed=0)
    _, spec_path, _, _ = saved_session(tmp_path, spec, bias=[0.0, 0.4])
    assert enjoy.enjoy(spec, spec_path, episodes=3, record=False) == [5.0, 5.0, 5.0]
    torch.manual_seed(0)
    metrics = enjoy.evaluate(spec, spec_path, episodes=20, stochastic=True)
    assert not metrics["greedy"] and metrics["mean_return"] == pytest.approx(3.0, abs=0.6)
    assert "played stochastically (its action policy 'default')" in capsys.readouterr().out


def test_the_last_checkpoint_is_the_model_files_without_ckpt_best(tmp_path):
    spec = crash_spec(1, seed=0)
    run_dir, _, agent, _ = saved_session(tmp_path, spec, always=1)
    with torch.no_grad():
        agent.algorithm.net.heads[0].bias.copy_(torch.tensor([50.0, -50.0]))
    agent.save(str(run_dir.model_prepath("c_t0_s0")))  # the last eval checkpoint: now always action 0
    for name, action in (("best", 1), ("last", 0)):
        played, env = enjoy.trained_agent(spec, run_dir, "c_t0_s0", num_envs=1, checkpoint_name=name)
        assert played.act(np.zeros((1, 2), np.float32)).tolist() == [action]
        env.close()
    with pytest.raises(LabError, match="checkpoint 'first': expected one of best, last"):
        enjoy.trained_agent(spec, run_dir, "c_t0_s0", num_envs=1, checkpoint_name="first")


def test_the_trained_agent_gets_the_weights_and_the_frozen_obs_statistics(tmp_path):
    spec = crash_spec(1, seed=0)
    spec.env.num_envs, spec.env.normalize_state = 3, True
    run_dir, _, agent, env = saved_session(tmp_path, spec)
    env.obs_norm.update(np.array([[1.0, -2.0], [3.0, 4.0]], np.float32))
    checkpoint.save(run_dir.resume_file("c_t0_s0"), {}, agent, env, with_memory=False)
    played, played_env = enjoy.trained_agent(spec, run_dir, "c_t0_s0", num_envs=1, render=False)
    assert played_env.num_envs == 1 and spec.env.num_envs == 3  # the spec itself is left as it was
    saved = agent.algorithm.net.state_dict()
    assert all(torch.equal(v, saved[k]) for k, v in played.algorithm.net.state_dict().items())
    np.testing.assert_array_equal(played_env.obs_norm.mean, env.obs_norm.mean)
    np.testing.assert_array_equal(played_env.obs_norm.var, env.obs_norm.var)
    assert played_env.obs_norm.frozen  # playing does not move the statistics the policy was trained on
    played_env.close()


def test_enjoy_records_a_video_of_the_episode(tmp_path):
    spec = load_spec_dict({"name": "c", **GOOD})  # CartPole: reward 1 per step, renders 600x400
    run_dir, spec_path, _, _ = saved_session(tmp_path, spec)
    (ret,) = enjoy.enjoy(spec, spec_path, episodes=1, record=True)
    reader = imageio.get_reader(run_dir.enjoy_video("c_t0_s0"))
    assert reader.count_frames() == ret  # one frame per step of the episode
    assert reader.get_data(0).shape == (400, 600, 3) and reader.get_meta_data()["fps"] == 50
    reader.close()


def test_write_video_keeps_the_frame_size(tmp_path):
    frames = [np.full((18, 30, 3), 40 * i, np.uint8) for i in range(6)]  # not multiples of 16
    path = tmp_path / "v.mp4"
    enjoy._write_video(frames, path, fps=10)
    reader = imageio.get_reader(path)
    assert reader.count_frames() == 6 and reader.get_meta_data()["fps"] == 10
    assert reader.get_data(0).shape == (18, 30, 3)  # no resize to the codec's 16-pixel blocks
    assert reader.get_data(5).mean() == pytest.approx(200, abs=3)
    reader.close()


def test_write_video_pads_odd_sized_frames_by_one_pixel(tmp_path):
    """libx264 cannot encode odd sizes: the frames gain an edge row/column instead of an empty file."""
    path = tmp_path / "v.mp4"
    frames = [np.full((17, 15, 3), 50 * i, np.uint8) for i in range(3)]
    enjoy._write_video(frames, path, fps=10)
    reader = imageio.get_reader(path)
    assert reader.count_frames() == 3
    assert reader.get_data(2).shape == (18, 16, 3)
    assert abs(int(reader.get_data(2)[17, 15, 0]) - 100) <= 3  # the padding repeats the edge pixel
    reader.close()


def decaying_dqn_spec(num_envs: int = 1):
    from test.agent.algorithm.test_dqn import dqn_spec

    return load_spec_dict(dqn_spec(max_frame=1000, num_envs=num_envs, explore_var_spec={
        "name": "linear_decay", "start_val": 1.0, "end_val": 0.1, "start_step": 0, "end_step": 800}))


def test_played_agent_explores_as_at_the_end_of_training(tmp_path):
    """Without a resume checkpoint the schedules stand at max_frame: ε 0.1, not its start 1.0."""
    spec = decaying_dqn_spec()
    run_dir, _, _, _ = saved_session(tmp_path, spec)
    played, played_env = enjoy.trained_agent(spec, run_dir, "dqn_t0_s0", num_envs=1, render=False)
    assert played_env.clock.frame == 1000
    assert played.algorithm.explore_var.val == pytest.approx(0.1)
    played_env.close()


def test_played_agent_takes_the_frame_of_its_resume_checkpoint(tmp_path):
    """Stopped at 400 of 1000 frames (8 envs: t 50), played with 1 env: ε at frame 400 = 0.55."""
    spec = decaying_dqn_spec(num_envs=8)
    run_dir, _, agent, env = saved_session(tmp_path, spec)
    env.clock.t = 50
    checkpoint.save(run_dir.resume_file("dqn_t0_s0"), {}, agent, env, with_memory=False)
    played, played_env = enjoy.trained_agent(spec, run_dir, "dqn_t0_s0", num_envs=1, render=False)
    assert played_env.clock.frame == 400
    assert played.algorithm.explore_var.val == pytest.approx(1.0 - 0.9 * 400 / 800)
    played_env.close()
