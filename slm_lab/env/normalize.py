"""Running mean/std normalisation: observations (`normalize_obs`, the book's `normalize_state`)
and rewards by the scale of the discounted return (`normalize_reward`), as v5's env keys mean."""

from __future__ import annotations

from typing import Any

import numpy as np

CLIP = 10.0  # v5's bound (clip_obs, clip_reward "auto") of what it normalises


def clip_bound(value: Any, normalized: bool) -> Any:
    """A clip_obs / clip_reward value with "auto" resolved: CLIP when normalising, else none."""
    if value == "auto":
        return CLIP if normalized else None
    return value


class RunningNorm:
    """Normalises batches by the running mean and variance of all batches seen so far.

    Uses the parallel-variance update (Chan et al.), as gymnasium's RunningMeanStd does, so a
    batch from num_envs envs is one vectorised update. Normalised values are clipped to
    ±clip (env.clip_obs, 10 by default as in v5, CleanRL and Stable-Baselines3), so one outlier
    cannot blow up a net's input; clip None leaves them unclipped.
    """

    def __init__(self, shape: tuple[int, ...], clip: float | None = CLIP, eps: float = 1e-8):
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
        return out if self.clip is None else np.clip(out, -self.clip, self.clip, out=out)

    def state_dict(self) -> dict[str, Any]:
        """Plain lists, so it saves as JSON or with torch.save(weights_only=True)."""
        return {"mean": self.mean.tolist(), "var": self.var.tolist(), "count": float(self.count)}

    def load_state_dict(self, d: dict[str, Any]) -> None:
        self.mean = np.asarray(d["mean"], dtype=np.float64).reshape(self.mean.shape)
        self.var = np.asarray(d["var"], dtype=np.float64).reshape(self.var.shape)
        self.count = float(d["count"])
        self._set_scale()


class ReturnNorm:
    """Rewards divided by the running std of each env's discounted return (gymnasium's
    NormalizeReward, which v5's normalize_reward is): G ← γ·G·(1 − terminated) + r, the
    statistics take every env's G each step, and G restarts from 0 once an episode ends. No mean
    is subtracted, so a reward keeps its sign; statistics freeze with `frozen` (eval envs)."""

    def __init__(self, num_envs: int, gamma: float, eps: float = 1e-8):
        self.stats = RunningNorm((), clip=None, eps=eps)
        self.gamma = gamma
        self.returns = np.zeros(num_envs, dtype=np.float64)

    @property
    def frozen(self) -> bool:
        return self.stats.frozen

    @frozen.setter
    def frozen(self, value: bool) -> None:
        self.stats.frozen = value

    def __call__(self, reward: np.ndarray, terminated: np.ndarray, truncated: np.ndarray) -> np.ndarray:
        if not self.frozen:
            self.returns = self.returns * self.gamma * (1.0 - terminated) + reward
            self.stats.update(self.returns)
            self.returns[terminated | truncated] = 0.0
        return reward / np.sqrt(self.stats.var + self.stats.eps)

    def reset(self) -> None:
        """A reset discards unfinished episodes, and their returns with them."""
        self.returns[:] = 0.0

    def state_dict(self) -> dict[str, Any]:
        return self.stats.state_dict()

    def load_state_dict(self, d: dict[str, Any]) -> None:
        self.stats.load_state_dict(d)
