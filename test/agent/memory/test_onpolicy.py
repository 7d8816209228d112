from types import SimpleNamespace

import numpy as np
import pytest

from slm_lab.agent.memory.onpolicy import OnPolicyBatchReplay, OnPolicyReplay


def make(cls, num_envs, **kw):
    return cls(cls.Spec(name=cls.__name__), SimpleNamespace(num_envs=num_envs), **kw)


def step(memory, t, terminated, truncated=None, num_envs=2):
    """Store step t: states hold t (and the env index) so rows can be traced after sampling."""
    state = np.stack([np.array([t, i], dtype=np.float32) for i in range(num_envs)])
    trunc = np.zeros(num_envs, bool) if truncated is None else np.asarray(truncated)
    memory.update(state, np.arange(num_envs), np.full(num_envs, float(t)), state + 1,
                  np.asarray(terminated), trunc)


def test_batch_replay_counts_vector_steps_and_grows_past_its_first_capacity():
    memory = make(OnPolicyBatchReplay, 2, capacity=2)
    assert OnPolicyBatchReplay.unit == "step"
    for t in range(3):
        assert memory.count == t
        step(memory, t, [False, t == 1], [t == 2, False])
    assert memory.count == 3 and memory.capacity == 4
    batch = memory.sample()
    assert batch["states"].shape == (3, 2, 2)
    assert batch["rewards"][:, 0].tolist() == [0.0, 1.0, 2.0]
    assert batch["dones"].tolist() == [[False, False], [False, True], [True, False]]
    assert memory.count == 0


def test_episodic_replay_counts_episodes_and_keeps_unfinished_tails():
    memory = make(OnPolicyReplay, 2)
    assert OnPolicyReplay.unit == "episode"
    # env 0 ends an episode at t=1; env 1 at t=2; so 2 episodes are done after t=2
    for t, term in enumerate([[False, False], [True, False], [False, True]]):
        assert memory.count == int(t == 2)
        step(memory, t, term)
    assert memory.count == 2
    batch = memory.sample()
    assert memory.count == 0
    # env 0: t=0,1 finished, t=2 unfinished; env 1: t=0..2 finished
    assert batch["valid"].tolist() == [[True, True], [True, True], [False, True]]
    # env 0's unfinished step t=2 moved to the top of its column and continues there
    assert memory.heads.tolist() == [1, 0]
    assert memory.buffers["states"][0, 0].tolist() == [2.0, 0.0]
    step(memory, 3, [True, True])
    batch = memory.sample()
    assert batch["valid"].tolist() == [[True, True], [True, False]]
    assert batch["rewards"][:, 0].tolist() == [2.0, 3.0]  # env 0's episode t=2,3
    assert batch["rewards"][0, 1].item() == 3.0


def test_episodic_replay_grows_past_its_first_capacity():
    memory = make(OnPolicyReplay, 1)
    for t in range(1500):
        step(memory, t, [t == 1499], num_envs=1)
    batch = memory.sample()
    assert batch["valid"].sum().item() == 1500
    assert batch["rewards"][-1, 0].item() == pytest.approx(1499.0)
