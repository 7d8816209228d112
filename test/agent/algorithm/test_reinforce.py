import math

import numpy as np
import pytest
import torch

from slm_lab.agent.agent import Agent
from slm_lab.env import make_env
from slm_lab.experiment.control import Session
from slm_lab.experiment.run_data import RunDir
from slm_lab.spec.validate import load_spec_dict


def spec_dict(center_return=False, max_frame=1000, memory="OnPolicyReplay", training_frequency=1, **env):
    return {
        "name": "rf",
        "agent": {"name": "Reinforce",
                  "algorithm": {"name": "Reinforce", "gamma": 0.5, "center_return": center_return,
                                "training_frequency": training_frequency,
                                "entropy_coef_spec": {"name": "no_decay", "start_val": 0.01}},
                  "memory": {"name": memory},
                  "net": {"type": "MLPNet", "hid_layers": [4], "optim_spec": {"name": "SGD", "lr": 0.0}}},
        "env": {"name": "CartPole-v0", "max_frame": max_frame, **env},
        "meta": {"eval_frequency": 500, "max_session": 1},
    }


def zero_policy_agent(**kw):
    spec = load_spec_dict(spec_dict(**kw))
    agent = Agent(spec, make_env(spec.env, seed=0))
    for p in agent.algorithm.net.parameters():
        torch.nn.init.zeros_(p)  # logits 0: log π(a|s) = log ½ for both actions, entropy log 2
    return agent


def feed_episode(agent, rewards):
    n = len(rewards)
    for t, r in enumerate(rewards):
        s = np.zeros((1, 4), np.float32)
        agent.memory.update(s, np.array([t % 2]), np.array([r], np.float32), s,
                            np.array([t == n - 1]), np.array([False]))


@pytest.mark.parametrize("center_return, expected", [
    # R = [1 + .5 + .25, 1 + .5, 1] = [1.75, 1.5, 1], mean 17/12
    # no baseline: -log(½)·17/12 − 0.01·log 2 = 0.693147·1.416667 − 0.006931
    (False, math.log(2) * 17 / 12 - 0.01 * math.log(2)),
    # centred returns sum to zero, leaving only the entropy bonus
    (True, -0.01 * math.log(2)),
])
def test_reinforce_loss_by_hand(center_return, expected):
    agent = zero_policy_agent(center_return=center_return)
    feed_episode(agent, [1.0, 1.0, 1.0])
    assert agent.algorithm.schedule.due(agent.memory)
    loss = agent.algorithm.train()
    assert loss.item() == pytest.approx(expected, abs=1e-6)
    assert agent.algorithm.entropy_bonus.entropy.item() == pytest.approx(math.log(2))


def test_reinforce_waits_for_a_finished_episode():
    agent = zero_policy_agent()
    feed_episode(agent, [1.0, 1.0])
    agent.memory.update(np.zeros((1, 4), np.float32), np.array([0]), np.array([1.0], np.float32),
                        np.zeros((1, 4), np.float32), np.array([False]), np.array([False]))
    assert agent.algorithm.schedule.due(agent.memory)  # the first episode finished; the open one waits
    agent.algorithm.train()
    assert agent.memory.heads.tolist() == [1]


def test_reinforce_learns_cartpole(tmp_path):
    """Book ch. 2 hyperparameters; fixed seed; a random policy scores about 22."""
    d = spec_dict(center_return=True, max_frame=20_000)
    d["agent"]["algorithm"].update(gamma=0.99, entropy_coef_spec={
        "name": "linear_decay", "start_val": 0.01, "end_val": 0.001, "start_step": 0, "end_step": 20000})
    d["agent"]["net"].update(hid_layers=[64], hid_layers_activation="selu",
                             optim_spec={"name": "Adam", "lr": 0.002})
    d["meta"]["eval_frequency"] = 1000
    spec = load_spec_dict(d)
    run_dir = RunDir.create("rf", tmp_path)
    metrics = Session(spec, run_dir, 0, 0, seed=42).run()
    assert metrics["total_reward_ma"] > 100, metrics


def test_reinforce_trains_on_continuous_actions():
    d = spec_dict(max_frame=400, memory="OnPolicyBatchReplay", training_frequency=50, num_envs=2)
    d["env"]["name"] = "Pendulum-v1"
    d["agent"]["net"]["optim_spec"] = {"name": "Adam", "lr": 0.01}
    spec = load_spec_dict(d)
    env = make_env(spec.env, seed=0)
    agent = Agent(spec, env)
    state = env.reset()
    before = [p.clone() for p in agent.algorithm.net.parameters()]
    for _ in range(50):
        action = agent.act(state)
        assert action.shape == (2, 1) and action.dtype == np.float32
        next_state, reward, terminated, truncated, info = env.step(action)
        agent.update(state, action, reward, info["final_obs"], terminated, truncated)
        state = next_state
    assert np.isfinite(agent.algorithm.loss.item()) and env.clock.opt_step == 1
    assert any(not torch.equal(a, b) for a, b in zip(before, agent.algorithm.net.parameters()))
