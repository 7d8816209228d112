"""Batched running mean/std normalisation of observations (spec key `normalize_state`)."""

from __future__ import annotations

from typing import Any

import numpy as np


class RunningNorm:
    """Normalises batches by the running mean and variance of all batches seen so far.

    Uses the parallel-variance update (Chan et al.), as gymnasium's RunningMeanStd does, so a
    batch from num_envs envs is one vectorised update. Normalised values are clipped to
    ±clip, as in CleanRL and Stable-Baselines3, so one outlier cannot blow up a net's input.
    """

    def __init__(self, shape: tuple[int, ...], clip: float = 10.0, eps: float = 1e-8):
        self.mean = np.zeros(shape, dtype=np.float64)
        self.var = np.ones(shape, dtype=np.float64)
        self.count = 1e-4  # a tiny prior count so the first update is well defined
        self.clip = clip
        self.eps = eps
        self.frozen = False  # True for an eval env that must reuse the training statistics
        self._set_scale()

    def update(self, x: np.ndarray) -> None:
        """Adds a batch x of shape (batch, *shape) to the statistics, unless frozen."""
        if self.frozen:
            return
        # sums rather than x.mean/x.var: this runs every step and their overhead dominates
        batch_count = x.shape[0]
        batch_mean = x.sum(axis=0, dtype=np.float64) / batch_count
        dev = x - batch_mean
        batch_var = (dev * dev).sum(axis=0) / batch_count
        delta = batch_mean - self.mean
        total = self.count + batch_count
        self.mean = self.mean + delta * (batch_count / total)
        m2 = self.var * self.count + batch_var * batch_count + delta**2 * (self.count * batch_count / total)
        self.var = m2 / total
        self.count = total
        self._set_scale()

    def _set_scale(self) -> None:
        # cached in float32 so normalize() is one subtract, multiply and clip per step
        self._mean32 = self.mean.astype(np.float32)
        self._inv_std32 = (1.0 / np.sqrt(self.var + self.eps)).astype(np.float32)

    def normalize(self, x: np.ndarray) -> np.ndarray:
        out = (x - self._mean32) * self._inv_std32
        return np.clip(out, -self.clip, self.clip, out=out)

    def state_dict(self) -> dict[str, Any]:
        """Plain lists, so it saves as JSON or with torch.save(weights_only=True)."""
        return {"mean": self.mean.tolist(), "var": self.var.tolist(), "count": float(self.count)}

    def load_state_dict(self, d: dict[str, Any]) -> None:
        self.mean = np.asarray(d["mean"], dtype=np.float64).reshape(self.mean.shape)
        self.var = np.asarray(d["var"], dtype=np.float64).reshape(self.var.shape)
        self.count = float(d["count"])
        self._set_scale()
