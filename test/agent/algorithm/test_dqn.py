import numpy as np
import pytest
import torch

from slm_lab.agent.agent import Agent
from slm_lab.agent.algorithm import ALGORITHMS, PLANNED_ALGORITHMS
from slm_lab.env import make_env
from slm_lab.experiment.control import Session
from slm_lab.experiment.run_data import RunDir
from slm_lab.spec.validate import load_spec_dict
from test.agent.algorithm.test_sarsa import set_linear_q


def dqn_spec(name="DQN", memory=None, net=None, max_frame=1000, num_envs=1, **algorithm):
    return {
        "name": "dqn",
        "agent": {"name": name,
                  "algorithm": {"name": name, "action_pdtype": "Argmax", "action_policy": "epsilon_greedy",
                                "explore_var_spec": {"name": "no_decay", "start_val": 0.0}, "gamma": 0.5,
                                **algorithm},
                  "memory": memory or {"name": "Replay", "batch_size": 3, "max_size": 10},
                  "net": {"type": "MLPNet", "hid_layers": [], "loss_spec": {"name": "MSELoss"},
                          "optim_spec": {"name": "SGD", "lr": 0.0}, **(net or {})}},
        "env": {"name": "CartPole-v0", "max_frame": max_frame, "num_envs": num_envs},
        "meta": {"eval_frequency": 500, "max_session": 1},
    }


def make_agent(name="DQN", **kw):
    spec = load_spec_dict(dqn_spec(name, **kw))
    return Agent(spec, make_env(spec.env, seed=0))


def three_transitions() -> dict[str, torch.Tensor]:
    """Online Q(s) = (s0, s1), target Q'(s) = (s1, s0 / 2), gamma 0.5, Q(s, a) = 1 in every row."""
    f = torch.tensor
    return {"states": f([[1.0, 0, 0, 0], [0, 1, 0, 0], [1, 1, 0, 0]]),
            "actions": f([0, 1, 1]), "rewards": f([1.0, 1.0, 0.0]),
            "next_states": f([[3.0, 2, 0, 0], [10, 10, 0, 0], [2, 4, 0, 0]]),
            "terminateds": f([False, True, False]), "truncateds": f([False, False, True])}


# row 0 (s' = (3, 2)): Vanilla max Q = 3 → y = 1 + .5·3 = 2.5; DQN max Q' = max(2, 1.5) = 2 → y = 2;
#   Double: argmax Q = 0, Q'[0] = 2 → y = 2
# row 1 terminal: y = r = 1 for all (its next state is never looked at)
# row 2 truncated, bootstraps from s' = (2, 4): Vanilla max Q = 4 → y = 2; DQN max Q' = max(4, 1) = 4
#   → y = 2; Double: argmax Q = 1, Q'[1] = 1 → y = .5
# MSE over errors y − 1: Vanilla (1.5² + 0 + 1²) / 3; DQN (1 + 0 + 1) / 3; Double (1 + 0 + .25) / 3
@pytest.mark.parametrize("name, targets, loss", [
    ("VanillaDQN", [2.5, 1.0, 2.0], 3.25 / 3),
    ("DQN", [2.0, 1.0, 2.0], 2.0 / 3),
    ("DoubleDQN", [2.0, 1.0, 0.5], 1.25 / 3),
])
def test_q_targets_by_hand(name, targets, loss):
    algo = make_agent(name).algorithm
    set_linear_q(algo.net, [[1, 0, 0, 0], [0, 1, 0, 0]])
    if name != "VanillaDQN":
        set_linear_q(algo.target_net, [[0, 1, 0, 0], [0.5, 0, 0, 0]])
    got, td_error = algo.calc_q_loss(three_transitions())
    assert got.item() == pytest.approx(loss)
    assert td_error.tolist() == pytest.approx([abs(y - 1) for y in targets])


def test_is_weights_scale_each_transition():
    algo = make_agent("DoubleDQN").algorithm
    set_linear_q(algo.net, [[1, 0, 0, 0], [0, 1, 0, 0]])
    set_linear_q(algo.target_net, [[0, 1, 0, 0], [0.5, 0, 0, 0]])
    batch = {**three_transitions(), "weights": torch.tensor([0.5, 1.0, 1.0])}
    # squared errors [1, 0, .25] weighted [.5, 1, 1]: (.5 + 0 + .25) / 3
    assert algo.calc_q_loss(batch)[0].item() == pytest.approx(0.75 / 3)


def test_truncated_transition_from_the_memory_bootstraps_from_the_final_obs():
    agent = make_agent("VanillaDQN", memory={"name": "Replay", "batch_size": 1, "max_size": 10})
    set_linear_q(agent.algorithm.net, [[1, 0, 0, 0], [0, 1, 0, 0]])
    final = np.array([[4.0, 2.0, 0, 0]], np.float32)
    agent.memory.update(np.ones((1, 4), np.float32), np.array([0]), np.array([0.0], np.float32), final,
                        np.array([False]), np.array([True]))
    agent.memory.update(np.zeros((1, 4), np.float32), np.array([0]), np.array([0.0], np.float32),
                        np.zeros((1, 4), np.float32), np.array([False]), np.array([False]))
    batch = agent.memory._gather(np.array([0]))
    # y = 0 + .5 · max Q(4, 2) = 2, not .5 · max Q(reset state 0) = 0; Q(s, a) = 1
    assert agent.algorithm.calc_q_loss(batch)[1].tolist() == pytest.approx([1.0])


def fill(net, value):
    with torch.no_grad():
        for p in net.parameters():
            p.fill_(value)


def test_polyak_update_weights_the_online_net():
    algo = make_agent(net={"update_type": "polyak", "polyak_coef": 0.1, "update_frequency": 1}).algorithm
    fill(algo.net, 1.0)
    fill(algo.target_net, 0.0)
    algo.clock.tick_step()
    algo.update()
    # target ← 0.1 · net + 0.9 · target = 0.1; again: 0.1 · 1 + 0.9 · 0.1 = 0.19
    assert all(torch.allclose(p, torch.tensor(0.1)) for p in algo.target_net.parameters())
    algo.clock.tick_step()
    algo.update()
    assert all(torch.allclose(p, torch.tensor(0.19)) for p in algo.target_net.parameters())


@pytest.mark.parametrize("num_envs, copied_at", [(1, [3, 6]), (2, [4, 6])])
def test_replace_update_every_update_frequency_frames(num_envs, copied_at):
    algo = make_agent(net={"update_type": "replace", "update_frequency": 3}, num_envs=num_envs).algorithm
    copied = []
    for _ in range(6 // num_envs):
        fill(algo.net, float(algo.clock.frame + num_envs))
        algo.clock.tick_step()
        algo.update()
        if next(algo.target_net.parameters()).flatten()[0].item() == algo.clock.frame:
            copied.append(algo.clock.frame)
    # frames 1..6 (or 2, 4, 6): a copy whenever a multiple of 3 frames was passed
    assert copied == copied_at


def test_training_iterations():
    agent = make_agent("DQN", training_iter=2, training_batch_iter=3, training_frequency=2,
                       training_start_step=2, memory={"name": "Replay", "batch_size": 2, "max_size": 10})
    z = np.zeros((1, 4), np.float32)
    opt_steps = []
    for _ in range(4):
        agent.update(z, np.array([0]), np.array([1.0], np.float32), z, np.array([False]), np.array([False]))
        opt_steps.append(agent.algorithm.clock.opt_step)
    # trains at 4 transitions only (after more than 2 seen, a multiple of 2): 2 batches × 3 steps
    assert opt_steps == [0, 0, 0, 6]


def test_registered():
    for name in ("VanillaDQN", "DQN", "DoubleDQN"):
        assert name in ALGORITHMS and name not in PLANNED_ALGORITHMS


def run_cartpole(tmp_path, name, memory, net_type="MLPNet", seed=42, training_iter=2):
    d = dqn_spec(name, memory=memory, max_frame=10_000,
                 net={"type": net_type, "hid_layers": [64], "hid_layers_activation": "selu", "clip_grad_val": 0.5,
                      "optim_spec": {"name": "Adam", "lr": 0.01},
                      "lr_scheduler_spec": {"name": "LinearToZero", "frame": 10_000},
                      "update_type": "replace", "update_frequency": 10},
                 action_pdtype="Categorical", action_policy="boltzmann", gamma=0.99,
                 explore_var_spec={"name": "linear_decay", "start_val": 5.0, "end_val": 0.5,
                                   "start_step": 0, "end_step": 4000},
                 training_batch_iter=2, training_iter=training_iter, training_frequency=4, training_start_step=32)
    d["meta"]["eval_frequency"] = 500
    return Session(load_spec_dict(d), RunDir.create("dqn", tmp_path), 0, 0, seed=seed).run()


def test_dqn_learns_cartpole(tmp_path):
    """The book's dqn_boltzmann_cartpole hyperparameters, cut to 10k frames; fixed seed."""
    metrics = run_cartpole(tmp_path, "DQN", {"name": "Replay", "batch_size": 32, "max_size": 10000})
    assert metrics["total_reward_ma"] > 100, metrics


def test_dueling_double_dqn_per_learns_cartpole(tmp_path):
    # half the DQN test's gradient steps (training_iter 1): seeds 42, 0, 1, 2, 3 gave
    # total_reward_ma 179.9, 168.8, 177.8, 180.3, 174.4 (2026-12-24)
    memory = {"name": "PrioritizedReplay", "alpha": 0.6, "epsilon": 0.0001, "batch_size": 32, "max_size": 10000}
    metrics = run_cartpole(tmp_path, "DoubleDQN", memory, net_type="DuelingMLPNet", training_iter=1)
    assert metrics["total_reward_ma"] > 100, metrics
