"""On-policy memories (book ch. 2): experience is used for one update, then discarded.

Both store batched transitions in numpy arrays laid out (time, env, ...), so the algorithm can
compute returns along time for every env at once; the arrays double when full. They are two
stores on one base: `OnPolicyBatchReplay` counts vector steps and hands over all of them,
`OnPolicyReplay` counts finished episodes and hands over those (`valid`).
"""

from __future__ import annotations

import numpy as np
import torch

from slm_lab.agent.memory.base import Memory, MemorySpec
from slm_lab.agent.memory.sil import SILReplayKeys

KEYS = ("states", "actions", "rewards", "next_states", "terminateds", "truncateds")


class OnPolicyMemory(Memory):
    """(time, env, ...) arrays of `capacity` rows, made on the first update, doubled when full."""

    class Spec(MemorySpec, SILReplayKeys):
        pass

    def __init__(self, memory_spec: MemorySpec, env, capacity: int):
        super().__init__(memory_spec, env)
        self.capacity = capacity
        self.buffers: dict[str, np.ndarray] | None = None

    def _write(self, rows: np.ndarray | int, cols: np.ndarray | slice, values: tuple[np.ndarray, ...]) -> None:
        if self.buffers is None:
            self.buffers = {k: np.zeros((self.capacity, *np.shape(v)), dtype=_dtype(v)) for k, v in zip(KEYS, values)}
        if np.max(rows) >= self.capacity:
            for k, b in self.buffers.items():
                self.buffers[k] = np.concatenate([b, np.zeros_like(b)])
            self.capacity *= 2
        for k, v in zip(KEYS, values):
            self.buffers[k][rows, cols] = v


class OnPolicyBatchReplay(OnPolicyMemory):
    """Every vector step since the last sample; `sample` hands them all over and clears.

    Episodes may be cut at the batch's edges; `truncateds` marks nothing there, so returns
    computed from such a batch treat its last step as the horizon (as the original lab did).
    """

    unit = "step"

    def __init__(self, memory_spec: MemorySpec, env, capacity: int = 16):
        super().__init__(memory_spec, env, capacity)
        self.head = 0

    def update(self, state, action, reward, next_state, terminated, truncated) -> None:
        self._write(self.head, slice(None), (state, action, reward, next_state, terminated, truncated))
        self.head += 1

    @property
    def count(self) -> int:
        return self.head

    def sample(self) -> dict[str, torch.Tensor]:
        """The stored steps as (T, num_envs, ...) tensors; clears the memory."""
        batch = {k: torch.from_numpy(b[:self.head].copy()) for k, b in self.buffers.items()}
        batch["dones"] = batch["terminateds"] | batch["truncateds"]
        self.head = 0
        return batch


class OnPolicyReplay(OnPolicyMemory):
    """Episodic memory (book ch. 2, REINFORCE): counts the episodes finished since the last sample.

    Each env fills its own column, so envs whose episodes end at different steps stay aligned.
    At sampling, an env's unfinished episode is kept for the next batch; `valid` marks the steps
    of finished episodes, the only ones whose Monte Carlo returns are known.
    """

    unit = "episode"

    def __init__(self, memory_spec: MemorySpec, env, capacity: int = 1024):
        super().__init__(memory_spec, env, capacity)
        self.heads = np.zeros(self.num_envs, dtype=np.int64)
        self.finished = 0

    def update(self, state, action, reward, next_state, terminated, truncated) -> None:
        self._write(self.heads, np.arange(self.num_envs), (state, action, reward, next_state, terminated, truncated))
        self.heads += 1
        self.finished += int(np.count_nonzero(terminated | truncated))

    @property
    def count(self) -> int:
        return self.finished

    def sample(self) -> dict[str, torch.Tensor]:
        """Finished episodes as (T, num_envs, ...) tensors with a `valid` mask; keeps the rest."""
        length = int(self.heads.max())
        dones = self.buffers["terminateds"][:length] | self.buffers["truncateds"][:length]
        steps = np.arange(length)[:, None]
        dones = dones & (steps < self.heads)  # rows past an env's head are stale
        # an env's finished part ends at its last done; -1 when none finished
        last_done = np.where(dones.any(0), length - 1 - np.argmax(dones[::-1], axis=0), -1)
        batch = {k: torch.from_numpy(b[:length].copy()) for k, b in self.buffers.items()}
        batch["dones"] = torch.from_numpy(dones)
        batch["valid"] = torch.from_numpy(steps <= last_done)
        self._keep_unfinished(last_done + 1)
        return batch

    def _keep_unfinished(self, starts: np.ndarray) -> None:
        """Move each env's unfinished episode to the top of its column."""
        for i in np.flatnonzero(starts):  # only envs that finished an episode move
            tail = slice(starts[i], self.heads[i])
            for b in self.buffers.values():
                b[:self.heads[i] - starts[i], i] = b[tail, i]
        self.heads -= starts
        self.finished = 0


def _dtype(value) -> np.dtype:
    dtype = np.asarray(value).dtype
    return np.float32 if dtype == np.float64 else dtype
