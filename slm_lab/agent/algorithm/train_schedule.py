"""When an algorithm trains: its one `TrainSchedule` (as Stable-Baselines3's TrainFreq).

The memory says what it counts (`Memory.unit`, `Memory.count`); the schedule, built by the
algorithm from its own spec keys, says how many of those make a training:

| memory unit | count                                    | due when                                   |
|-------------|------------------------------------------|--------------------------------------------|
| "episode"   | episodes finished since the last sample  | count ≥ every                              |
| "step"      | vector steps since the last sample       | count ≥ every                              |
| "frame"     | transitions stored since the start       | a multiple of every was passed by the last |
|             | (num_envs per vector step)               | vector step, and count > start             |

Frames keep the original lab's grid: training falls on the multiples of `every` transitions,
so with 4 envs and every 6 it comes after 8, 12, 20, 24, 32... transitions. A replay
counts from its own start, so a resumed run whose replay was not checkpointed fills `start`
transitions again before it trains. Each training draws `iters` batches and takes
`batch_iters` gradient steps on each (the DQN family's training_iter, training_batch_iter).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from slm_lab.agent.memory.base import Memory


@dataclass(frozen=True)
class TrainSchedule:
    unit: str  # the memory's unit: "episode", "step" or "frame"
    every: int
    start: int = 0  # transitions stored before the first training ("frame" only)
    iters: int = 1
    batch_iters: int = 1

    @classmethod
    def of(cls, memory: Memory, every: int, start: int | None = None, iters: int = 1,
           batch_iters: int = 1) -> TrainSchedule:
        """The schedule in `memory`'s unit; for frames, every is at least 1 and `start` None is
        the memory's batch_size (one batch stored), as in the original lab."""
        if memory.unit != "frame":
            return cls(memory.unit, every, 0, iters, batch_iters)
        return cls("frame", max(1, every), memory.batch_size if start is None else start, iters, batch_iters)

    def due(self, memory: Memory) -> bool:
        """Whether the algorithm trains now, right after the memory's latest update."""
        n = memory.count
        if self.unit != "frame":
            return n >= self.every
        return n > self.start and n // self.every > (n - memory.num_envs) // self.every
