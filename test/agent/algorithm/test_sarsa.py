import numpy as np
import pytest
import torch

from slm_lab.agent.agent import Agent
from slm_lab.agent.algorithm import ALGORITHMS, PLANNED_ALGORITHMS
from slm_lab.env import make_env
from slm_lab.experiment.control import Session
from slm_lab.experiment.run_data import RunDir
from slm_lab.spec.validate import load_spec_dict


def sarsa_spec(max_frame=1000, training_frequency=4, epsilon=0.0, num_envs=1, net=None, **algorithm):
    return {
        "name": "sarsa",
        "agent": {"name": "SARSA",
                  "algorithm": {"name": "SARSA", "action_pdtype": "Argmax", "action_policy": "epsilon_greedy",
                                "explore_var_spec": {"name": "no_decay", "start_val": epsilon},
                                "gamma": 0.5, "training_frequency": training_frequency, **algorithm},
                  "memory": {"name": "OnPolicyBatchReplay"},
                  "net": net or {"type": "MLPNet", "hid_layers": [], "loss_spec": {"name": "MSELoss"},
                                 "optim_spec": {"name": "SGD", "lr": 0.0}}},
        "env": {"name": "CartPole-v0", "max_frame": max_frame, "num_envs": num_envs},
        "meta": {"eval_frequency": 500, "max_session": 1},
    }


def set_linear_q(net, weight):
    """Q(s) = W s with no bias: the net is one Linear head (hid_layers [])."""
    with torch.no_grad():
        net.heads[0].weight.copy_(torch.tensor(weight, dtype=torch.float32))
        net.heads[0].bias.zero_()


def s(x0, x1):
    return np.array([[x0, x1, 0.0, 0.0]], np.float32)


def test_registered():
    assert "SARSA" in ALGORITHMS and "SARSA" not in PLANNED_ALGORITHMS


def test_sarsa_target_by_hand():
    spec = load_spec_dict(sarsa_spec())
    agent = Agent(spec, make_env(spec.env, seed=0))
    set_linear_q(agent.algorithm.net, [[1, 0, 0, 0], [0, 1, 0, 0]])  # Q(s) = (s0, s1)
    no = np.array([False])
    # (state, action, reward, next_state, terminated, truncated); gamma 0.5, epsilon 0 (greedy)
    steps = [(s(1, 0), 0, 1.0, s(2, 3), no, no),            # a' = 1 from the batch: y = 1 + .5·3 = 2.5
             (s(2, 3), 1, 1.0, s(9, 9), ~no, no),           # terminal: y = 1
             (s(0, 1), 1, 0.0, s(5, 1), no, ~no),           # truncated: a' = argmax Q(5, 1) = 0, y = .5·5 = 2.5
             (s(6, 1), 1, 2.0, s(4, 6), no, no)]            # last step: a' = argmax Q(4, 6) = 1, y = 2 + .5·6 = 5
    for st, a, r, ns, te, tr in steps:
        agent.memory.update(st, np.array([a]), np.array([r], np.float32), ns, te, tr)
    assert agent.algorithm.schedule.due(agent.memory)
    # Q(s, a) = [1, 3, 1, 1]; errors [1.5, -2, 1.5, 4]; MSE = (2.25 + 4 + 2.25 + 16) / 4 = 6.125
    assert agent.algorithm.train().item() == pytest.approx(6.125)


def test_sarsa_learns_cartpole(tmp_path):
    """The v5 benchmark's hyperparameters (num_envs 4, tanh [128], RMSprop); fixed seed."""
    net = {"type": "MLPNet", "hid_layers": [128], "hid_layers_activation": "tanh", "clip_grad_val": 0.344,
           "loss_spec": {"name": "MSELoss"}, "optim_spec": {"name": "RMSprop", "lr": 0.0087}}
    d = sarsa_spec(max_frame=40_000, training_frequency=32, num_envs=4, net=net, gamma=0.99,
                   explore_var_spec={"name": "linear_decay", "start_val": 1.0, "end_val": 0.055,
                                     "start_step": 0, "end_step": 10000})
    d["meta"]["eval_frequency"] = 1000
    spec = load_spec_dict(d)
    metrics = Session(spec, RunDir.create("sarsa", tmp_path), 0, 0, seed=42).run()
    # a random policy scores about 22; the mean over all 40 checkpoints, early ones included, was
    # 107 to 140 over seeds 0-4 (a robust measure, unlike the last checkpoint's return)
    assert metrics["total_reward_ma"] > 90, metrics


def test_an_exploring_policy_without_its_schedule_is_a_spec_error():
    from slm_lab.lib.error import LabError
    from slm_lab.spec.validate import load_spec_dict

    spec = sarsa_spec(action_policy="boltzmann")
    del spec["agent"]["algorithm"]["explore_var_spec"]
    with pytest.raises(LabError, match="action_policy 'boltzmann' needs explore_var_spec"):
        load_spec_dict(spec)
