"""Prioritized Experience Replay (Schaul et al. 2016, proportional variant; book ch. 5.2).

    P(i) = p_i^α / Σ_k p_k^α,   p_i = |δ_i| + ε,   w_i = (N · P(i))^-β / max_j w_j

Priorities live in a sum tree (numpy, O(log n) update and sampling, batched over the whole
batch with one vectorised pass per tree level). New transitions get the largest priority seen
so far, so each is replayed at least once. β anneals linearly from `beta` to 1 over
`beta_anneal_frame` frames (default: env.max_frame). The weights are off by default, as in the
original lab and the book, so that their spec files train as they did there;
`importance_sampling: true` (the lab's own specs) turns them on.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import torch
from pydantic import Field

from slm_lab.agent.memory.replay import Replay


class SumTree:
    """A binary tree over `capacity` leaves (rounded up to a power of 2) where each node holds the
    sum of its children: tree[1] is the total, leaves are tree[cap:2cap] (1-indexed heap layout)."""

    def __init__(self, capacity: int):
        self.cap = max(2, 1 << int(capacity - 1).bit_length())
        self.tree = np.zeros(2 * self.cap, dtype=np.float64)

    @property
    def total(self) -> float:
        return float(self.tree[1])

    def leaves(self, n: int | None = None) -> np.ndarray:
        return self.tree[self.cap:self.cap + (self.cap if n is None else n)]

    def update(self, idxs: np.ndarray, priorities: np.ndarray) -> None:
        """Set leaves idxs to priorities, then re-sum their ancestors level by level.

        A repeated index keeps its last value (numpy fancy assignment), as sequential updates would.
        """
        nodes = np.asarray(idxs, dtype=np.int64) + self.cap
        self.tree[nodes] = priorities
        # level by level, so a parent listed twice gets the same final sum twice (no np.unique)
        while nodes[0] > 1:  # all nodes sit on one level, so the first tells when the root is done
            nodes = nodes // 2
            self.tree[nodes] = self.tree[2 * nodes] + self.tree[2 * nodes + 1]

    def find(self, values: np.ndarray) -> np.ndarray:
        """Leaf index of each prefix-sum value in [0, total): descend left or right at each level."""
        nodes = np.ones(len(values), dtype=np.int64)
        values = np.array(values, dtype=np.float64)
        while nodes[0] < self.cap:
            left = 2 * nodes
            left_sum = self.tree[left]
            go_right = values >= left_sum
            values = np.where(go_right, values - left_sum, values)
            nodes = np.where(go_right, left + 1, left)
        return nodes - self.cap


class PrioritizedReplay(Replay):
    """Replay sampled in proportion to priorities; the algorithm reports |TD error| back through
    `update_priorities` for the batch it last sampled, and weighs its loss by batch["weights"]."""

    class Spec(Replay.Spec):
        alpha: float = Field(0.6, ge=0.0)
        epsilon: float = Field(1e-4, ge=0.0)
        importance_sampling: bool = False  # the original lab's PER had no weights
        beta: float = Field(0.4, ge=0.0, le=1.0)
        beta_anneal_frame: int | None = Field(None, ge=1)

    def __init__(self, memory_spec: Spec, env):
        super().__init__(memory_spec, env)
        self.alpha, self.epsilon = memory_spec.alpha, memory_spec.epsilon
        self.importance_sampling = memory_spec.importance_sampling
        self.beta_start = memory_spec.beta
        self.beta_anneal_frame = memory_spec.beta_anneal_frame or env.max_frame
        self.clock = env.clock
        self.tree = SumTree(self.max_size)
        self.max_priority = 1.0

    @property
    def beta(self) -> float:
        frac = min(1.0, self.clock.frame / self.beta_anneal_frame)
        return self.beta_start + frac * (1.0 - self.beta_start)

    def update(self, state, action, reward, next_state, terminated, truncated) -> None:
        row = self.head
        super().update(state, action, reward, next_state, terminated, truncated)
        idxs = row * self.num_envs + np.arange(self.num_envs)
        self.tree.update(idxs, np.full(self.num_envs, self.max_priority))

    def sample_idxs(self, batch_size: int) -> np.ndarray:
        """Stratified: one uniform draw in each of batch_size equal segments of the total."""
        segment = self.tree.total / batch_size
        values = (np.arange(batch_size) + np.random.random_sample(batch_size)) * segment
        idxs = self.tree.find(np.minimum(values, np.nextafter(self.tree.total, 0)))
        # a float round-off may land on an empty leaf; clamp to the filled range
        return np.minimum(idxs, self.size * self.num_envs - 1)

    def sample_batches(self, n: int) -> Iterator[dict[str, torch.Tensor]]:
        """One batch at a time: each is drawn after the priorities of the one before changed."""
        for _ in range(n):
            batch = next(super().sample_batches(1))
            batch["weights"] = torch.from_numpy(self.is_weights(self.batch_idxs))
            yield batch

    def is_weights(self, idxs: np.ndarray) -> np.ndarray:
        """w_i = (N · P(i))^-β normalised by the batch's largest weight; ones when turned off."""
        if not self.importance_sampling:
            return np.ones(len(idxs), dtype=np.float32)
        n = self.size * self.num_envs
        probs = self.tree.leaves()[idxs] / self.tree.total
        weights = (n * probs) ** -self.beta
        return (weights / weights.max()).astype(np.float32)

    def state_dict(self) -> dict:
        return {**super().state_dict(), "tree": torch.from_numpy(self.tree.tree),
                "max_priority": self.max_priority}

    def load_state_dict(self, state: dict) -> None:
        super().load_state_dict(state)
        self.tree.tree[:] = state["tree"].numpy()
        self.max_priority = state["max_priority"]

    def update_priorities(self, errors: torch.Tensor | np.ndarray) -> None:
        """p_i = (|δ_i| + ε)^α for the transitions of the last sample."""
        if isinstance(errors, torch.Tensor):
            errors = errors.detach().cpu().numpy()
        priorities = (np.abs(errors).astype(np.float64) + self.epsilon) ** self.alpha
        self.tree.update(self.batch_idxs, priorities)
        self.max_priority = max(self.max_priority, float(priorities.max()))
