import numpy as np
import pytest
import torch

from slm_lab.agent.memory.sil import SILReplay, SILReplayKeys


def rollout(rewards, dones):
    T, n = np.shape(rewards)
    states = torch.arange(T * n, dtype=torch.float32).reshape(T, n, 1)
    return {"states": states, "actions": torch.zeros(T, n, dtype=torch.long),
            "rewards": torch.tensor(rewards, dtype=torch.float32), "dones": torch.tensor(dones)}


def test_returns_of_episodes_split_over_rollouts():
    replay = SILReplay(SILReplayKeys(batch_size=2, max_size=100), gamma=0.5)
    # env 0 finishes at step 1 of the first rollout; env 1 only at step 0 of the second
    replay.add(rollout([[1, 1], [1, 1]], [[False, False], [True, False]]))
    assert replay.size == 2  # env 0's 2 steps: R = [1 + 0.5·1, 1] = [1.5, 1]
    assert np.allclose(replay.buffers["rets"][:2], [1.5, 1.0])
    replay.add(rollout([[2, 2], [1, 1]], [[False, True], [False, False]]))
    # env 1's episode spans both: rewards [1, 1, 2] → R = [1 + 0.5·2, 1 + 0.5·2, 2] = [2, 2, 2]
    assert replay.size == 5
    assert np.allclose(sorted(replay.buffers["rets"][2:5]), [2.0, 2.0, 2.0])
    # env 0's second episode (rewards 2, 1) is unfinished: kept as a tail, not in the buffer
    assert replay.tail_len.tolist() == [2, 1]


def test_lengths_limit_an_episodic_batch():
    replay = SILReplay(SILReplayKeys(batch_size=1, max_size=100), gamma=1.0)
    replay.add(rollout([[1, 1], [1, 1]], [[True, False], [False, True]]), lengths=np.array([1, 2]))
    assert replay.size == 3 and replay.tail_len.tolist() == [0, 0]
    assert sorted(replay.buffers["rets"][:3].tolist()) == [1.0, 1.0, 2.0]


def test_cer_puts_the_newest_last():
    replay = SILReplay(SILReplayKeys(batch_size=4, max_size=100, use_cer=True), gamma=1.0)
    replay.add(rollout([[1.0]] * 6, [[False]] * 5 + [[True]]))
    batch = replay.sample()
    assert batch["states"][-1].item() == pytest.approx(5.0)
