"""Agent = Algorithm + Memory + Net(s) (book ch. 1, docs/ARCHITECTURE.md §1)."""

from __future__ import annotations

import numpy as np
import torch

from slm_lab.agent.algorithm import ALGORITHMS
from slm_lab.agent.memory import MEMORIES
from slm_lab.agent.metrics import MetricsTracker


class Agent:
    """Acts in a (vector) env, stores what it saw and trains when its algorithm's schedule says so.

    `global_nets` makes it a Hogwild worker of a trial's one global agent (book ch. 8).
    """

    def __init__(self, spec, env, global_nets=None):
        agent_spec = spec.agent
        self.memory = MEMORIES[agent_spec.memory.name](agent_spec.memory, env)
        self.algorithm = ALGORITHMS[agent_spec.algorithm.name](spec, self.memory, env, global_nets)
        self.metrics = MetricsTracker(env, self.algorithm, separate_eval=bool(spec.meta.rigorous_eval))

    def act(self, state: np.ndarray) -> np.ndarray:
        return self.algorithm.act(state)

    def update(self, state: np.ndarray, action: np.ndarray, reward: np.ndarray, next_state: np.ndarray,
               terminated: np.ndarray, truncated: np.ndarray) -> torch.Tensor:
        """Store the transition batch, train if due, then step schedules and target nets."""
        self.memory.update(state, action, reward, next_state, terminated, truncated)
        loss = self.algorithm.train()
        self.algorithm.update()
        return loss

    def save(self, prepath: str) -> None:
        self.algorithm.save(prepath)

    def load(self, prepath: str) -> None:
        self.algorithm.load(prepath)
