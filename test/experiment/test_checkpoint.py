"""Resume checkpoints of slm_lab/experiment/checkpoint.py: RNG states, save/load/restore, the memory opt-in."""

import fractions
import logging
import random

import numpy as np
import pytest
import torch

from slm_lab.agent.agent import Agent
from slm_lab.env import make_env
from slm_lab.experiment import checkpoint
from slm_lab.lib import util
from slm_lab.lib.error import LabError
from slm_lab.spec.validate import load_spec_dict
from test.agent.algorithm.test_dqn import dqn_spec
from test.experiment.test_control import spec as reinforce_spec


def draws():
    """A few numbers from each generator, Gaussians included (numpy and python cache one)."""
    return (torch.rand(3).tolist(), torch.randn(1).item(), np.random.rand(3).tolist(), np.random.randn(),
            [random.random() for _ in range(3)], random.gauss(0, 1))


def test_rng_state_round_trip_repeats_the_draws():
    util.set_random_seed(3)
    np.random.randn(), random.gauss(0, 1)  # one of a pair drawn: the cached Gaussian is part of the state
    state = checkpoint.rng_state()
    first = draws()
    assert draws() != first  # the generators moved on
    checkpoint.set_rng_state(state)
    assert draws() == first


def test_rng_state_survives_a_weights_only_load(tmp_path):
    util.set_random_seed(4)
    torch.save(checkpoint.rng_state(), tmp_path / "rng.pt")
    first = draws()
    checkpoint.set_rng_state(torch.load(tmp_path / "rng.pt", weights_only=True))
    assert draws() == first


def dqn(seed):
    """A DQN agent on CartPole with a replay memory, Adam (so training moves the weights) and exploration."""
    spec = load_spec_dict(dqn_spec(memory={"name": "Replay", "batch_size": 4, "max_size": 64},
                                   net={"optim_spec": {"name": "Adam", "lr": 0.01}},
                                   explore_var_spec={"name": "no_decay", "start_val": 0.5}))
    util.set_random_seed(seed)
    env = make_env(spec.env, seed)
    return Agent(spec, env), env


def rollout(agent, env, steps):
    state = env.reset()
    for _ in range(steps):
        action = agent.act(state)
        next_state, reward, terminated, truncated, info = env.step(action)
        agent.update(state, action, reward, info["final_obs"], terminated, truncated)
        state = next_state
    return state


def params(agent):
    return {k: v.clone() for k, v in agent.algorithm.state_dict()["nets"]["net"].items()}


def test_save_load_restore_puts_agent_env_and_memory_back(tmp_path):
    agent, env = dqn(seed=0)
    state = rollout(agent, env, 40)
    assert agent.algorithm.clock.opt_step > 0  # it trained: the weights differ from a fresh agent's
    path = tmp_path / "model" / "a_t0_s0_resume.pt"
    checkpoint.save(path, {"best_ma": 12.5, "frame": env.clock.frame}, agent, env, with_memory=True)
    assert [p.name for p in path.parent.iterdir()] == [path.name]  # atomic: no temp file left
    # what the original does next, from the saved moment: acts and memory samples use the global RNGs
    actions = [agent.act(state).tolist() for _ in range(5)]
    idxs = agent.memory.sample_idxs(8).tolist()

    fresh, fresh_env = dqn(seed=1)
    assert any(not torch.equal(a, b) for a, b in zip(params(fresh).values(), params(agent).values()))
    session = checkpoint.restore(checkpoint.load(path), fresh, fresh_env)
    assert session == {"best_ma": 12.5, "frame": 40}
    for key, value in params(agent).items():
        assert torch.equal(params(fresh)[key], value), key
    target = fresh.algorithm.target_net.state_dict()
    assert all(torch.equal(target[k], v) for k, v in agent.algorithm.target_net.state_dict().items())
    assert fresh.algorithm.optims["net"].optim.state_dict()["state"][0]["step"] == \
        agent.algorithm.optims["net"].optim.state_dict()["state"][0]["step"]
    assert fresh_env.clock.state_dict()["frame"] == 40 and fresh_env.clock.epi == env.clock.epi
    assert (fresh.memory.size, fresh.memory.head, fresh.memory.seen_size) == \
        (agent.memory.size, agent.memory.head, agent.memory.seen_size)
    saved = {k: v.copy() for k, v in agent.memory.buffers.items()}
    # the resumed run resets its envs: the newest row's unfinished episodes end there, truncated
    newest = (agent.memory.head - 1) % agent.memory.rows
    cut = ~(saved["terminateds"][newest] | saved["truncateds"][newest])
    assert cut.any()
    saved["final_states"][newest, cut] = agent.memory.latest_next[cut]
    saved["truncateds"][newest, cut] = True
    for key, buffer in saved.items():
        np.testing.assert_array_equal(fresh.memory.buffers[key], buffer, err_msg=key)
    # and the RNGs are back at the saved moment: the restored agent makes the same draws
    assert [fresh.act(state).tolist() for _ in range(5)] == actions
    assert fresh.memory.sample_idxs(8).tolist() == idxs


def test_without_memory_the_replay_memory_restarts_empty(tmp_path):
    agent, env = dqn(seed=0)
    rollout(agent, env, 20)
    path = tmp_path / "resume.pt"
    checkpoint.save(path, {"frame": 20}, agent, env, with_memory=False)
    state = checkpoint.load(path)
    assert state["memory"] is None and state["env"]["clock"]["frame"] == 20
    fresh, fresh_env = dqn(seed=1)
    checkpoint.restore(state, fresh, fresh_env)
    assert fresh.memory.size == 0 and fresh_env.clock.frame == 20
    assert all(torch.equal(params(fresh)[k], v) for k, v in params(agent).items())


def test_an_on_policy_memory_is_not_checkpointed(tmp_path):
    spec = reinforce_spec(1, seed=0)
    env = make_env(spec.env, 0)
    agent = Agent(spec, env)
    rollout(agent, env, 3)  # part of an episode in the on-policy batch
    checkpoint.save(tmp_path / "resume.pt", {}, agent, env, with_memory=True)
    assert checkpoint.load(tmp_path / "resume.pt")["memory"] is None


def test_a_memory_over_the_limit_is_skipped_and_says_so(tmp_path, monkeypatch, caplog):
    agent, env = dqn(seed=0)
    rollout(agent, env, 10)
    monkeypatch.setattr(checkpoint, "MAX_MEMORY_BYTES", agent.memory.nbytes - 1)
    root = logging.getLogger("slm_lab")  # the lab's loggers do not propagate to pytest's root handler
    root.addHandler(caplog.handler)
    try:
        checkpoint.save(tmp_path / "resume.pt", {}, agent, env, with_memory=True)
    finally:
        root.removeHandler(caplog.handler)
    assert checkpoint.load(tmp_path / "resume.pt")["memory"] is None
    assert "not checkpointed" in caplog.text
    monkeypatch.setattr(checkpoint, "MAX_MEMORY_BYTES", agent.memory.nbytes)  # at the limit: kept
    checkpoint.save(tmp_path / "resume.pt", {}, agent, env, with_memory=True)
    assert checkpoint.load(tmp_path / "resume.pt")["memory"]["counters"]["size"] == 10


def test_load_a_missing_file_is_a_lab_error(tmp_path):
    with pytest.raises(LabError, match="no checkpoint to resume from: .*resume.pt does not exist"):
        checkpoint.load(tmp_path / "resume.pt")


def test_load_refuses_a_file_that_would_run_code(tmp_path):
    path = tmp_path / "resume.pt"
    torch.save({"session": {"best_ma": fractions.Fraction(1, 2)}}, path)  # a pickled class, not plain data
    assert torch.load(path, weights_only=False)["session"]["best_ma"] == 0.5  # a readable file, but unsafe
    with pytest.raises(LabError, match="resume.pt is corrupt or unreadable"):
        checkpoint.load(path)
