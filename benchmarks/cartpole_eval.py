"""The evaluation protocol both sides of the CartPole and Pendulum benchmarks share."""

from __future__ import annotations

import time
from collections.abc import Callable

import gymnasium as gym
import numpy as np

EVAL_EPISODES = 10


def evaluate(act: Callable[[np.ndarray], int], seed: int, env_id: str = "CartPole-v1") -> float:
    """Mean return of EVAL_EPISODES deterministic (greedy) episodes on fresh seeded envs."""
    env, returns = gym.make(env_id), []
    for i in range(EVAL_EPISODES):
        obs, _ = env.reset(seed=10_000 + seed * 100 + i)
        done, total = False, 0.0
        while not done:
            obs, reward, terminated, truncated, _ = env.step(act(obs))
            total += reward
            done = terminated or truncated
        returns.append(total)
    return float(np.mean(returns))


def learn_sb3(model, steps: int, seed: int, env_id: str = "CartPole-v1") -> tuple[float, float]:
    """Wall time of a Stable-Baselines3 model's `learn`, and its greedy evaluation return."""
    start = time.perf_counter()
    model.learn(total_timesteps=steps)
    wall = time.perf_counter() - start
    discrete = isinstance(model.action_space, gym.spaces.Discrete)

    def act(obs):
        action = model.predict(obs, deterministic=True)[0]
        return int(action) if discrete else action

    return wall, evaluate(act, seed, env_id)
