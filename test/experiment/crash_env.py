"""A tiny env for control tests: its episodes last 5 steps; it crashes on seed 1001."""

import gymnasium as gym
import numpy as np


class CrashOnSeed1001(gym.Env):
    observation_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
    action_space = gym.spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        if seed == 1001:
            raise RuntimeError(f"crash on purpose (seed {seed})")
        self.t = 0
        return np.zeros(2, np.float32), {}

    def step(self, action):
        self.t += 1
        return np.full(2, self.t / 5, np.float32), float(action), self.t >= 5, False, {}


class NanReward(CrashOnSeed1001):
    """Rewards turn NaN after 300 steps: a diverging run in miniature."""

    def reset(self, *, seed=None, options=None):
        self.steps = getattr(self, "steps", 0)
        return super().reset(seed=seed, options=options)

    def step(self, action):
        self.steps += 1
        obs, reward, terminated, truncated, info = super().step(action)
        return obs, float("nan") if self.steps > 300 else reward, terminated, truncated, info
