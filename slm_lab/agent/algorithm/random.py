"""Random agent: uniform random actions, no learning. Gives the baseline that strength uses."""

from __future__ import annotations

import numpy as np
import torch

from slm_lab.agent.algorithm.base import Algorithm, AlgorithmSpec


class Random(Algorithm):
    """Acts uniformly at random over the action space; `train` never trains."""

    class Spec(AlgorithmSpec):
        pass

    def act(self, state: np.ndarray) -> np.ndarray:
        space, n = self.env.action_space, self.env.num_envs
        return np.stack([space.sample() for _ in range(n)])

    def train(self) -> torch.Tensor:
        if self.memory.ready:
            self.memory.sample()  # on-policy data is discarded unused
        return torch.tensor(float("nan"))
