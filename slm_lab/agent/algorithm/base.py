"""The Algorithm interface (DESIGN.md §1): act, train, update, save, load."""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import TYPE_CHECKING, ClassVar

import numpy as np
import torch

from slm_lab.spec.base import ScheduleSpec, SpecModel

if TYPE_CHECKING:
    from slm_lab.agent.memory.base import Memory
    from slm_lab.env.base import Env


class AlgorithmSpec(SpecModel):
    """Keys shared by the book's algorithms; each algorithm's `Spec` adds its own."""

    name: str
    action_pdtype: str = "default"
    action_policy: str = "default"
    explore_var_spec: ScheduleSpec | None = None
    gamma: float = 0.99
    training_frequency: int = 1


class Algorithm(ABC):
    """Owns the nets of one agent; `net_names` lists them for save/load/resume/Hogwild."""

    Spec: ClassVar[type[AlgorithmSpec]] = AlgorithmSpec
    net_names: tuple[str, ...] = ()

    def __init__(self, spec, memory: Memory, env: Env):
        self.spec = spec  # the full canonical spec (agent.algorithm is an instance of Spec)
        self.algorithm_spec = spec.agent.algorithm
        self.memory = memory
        self.env = env
        self.clock = env.clock

    @abstractmethod
    def act(self, state: np.ndarray) -> np.ndarray:
        """One batched action per env, computed without gradients."""

    @abstractmethod
    def train(self) -> torch.Tensor:
        """Train when the memory says so; return the loss (nan when no training happened)."""

    def update(self) -> None:
        """Per-step bookkeeping: schedules, target networks."""

    def save(self, prepath: str, ckpt: str | None = None) -> None:
        """Save each net of `net_names` (and its optimiser) under `prepath`."""

    def load(self, prepath: str, ckpt: str | None = None) -> None:
        """Load what `save` wrote."""
