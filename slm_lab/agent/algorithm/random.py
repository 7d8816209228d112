"""Random agent: uniform random actions, no learning. Gives the baseline that strength uses."""

from __future__ import annotations

import numpy as np
import torch

from slm_lab.agent.algorithm import policy_util
from slm_lab.agent.algorithm.base import NAN, Algorithm, AlgorithmSpec


class Random(Algorithm):
    """Acts uniformly at random over the action space; `train` never trains."""

    class Spec(AlgorithmSpec):
        pass

    def act(self, state: np.ndarray) -> np.ndarray:
        return policy_util.random_action(self.env.action_space, self.env.num_envs).numpy()

    def train(self) -> torch.Tensor:
        if self.schedule.due(self.memory):
            self.memory.sample()  # on-policy data is discarded unused
        return NAN
