"""The Memory interface (docs/ARCHITECTURE.md §7): a store of transition batches that samples them.

A memory decides nothing: it says what it counts (`unit`, `count`) and the algorithm's
`TrainSchedule` (agent/algorithm/train_schedule.py) decides when that makes a training.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import ClassVar, Literal

import numpy as np
import torch

from slm_lab.spec.base import SpecModel


class MemorySpec(SpecModel):
    """Keys shared by all memories; each memory's `Spec` adds its own."""

    name: str


class Memory(ABC):
    Spec: ClassVar[type[MemorySpec]] = MemorySpec
    # what `count` counts: finished episodes, vector steps or transitions (frames)
    unit: ClassVar[Literal["episode", "step", "frame"]]

    def __init__(self, memory_spec: MemorySpec, env):
        self.memory_spec = memory_spec
        self.env = env
        self.num_envs = env.num_envs

    @abstractmethod
    def update(self, state: np.ndarray, action: np.ndarray, reward: np.ndarray,
               next_state: np.ndarray, terminated: np.ndarray, truncated: np.ndarray) -> None:
        """Store one batched transition (leading dim num_envs)."""

    @abstractmethod
    def sample(self) -> dict[str, torch.Tensor]:
        """A training batch as tensors."""

    @property
    @abstractmethod
    def count(self) -> int:
        """Units stored: since the last sample for a memory that a sample clears, else since the start."""
