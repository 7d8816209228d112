"""Where algorithms build nets: spectral_norm on SAC's and CrossQ's critics, and a PPO whose
actor and critic arcs differ, trained one step on CartPole."""

import math

import pytest
import torch

from test.agent.algorithm.learning import cartpole_spec, make_agent

NET = {"type": "MLPNet", "hid_layers": [16, 16], "optim_spec": {"name": "Adam", "lr": 1e-3},
       "update_type": "polyak", "polyak_coef": 0.5}
MEMORY = {"name": "Replay", "batch_size": 8, "max_size": 100}


def wrapped(net) -> bool:
    return hasattr(net.body[2], "weight_orig") and not hasattr(net.body[0], "weight_orig")


def test_sac_spectral_norm_wraps_critics_and_targets_alike():
    algorithm = {"name": "SoftActorCritic", "action_pdtype": "Categorical", "spectral_norm": True}
    alg = make_agent(cartpole_spec(algorithm, NET, MEMORY, max_frame=100)).algorithm
    assert all(wrapped(n) for n in (alg.q1_net, alg.q2_net, alg.target_q1_net, alg.target_q2_net))
    assert not hasattr(alg.net.body[2], "weight_orig")  # the policy is left as it is
    # the optimiser trains the wrapped layer's weight_orig
    params = {id(p) for g in alg.optims["q1_net"].optim.param_groups for p in g["params"]}
    assert id(alg.q1_net.body[2].weight_orig) in params
    # polyak 0.5 pairs the wrapped layers: target <- 0.5 online + 0.5 target
    old = alg.target_q1_net.body[2].weight_orig.detach().clone()
    with torch.no_grad():
        alg.q1_net.body[2].weight_orig.add_(1.0)
    alg.update_targets()
    expected = 0.5 * (alg.q1_net.body[2].weight_orig + old)
    assert torch.allclose(alg.target_q1_net.body[2].weight_orig, expected)


def test_crossq_spectral_norm_wraps_its_critics():
    algorithm = {"name": "CrossQ", "action_pdtype": "Categorical", "spectral_norm": True}
    alg = make_agent(cartpole_spec(algorithm, NET, MEMORY, max_frame=100)).algorithm
    assert wrapped(alg.q1_net) and wrapped(alg.q2_net)


def test_ppo_with_separate_actor_and_critic_arcs_trains():
    def arc(width):
        return {"modules": {"body": {"Sequential": [{"LazyLinear": {"out_features": width}}, {"Tanh": None}]}},
                "graph": {"input": "x", "modules": {"body": ["x"]}, "output": "body"}}
    net = {"type": "TorchArcNet", "shared": False, "actor_arc": arc(8), "critic_arc": arc(32),
           "lr_scheduler_spec": {"name": "LinearToMin", "frame": 1000, "min_factor": 0.5}}
    algorithm = {"name": "PPO", "time_horizon": 8, "minibatch_size": 8, "training_epoch": 1}
    agent = make_agent(cartpole_spec(algorithm, net, num_envs=2, max_frame=1000))
    alg, env = agent.algorithm, agent.algorithm.env
    assert alg.net.heads[0].in_features == 8 and alg.critic_net.heads[0].in_features == 32
    state, loss = env.reset(), float("nan")
    while math.isnan(loss):
        action = agent.act(state)
        next_state, reward, terminated, truncated, info = env.step(action)
        loss = float(agent.update(state, action, reward, info["final_obs"], terminated, truncated))
        state = next_state
    assert math.isfinite(loss)
    # 16 frames: lr = 1e-3 * max(0.5, 1 - 0.5 * 16 / 1000) = 0.992e-3
    assert alg.optims["critic_net"].optim.param_groups[0]["lr"] == alg.optims["net"].optim.param_groups[0]["lr"]
    assert alg.clock.frame == 16
    assert alg.optims["net"].optim.param_groups[0]["lr"] == pytest.approx(0.992e-3)
