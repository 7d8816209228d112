"""Sync or async vectorisation as v5 chooses it: 8+ copies of a heavy env step in workers."""

import multiprocessing as mp

import numpy as np
import pytest
from gymnasium.vector import AsyncVectorEnv, SyncVectorEnv

from slm_lab.env import make_env
from slm_lab.env.vector import uses_async
from slm_lab.spec.sections import EnvSpec
from test.env.test_base import _env


def test_choice_follows_v5():
    assert uses_async("Hopper-v5", 8, None)
    assert not uses_async("Hopper-v5", 7, None)  # fewer copies than v5's threshold
    assert not uses_async("Hopper-v5", 8, "rgb_array")  # enjoy@ renders the first copy
    assert not uses_async("CartPole-v1", 16, None) and not uses_async("LunarLander-v3", 16, None)
    assert not uses_async(None, 16, None)  # an env class named as module:Class
    assert not uses_async("SlmTestCount-v0", 16, None)  # registered as a callable


def test_async_env_behaves_as_the_sync_one():
    pytest.importorskip("mujoco")
    runs = {}
    for n in (8, 7):  # 7 copies stay sync: compare the first 7 of 8 async copies with them
        env = _env("InvertedPendulum-v5", num_envs=n, seed=3)
        assert isinstance(env.u_env, AsyncVectorEnv if n == 8 else SyncVectorEnv)
        states, rewards, finals = [env.reset()], [], []
        for t in range(40):
            state, reward, terminated, truncated, info = env.step(np.full((n, 1), 0.5 if t % 2 else -0.5))
            states.append(state)
            rewards.append(reward)
            finals.append(info["final_obs"])
        runs[n] = [np.stack(x)[:, :7] for x in (states, rewards, finals)], env.recent_returns()
        env.close()
    for a, b in zip(runs[8][0], runs[7][0]):
        np.testing.assert_array_equal(a, b)
    assert runs[8][1].size >= 8 and runs[7][1].size >= 7  # episodes ended and were counted


def test_daemonic_process_stays_sync(monkeypatch):
    monkeypatch.setattr(mp.current_process(), "daemon", True)  # as a session of a multi-session trial
    assert not uses_async("Hopper-v5", 8, None)


def test_async_frame_stack_depth_known_without_the_copies():
    pytest.importorskip("mujoco")
    env = make_env(EnvSpec(name="Hopper-v5", num_envs=8, max_frame=100, frame_op="concat", frame_op_len=2))
    assert isinstance(env.u_env, AsyncVectorEnv)
    assert env.frame_op_len == 2 and env.reset().shape == (8, 22)  # Hopper observes 11 numbers
    env.close()
