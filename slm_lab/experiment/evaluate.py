"""Playing episodes without training: rigorous eval checkpoints, `enjoy@` and `eval@`."""

from __future__ import annotations

import numpy as np
import torch

from slm_lab.env import Env, make_env
from slm_lab.experiment.loop import Callback, Loop

EVAL_SEED_OFFSET = 1_000_003  # eval envs never replay the training envs' episodes


class Episodes(Callback):
    """Stops a play loop once `episodes` episodes finished; their raw returns, and with
    `render` env 0's frame before each step."""

    def __init__(self, episodes: int, render: bool = False):
        self.episodes, self.render = episodes, render
        self.returns: list[float] = []
        self.frames: list[np.ndarray] = []

    def on_start(self, loop: Loop) -> None:
        self._render(loop.env)

    def on_step(self, loop: Loop) -> bool:
        *_, terminated, truncated = loop.transition
        self.returns += [float(loop.env.last_returns[i]) for i in np.flatnonzero(terminated | truncated)]
        if len(self.returns) >= self.episodes:
            return False
        self._render(loop.env)
        return True

    def _render(self, env: Env) -> None:
        if self.render:
            self.frames.append(env.u_env.envs[0].render())


@torch.no_grad()
def run_episodes(agent, env: Env, episodes: int, render: bool = False) -> tuple[list[float], list[np.ndarray]]:
    """Act in `env` until `episodes` episodes finished; their raw returns (and env 0's frames)."""
    play = Episodes(episodes, render)
    Loop(agent, env, [play], learn=False).run()
    return play.returns[:episodes], play.frames


class RigorousEval(Callback):
    """`meta.rigorous_eval` episodes in a separate env at each eval checkpoint (the book's eval):
    their mean return is the checkpoint's eval row.

    The eval env shares the training env's observation statistics but never updates them.
    """

    def __init__(self, spec, seed: int, train_env: Env):
        self.episodes = spec.meta.rigorous_eval
        self.train_env = train_env
        self.env = make_env(spec.env, seed + EVAL_SEED_OFFSET, training=False)
        if self.env.obs_norm is not None:
            self.env.obs_norm.frozen = True

    def on_checkpoint(self, loop: Loop) -> None:
        loop.agent.metrics.add_row("eval", total_reward=self.score(loop.agent))

    def score(self, agent) -> float:
        """The mean return of the episodes `agent` plays."""
        if self.env.obs_norm is not None:
            self.env.obs_norm.load_state_dict(self.train_env.obs_norm.state_dict())
        returns, _ = run_episodes(agent, self.env, self.episodes)
        return float(np.mean(returns))

    def on_end(self, loop: Loop) -> None:
        self.env.close()
