"""The Memory interface (docs/ARCHITECTURE.md §7): store transition batches, sample, decide when to train."""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import ClassVar

import numpy as np
import torch

from slm_lab.spec.base import SpecModel


class MemorySpec(SpecModel):
    """Keys shared by all memories; each memory's `Spec` adds its own."""

    name: str


class Memory(ABC):
    Spec: ClassVar[type[MemorySpec]] = MemorySpec

    def __init__(self, memory_spec: MemorySpec, algorithm_spec, env):
        self.memory_spec = memory_spec
        self.env = env

    @abstractmethod
    def update(self, state: np.ndarray, action: np.ndarray, reward: np.ndarray,
               next_state: np.ndarray, terminated: np.ndarray, truncated: np.ndarray) -> None:
        """Store one batched transition (leading dim num_envs)."""

    @abstractmethod
    def sample(self) -> dict[str, torch.Tensor]:
        """A training batch as tensors."""

    @property
    @abstractmethod
    def ready(self) -> bool:
        """True when the algorithm should train now."""
