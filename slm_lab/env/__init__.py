"""Environments: gymnasium vector envs with the lab's preprocessing and Clock (docs/ARCHITECTURE.md §1)."""

from __future__ import annotations

from slm_lab.env.base import Env, make_single_env
from slm_lab.env.clock import Clock
from slm_lab.spec.sections import EnvSpec

__all__ = ["make_single_env", "Clock", "Env", "make_env"]


def make_env(env_spec: EnvSpec, seed: int | None = None, render_mode: str | None = None,
             training: bool = True) -> Env:
    """The Env of a spec: sub-env i resets with seed + i; action sampling is seeded too.

    training=False for envs that only score a policy: Atari plays full games (no life-loss ends).
    """
    return Env(env_spec, seed, render_mode, training)
