"""OnPolicyCrossEntropy: REINFORCE's episodic memory that trains only on its best episodes.

The cross-entropy method (Kroese et al. 2013, section 2) as the original lab's memory of that
name applies it: of the episodes finished since the last update, those whose return is below
the `cross_entropy` quantile of their returns are left out of the update (`cross_entropy` 0.5
keeps the better half; 1.0, the default, keeps every episode, as the original does).
"""

from __future__ import annotations

import numpy as np
import torch
from pydantic import Field

from slm_lab.agent.memory.onpolicy import OnPolicyReplay


def best_episodes(rewards: np.ndarray, dones: np.ndarray, valid: np.ndarray, quantile: float) -> np.ndarray:
    """`valid` (T, num_envs) narrowed to the steps of episodes whose return is at least the
    `quantile` of the finished episodes' returns (numpy's linear interpolation, as the original)."""
    steps, num_envs = valid.shape
    # an id for each (env, episode): episodes counted along time within each env's column
    episode = np.cumsum(dones, axis=0) - dones + np.arange(num_envs) * (steps + 1)
    ids = episode[valid]
    if ids.size == 0:
        return valid
    returns = np.bincount(ids, weights=rewards[valid], minlength=episode.max() + 1)
    finished = np.unique(ids)
    bound = np.percentile(returns[finished], quantile * 100)
    keep = np.zeros(returns.shape, dtype=bool)
    keep[finished] = returns[finished] >= bound
    return valid & keep[episode]


class OnPolicyCrossEntropy(OnPolicyReplay):
    class Spec(OnPolicyReplay.Spec):
        cross_entropy: float = Field(1.0, gt=0.0, le=1.0)

    def sample(self) -> dict[str, torch.Tensor]:
        batch = super().sample()
        if self.memory_spec.cross_entropy < 1.0:
            valid = best_episodes(batch["rewards"].numpy(), batch["dones"].numpy(), batch["valid"].numpy(),
                                  self.memory_spec.cross_entropy)
            batch["valid"] = torch.from_numpy(valid)
        return batch
