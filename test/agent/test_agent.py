"""Agent: builds the memory and algorithm its spec names; act, update (store, train, update) and save/load wiring."""

import numpy as np
import torch

from slm_lab.agent.agent import Agent
from slm_lab.agent.algorithm import Random, Reinforce
from slm_lab.agent.memory import OnPolicyBatchReplay, OnPolicyReplay

from test.agent.algorithm.learning import cartpole_spec, make_agent


def random_agent(num_envs: int = 2, training_frequency: int = 2, **meta) -> Agent:
    spec = cartpole_spec({"name": "Random", "training_frequency": training_frequency}, net={},
                         memory={"name": "OnPolicyBatchReplay"}, max_frame=1000, num_envs=num_envs)
    spec["meta"].update(meta)
    return make_agent(spec)


def reinforce_agent(seed: int = 0) -> Agent:
    net = {"type": "MLPNet", "hid_layers": [4], "optim_spec": {"name": "Adam", "lr": 0.01}}
    spec = cartpole_spec({"name": "Reinforce"}, net, memory={"name": "OnPolicyReplay"}, max_frame=1000, num_envs=1)
    return make_agent(spec, seed)


def env_step(agent: Agent, state: np.ndarray) -> tuple:
    """One act and env step; the arguments of agent.update and the next state."""
    action = agent.act(state)
    next_state, reward, terminated, truncated, info = agent.algorithm.env.step(action)
    return (state, action, reward, info["final_obs"], terminated, truncated), next_state


def test_agent_builds_the_memory_and_algorithm_its_spec_names():
    agent = random_agent()
    assert isinstance(agent.memory, OnPolicyBatchReplay) and isinstance(agent.algorithm, Random)
    assert agent.algorithm.memory is agent.memory and agent.memory.env is agent.algorithm.env
    assert agent.algorithm.schedule.unit == "step" and agent.algorithm.schedule.every == 2  # training_frequency
    assert agent.metrics.algorithm is agent.algorithm and agent.metrics.env is agent.algorithm.env
    agent = reinforce_agent()
    assert isinstance(agent.memory, OnPolicyReplay) and isinstance(agent.algorithm, Reinforce)
    assert set(agent.algorithm.nets) == {"net"}


def test_rigorous_eval_gives_separate_eval_metrics():
    assert not random_agent().metrics.separate_eval
    assert not random_agent(rigorous_eval=0).metrics.separate_eval
    assert random_agent(rigorous_eval=2).metrics.separate_eval


def test_act_returns_the_algorithm_action_per_env():
    agent = random_agent(num_envs=3)
    state = agent.algorithm.env.reset()
    calls = []
    agent.algorithm.act = lambda s: calls.append(s) or np.array([1, 0, 1])
    assert agent.act(state).tolist() == [1, 0, 1] and calls[0] is state


def test_update_stores_then_trains_then_updates_and_returns_the_loss():
    agent = random_agent()
    calls, loss = [], torch.tensor(0.5)
    store = agent.memory.update
    agent.memory.update = lambda *batch: calls.append(("memory.update", batch)) or store(*batch)
    agent.algorithm.train = lambda: calls.append(("train", agent.memory.head)) or loss
    agent.algorithm.update = lambda: calls.append(("update", None))
    batch, _ = env_step(agent, agent.algorithm.env.reset())
    assert agent.update(*batch) is loss
    assert [c[0] for c in calls] == ["memory.update", "train", "update"]
    assert all(a is b for a, b in zip(calls[0][1], batch, strict=True))
    assert calls[1][1] == 1  # train ran after the transition was stored


def test_update_loop_trains_every_training_frequency_steps():
    agent = random_agent(num_envs=2, training_frequency=2)
    state, heads = agent.algorithm.env.reset(), []
    for _ in range(5):
        batch, state = env_step(agent, state)
        loss = agent.update(*batch)
        heads.append(agent.memory.head)
    assert torch.isnan(loss) and heads == [1, 0, 1, 0, 1]  # Random sampled (cleared) at each second step
    assert agent.algorithm.env.clock.frame == 10


def test_save_and_load_go_through_the_algorithm(tmp_path):
    agent, other = reinforce_agent(0), reinforce_agent(1)
    prepath = str(tmp_path / "rf_t0_s0")
    agent.save(prepath)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rf_t0_s0_net_model.pt", "rf_t0_s0_net_optim.pt"]
    weights = [p.detach().clone() for p in agent.algorithm.net.parameters()]
    assert not all(torch.equal(a, b) for a, b in zip(weights, other.algorithm.net.parameters()))
    other.load(prepath)
    assert all(torch.equal(a, b) for a, b in zip(weights, other.algorithm.net.parameters()))
