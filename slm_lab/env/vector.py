"""Sync or async vectorisation of an env's copies, chosen as v5's make_env chooses it.

Copies of a light env (classic control, Box2D) step faster in one process than they could be
shipped between processes; eight or more copies of a heavier one (MuJoCo) step in parallel in
worker processes. Atari stays in process (v5 hands it to ALE's own vector env instead).
"""

from __future__ import annotations

import multiprocessing as mp
from collections.abc import Callable

import gymnasium as gym
from gymnasium.vector import AsyncVectorEnv, AutoresetMode, SyncVectorEnv, VectorEnv

from slm_lab.lib.logger import get_logger

logger = get_logger(__name__)

ASYNC_MIN_ENVS = 8  # v5's threshold
IN_PROCESS_ENTRY_POINTS = ("classic_control", "box2d", "toy_text", "ale_py")


def uses_async(env_id: str | None, num_envs: int, render_mode: str | None) -> bool:
    """Async for ASYNC_MIN_ENVS+ copies of a registered id whose entry point is not one of those.

    Not when rendering (enjoy@ reads frames from the first copy), not for env classes named as
    `module:Class` or registered as callables, and not inside a daemonic process (a session of
    a multi-session trial), which may not start worker processes of its own.
    """
    if env_id is None or num_envs < ASYNC_MIN_ENVS or render_mode or mp.current_process().daemon:
        return False
    entry = gym.registry[env_id].entry_point
    return isinstance(entry, str) and not any(ep in entry.lower() for ep in IN_PROCESS_ENTRY_POINTS)


def make_vector_env(make_fn: Callable[[], gym.Env], num_envs: int, env_id: str | None,
                    render_mode: str | None, next_step: bool = False) -> VectorEnv:
    """num_envs copies of make_fn() that auto-reset in the same step (in the next with
    `next_step`); copy=False because the lab's Env copies every observation it hands out."""
    mode = AutoresetMode.NEXT_STEP if next_step else AutoresetMode.SAME_STEP
    if uses_async(env_id, num_envs, render_mode):
        logger.info(f"{env_id}: {num_envs} copies stepped in worker processes (async vector env)")
        return AsyncVectorEnv([make_fn] * num_envs, copy=False, autoreset_mode=mode)
    return SyncVectorEnv([make_fn] * num_envs, copy=False, autoreset_mode=mode)
