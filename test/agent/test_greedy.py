"""Greedy actions (slm_lab/agent/greedy.py) against hand-computed values: nets whose heads output
their biases whatever the state."""

import math

import numpy as np
import pytest
import torch

from slm_lab.agent.greedy import GreedyActor, ObsNormalizer
from slm_lab.env.normalize import RunningNorm
from test.agent.algorithm.learning import cartpole_spec, make_agent

NET = {"type": "MLPNet", "hid_layers": [4], "optim_spec": {"name": "Adam", "lr": 1e-3}}
PPO = {"name": "PPO", "clip_eps_spec": {"name": "no_decay", "start_val": 0.2}, "time_horizon": 8,
       "minibatch_size": 8, "training_epoch": 1}
REPLAY = {"name": "Replay", "batch_size": 8, "max_size": 100}


def greedy(algorithm: dict, env: str, biases: list[list[float]], net: dict = NET, memory: dict | None = None,
           states: int = 3) -> np.ndarray:
    agent = make_agent(cartpole_spec(algorithm, net, memory, max_frame=100, num_envs=1, env=env))
    actor = GreedyActor(agent.algorithm)
    with torch.no_grad():
        for head, bias in zip(actor.net.heads, biases, strict=True):
            head.weight.zero_()
            head.bias.copy_(torch.tensor(bias))
    obs = np.random.default_rng(0).normal(size=(states, *agent.algorithm.env.state_dim)).astype(np.float32)
    return actor.act(obs)


def test_discrete_policy_takes_the_largest_logit():
    assert greedy(PPO, "CartPole-v1", [[0.2, 0.7]]).tolist() == [1, 1, 1]


def test_dqn_takes_the_largest_q_value():
    dqn = {"name": "DQN", "action_policy": "epsilon_greedy",
           "explore_var_spec": {"name": "no_decay", "start_val": 1.0}}  # ε 1 would act at random
    assert greedy(dqn, "CartPole-v1", [[3.0, 1.0]], memory=REPLAY).tolist() == [0, 0, 0]


def test_shared_actor_critic_reads_the_logits_not_the_value():
    # heads [logits, V]: V 9 is no action
    assert greedy(PPO, "CartPole-v1", [[0.2, -0.1], [9.0]], net={**NET, "shared": True}).tolist() == [0, 0, 0]


@pytest.mark.parametrize("loc, action", [(-0.5, -0.5), (3.0, 2.0)])  # Pendulum's Box is [-2, 2]: clipped
def test_normal_policy_takes_its_mean_within_the_box(loc, action):
    assert greedy(PPO, "Pendulum-v1", [[loc], [0.3]]).tolist() == [[action]] * 3


def test_beta_policy_takes_its_mean_on_the_box():
    # α = 1 + softplus(1) = 2.3132617, β = 1 + softplus(0) = 1.6931472, mean α/(α+β) = 0.5773903,
    # on [-2, 2]: -2 + 4 · 0.5773903 = 0.3095612
    out = greedy({**PPO, "action_pdtype": "Beta"}, "Pendulum-v1", [[1.0], [0.0]])
    assert out == pytest.approx(np.full((3, 1), 0.3095612), abs=1e-6)


def test_sac_squashes_its_mean():
    # center 0, scale 2: 2 · tanh(0.5) = 0.9242343
    out = greedy({"name": "SoftActorCritic"}, "Pendulum-v1", [[0.5], [-1.0]], memory=REPLAY)
    assert out == pytest.approx(np.full((3, 1), 2 * math.tanh(0.5)), abs=1e-6)


def test_obs_normalizer_is_the_envs_normalisation():
    norm = RunningNorm((2,))
    norm.load_state_dict({"mean": [1.0, -2.0], "var": [4.0, 1.0], "count": 5.0})
    x = np.array([[3.0, 0.0], [100.0, -2.0]], np.float32)
    # (3 - 1) / 2 = 1, (0 + 2) / 1 = 2; (100 - 1) / 2 = 49.5 clipped to 10, 0
    out = ObsNormalizer(norm, keep_uint8=False)(torch.from_numpy(x))
    assert out.numpy() == pytest.approx(np.array([[1.0, 2.0], [10.0, 0.0]]), abs=1e-6)
    assert out.numpy() == pytest.approx(norm.normalize(x), abs=1e-6)
    images = torch.zeros((1, 4, 84, 84), dtype=torch.uint8)
    assert ObsNormalizer(None, keep_uint8=True)(images).dtype == torch.uint8  # the ConvNet scales them
    assert ObsNormalizer(None, keep_uint8=False)(images.double()).dtype == torch.float32
