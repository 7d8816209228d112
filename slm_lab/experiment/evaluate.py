"""Playing episodes without training: rigorous eval checkpoints, `enjoy@` and `eval@`."""

from __future__ import annotations

import numpy as np
import torch

from slm_lab.env import Env, make_env

EVAL_SEED_OFFSET = 1_000_003  # eval envs never replay the training envs' episodes


@torch.no_grad()
def run_episodes(agent, env: Env, episodes: int, render: bool = False) -> tuple[list[float], list[np.ndarray]]:
    """Act in `env` until `episodes` episodes finished; their raw returns (and env 0's frames)."""
    returns, frames = [], []
    state = env.reset()
    while len(returns) < episodes:
        if render:
            frames.append(env.u_env.envs[0].render())
        state, _, terminated, truncated, _ = env.step(agent.act(state))
        for i in np.flatnonzero(terminated | truncated):
            returns.append(float(env.last_returns[i]))
    return returns[:episodes], frames


class RigorousEval:
    """`meta.rigorous_eval` episodes in a separate env at each eval checkpoint (the book's eval).

    The eval env shares the training env's observation statistics but never updates them.
    """

    def __init__(self, spec, seed: int, train_env: Env):
        self.episodes = spec.meta.rigorous_eval
        self.train_env = train_env
        self.env = make_env(spec.env, seed + EVAL_SEED_OFFSET, training=False)
        if self.env.obs_norm is not None:
            self.env.obs_norm.frozen = True

    def __call__(self, agent) -> float:
        if self.env.obs_norm is not None:
            self.env.obs_norm.load_state_dict(self.train_env.obs_norm.state_dict())
        returns, _ = run_episodes(agent, self.env, self.episodes)
        return float(np.mean(returns))

    def close(self) -> None:
        self.env.close()
