"""The replay of Self-Imitation Learning (Oh et al. 2018, §3): finished transitions with their returns.

SIL imitates past actions whose Monte Carlo return R beat the current value estimate, so the
replay needs R, known only once an episode has ended. Rollouts arrive as (T, num_envs)
batches; each env's unfinished tail is carried over until its episode ends, then the episode's
transitions enter a preallocated flat ring buffer of (state, action, return).
"""

from __future__ import annotations

from typing import Literal

import numpy as np
import torch
from pydantic import Field

from slm_lab.lib import math_util
from slm_lab.spec.base import SpecModel


class SILReplayKeys(SpecModel):
    """Keys the SIL specs give beside their on-policy memory's name; only SIL and PPOSIL read them.

    Unset, SIL uses batch_size 32, max_size 10000 and no CER.
    """

    sil_replay_name: Literal["Replay", "SILReplay"] | None = None  # the original's class; always SILReplay here
    batch_size: int | None = Field(None, ge=1)
    max_size: int | None = Field(None, ge=1)
    use_cer: bool | None = None


class SILReplay:
    """Ring buffer of finished transitions (state, action, discounted return)."""

    def __init__(self, keys: SILReplayKeys, gamma: float):
        self.batch_size, self.max_size = keys.batch_size or 32, keys.max_size or 10000
        self.use_cer = bool(keys.use_cer)
        self.gamma = gamma
        self.buffers: dict[str, np.ndarray] | None = None
        self.tail: dict[str, np.ndarray] | None = None  # (L, num_envs, ...) unfinished episodes
        self.tail_len: np.ndarray | None = None
        self.head = self.size = self.num_new = 0

    def add(self, batch: dict[str, torch.Tensor], lengths: np.ndarray | None = None) -> None:
        """Add a rollout; env e contributes its first lengths[e] steps (all T by default)."""
        data = {k: batch[k].numpy() for k in ("states", "actions", "rewards", "dones")}
        T, n = data["dones"].shape
        lengths = np.full(n, T) if lengths is None else lengths
        if self.tail is None:
            self.tail = {k: v[:0] for k, v in data.items()}
            self.tail_len = np.zeros(n, dtype=np.int64)
        seq, seq_len = self._append_to_tails(data, lengths)
        rets = math_util.calc_returns(torch.from_numpy(seq["rewards"]), torch.from_numpy(seq["dones"]),
                                      self.gamma).numpy()
        rows = np.arange(len(seq["dones"]))[:, None]
        dones = seq["dones"] & (rows < seq_len)
        last_done = np.where(dones.any(0), len(rows) - 1 - np.argmax(dones[::-1], axis=0), -1)
        finished = rows <= last_done
        self._push(seq["states"][finished], seq["actions"][finished], rets[finished])
        self._keep_tails(seq, seq_len, last_done + 1)

    def _append_to_tails(self, data: dict[str, np.ndarray], lengths: np.ndarray):
        """Each env's tail followed by its new steps, left-aligned in one (L, num_envs) array."""
        seq_len = self.tail_len + lengths
        L, cols = int(seq_len.max()), np.arange(len(lengths))
        seq = {k: np.zeros((L, *v.shape[1:]), v.dtype) for k, v in data.items()}
        for k, v in seq.items():
            v[:len(self.tail[k])] = self.tail[k]
            t = np.arange(len(data[k]))[:, None]
            keep = t < lengths
            rows, c = (self.tail_len + t)[keep], np.broadcast_to(cols, keep.shape)[keep]
            v[rows, c] = data[k][keep]
        return seq, seq_len

    def _keep_tails(self, seq: dict[str, np.ndarray], seq_len: np.ndarray, starts: np.ndarray) -> None:
        self.tail_len = seq_len - starts
        L, cols = int(self.tail_len.max()), np.arange(len(starts))
        t = np.arange(L)[:, None]
        src = np.minimum(starts + t, len(seq["dones"]) - 1)
        self.tail = {k: v[src, cols] for k, v in seq.items()}

    def _push(self, states: np.ndarray, actions: np.ndarray, rets: np.ndarray) -> None:
        n = min(len(rets), self.max_size)
        if n == 0:
            return
        if self.buffers is None:
            self.buffers = {"states": np.zeros((self.max_size, *states.shape[1:]), np.float32),
                            "actions": np.zeros((self.max_size, *actions.shape[1:]), actions.dtype),
                            "rets": np.zeros(self.max_size, np.float32)}
        idx = (self.head + np.arange(n)) % self.max_size
        for k, v in zip(("states", "actions", "rets"), (states, actions, rets)):
            self.buffers[k][idx] = v[-n:]
        self.head = (self.head + n) % self.max_size
        self.size = min(self.size + n, self.max_size)
        self.num_new = min(self.num_new + n, self.max_size)

    @property
    def ready(self) -> bool:
        return self.size >= self.batch_size

    def sample(self) -> dict[str, torch.Tensor]:
        """Uniform batch; with use_cer the newest transitions end it (Zhang & Sutton 2017)."""
        idx = np.random.randint(self.size, size=self.batch_size)
        if self.use_cer and self.num_new:
            k = min(self.num_new, self.batch_size)
            idx[-k:] = (self.head - k + np.arange(k)) % self.max_size
            self.num_new = 0
        return {k: torch.from_numpy(v[idx]) for k, v in self.buffers.items()}
