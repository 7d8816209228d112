"""Random-policy returns per env: the baseline that strength subtracts (book ch. 11).

The lab ships `slm_lab/spec/_random_baseline.json`, written by `slm-lab random-baseline`; an
env missing from it is measured on the fly (and logged), never typed in by hand.
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np

from slm_lab.env import make_single_env, playground
from slm_lab.lib import logger, util
from slm_lab.spec.sections import EnvSpec

log = logger.get_logger(__name__)
TABLE = Path(__file__).resolve().parents[1] / "spec" / "_random_baseline.json"
MAX_EPISODE_STEPS = 27_000  # the usual Atari cap: 108k frames (30 min at 60 Hz) at 4 frames a step


def compute_random_baseline(env_id: str, episodes: int = 100, seed: int = 0) -> dict:
    """Mean and std of the undiscounted return of a uniform random policy over `episodes`."""
    returns = (_first_episode_returns(playground.PlaygroundVectorEnv(env_id, episodes, seed=seed), seed)
               if env_id.startswith(playground.PREFIX) else _episode_returns(env_id, episodes, seed))
    return {"mean": float(returns.mean()), "std": float(returns.std()), "episodes": episodes}


def _episode_returns(env_id: str, episodes: int, seed: int) -> np.ndarray:
    """Episode after episode of one copy, episode i reset with seed + i."""
    env = make_single_env(EnvSpec(name=env_id, max_frame=1), training=False)
    env.action_space.seed(seed)
    returns = np.zeros(episodes)
    for epi in range(episodes):
        env.reset(seed=seed + epi)
        for _ in range(MAX_EPISODE_STEPS):
            _, reward, terminated, truncated, _ = env.step(env.action_space.sample())
            returns[epi] += reward
            if terminated or truncated:
                break
    env.close()
    return returns


def _first_episode_returns(vec_env, seed: int) -> np.ndarray:
    """The first episode of each copy of a vector env, all stepped at once (a JAX task's copies
    cost one call)."""
    vec_env.action_space.seed(seed)
    vec_env.reset(seed=seed)
    returns, running = np.zeros(vec_env.num_envs), np.ones(vec_env.num_envs, bool)
    for _ in range(MAX_EPISODE_STEPS):
        _, reward, terminated, truncated, _ = vec_env.step(vec_env.action_space.sample())
        returns += reward * running
        running &= ~(terminated | truncated)
        if not running.any():
            break
    vec_env.close()
    return returns


@functools.cache
def _table() -> dict:
    return util.read_json(TABLE) if TABLE.exists() else {}


@functools.cache
def get_random_baseline(env_id: str) -> float:
    """The random-policy mean return of `env_id`: from the shipped table, else measured now."""
    if env_id in _table():
        return _table()[env_id]["mean"]
    log.warning(f"{env_id} is not in {TABLE.name}; measuring its random baseline over 20 episodes")
    return compute_random_baseline(env_id, episodes=20)["mean"]


def update_table(env_ids: list[str], episodes: int, seed: int = 0) -> dict:
    """Measure each env and write the merged table back to the package's spec folder."""
    table = dict(_table())
    for env_id in env_ids:
        table[env_id] = compute_random_baseline(env_id, episodes, seed)
        log.info(f"{env_id}: {table[env_id]}")
        util.atomic_write_json(TABLE, dict(sorted(table.items())))
    _table.cache_clear()
    get_random_baseline.cache_clear()
    return table
