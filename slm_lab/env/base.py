"""The lab's Env: a gymnasium vector env (always, num_envs ≥ 1) with the lab's bookkeeping.

It auto-resets in the same step, keeps terminated and truncated apart, gives the true
successor of every env in info["final_obs"], tracks episode returns on raw rewards, scales
rewards, normalises observations and ticks the Clock (docs/CONTRACTS.md, "Env").
"""

from __future__ import annotations

import functools
import importlib
import warnings
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, SyncVectorEnv

from slm_lab.env.clock import Clock
from slm_lab.env.normalize import RunningNorm
from slm_lab.lib.error import LabError, did_you_mean
from slm_lab.lib.logger import get_logger

# the book's specs use CartPole-v0 (200-step cap) on purpose
warnings.filterwarnings("ignore", message=".*The environment .* is out of date", category=DeprecationWarning)
from slm_lab.spec.sections import EnvSpec

logger = get_logger(__name__)

RECENT_SIZE = 100  # finished-episode returns kept for metrics, at least one per env
PLANNED_KEYS = ("frame_op", "frame_op_len", "life_loss_info")  # Atari preprocessing, later


def _ensure_registered(name: str) -> None:
    """Registers ale-py's Atari ids on first need: importing ale_py is slow and often unneeded."""
    if name in gym.registry:
        return
    try:
        import ale_py
    except ImportError:
        return
    gym.register_envs(ale_py)


def _check_spec(env_spec: EnvSpec) -> None:
    """Fails early, with the env name, on an unknown id or a key that is not built yet."""
    for key in PLANNED_KEYS:
        if getattr(env_spec, key) not in (None, False):
            raise LabError(f"env '{env_spec.name}': '{key}' is not implemented yet")
    if _is_class_path(env_spec.name):
        _env_class(env_spec.name)
        return
    _ensure_registered(env_spec.name)
    if env_spec.name not in gym.registry:
        hint = did_you_mean(env_spec.name, gym.registry.keys())
        raise LabError(f"env '{env_spec.name}' is not a registered gymnasium id{hint}")


def make_single_env(env_spec: EnvSpec, render_mode: str | None = None) -> gym.Env:
    """One sub-env with its wrapper chain: the one place per-env preprocessing goes."""
    kwargs: dict[str, Any] = {"render_mode": render_mode} if render_mode else {}
    if env_spec.repeat_action_probability is not None:
        kwargs["repeat_action_probability"] = env_spec.repeat_action_probability
    if _is_class_path(env_spec.name):
        env = _env_class(env_spec.name)(**kwargs)
        return gym.wrappers.TimeLimit(env, env_spec.max_t) if env_spec.max_t else env
    _ensure_registered(env_spec.name)
    # max_episode_steps replaces the id's registered TimeLimit rather than stacking a second one
    return gym.make(env_spec.name, max_episode_steps=env_spec.max_t, **kwargs)


def _is_class_path(name: str) -> bool:
    return ":" in name


def _env_class(name: str) -> type[gym.Env]:
    """The class a `package.module:ClassName` env name points to (a user's own env)."""
    module_name, _, class_name = name.partition(":")
    try:
        env_class = getattr(importlib.import_module(module_name), class_name)
    except (ImportError, AttributeError) as err:
        raise LabError(f"env '{name}': cannot import {class_name} from {module_name} ({err})") from err
    if not (isinstance(env_class, type) and issubclass(env_class, gym.Env)):
        raise LabError(f"env '{name}': {class_name} is not a gymnasium.Env subclass")
    return env_class


def _action_info(space: gym.Space, name: str) -> tuple[bool, int]:
    """(is_discrete, action_dim) of a single-env action space."""
    if isinstance(space, gym.spaces.Discrete):
        return True, int(space.n)
    if isinstance(space, gym.spaces.Box):
        return False, int(space.shape[0])
    raise LabError(f"env '{name}': action space {space} is not supported yet (Discrete or Box)")


class Env:
    """A vector env of `num_envs` copies of one gymnasium id; see docs/CONTRACTS.md."""

    def __init__(self, env_spec: EnvSpec, seed: int | None = None, render_mode: str | None = None):
        _check_spec(env_spec)
        self.name = env_spec.name
        self.num_envs = env_spec.num_envs
        self.max_frame = env_spec.max_frame
        self.max_t = env_spec.max_t
        self.reward_scale = env_spec.reward_scale
        self.seed = seed
        make_fn = functools.partial(make_single_env, env_spec, render_mode)
        # copy=False: step() converts to float32 anyway, which already makes the copy we own
        self.u_env = SyncVectorEnv([make_fn] * self.num_envs, copy=False,
                                   autoreset_mode=AutoresetMode.SAME_STEP)
        self.observation_space = self.u_env.single_observation_space
        self.action_space = self.u_env.single_action_space
        self.is_discrete, self.action_dim = _action_info(self.action_space, self.name)
        self.state_dim: tuple[int, ...] = self.observation_space.shape
        self.clock = Clock(self.max_frame, self.num_envs)
        self.obs_norm = RunningNorm(self.state_dim) if env_spec.normalize_state else None
        self._reset_seed = seed
        if seed is not None:
            self.action_space.seed(seed)
            self.u_env.action_space.seed(seed)
        self._init_episode_tracking()
        logger.info(f"Env {self.name}: num_envs={self.num_envs}, obs {self.state_dim}, "
                    f"action {self.action_space}, max_t={self.max_t}, max_frame={self.max_frame}")

    def _init_episode_tracking(self) -> None:
        n = self.num_envs
        self._ep_returns = np.zeros(n, dtype=np.float64)  # running raw return of each env
        self._ep_lengths = np.zeros(n, dtype=np.int64)
        self.last_returns = np.full(n, np.nan)  # raw return of each env's last finished episode
        self.last_lengths = np.zeros(n, dtype=np.int64)
        self.num_episodes = 0  # finished since construction (clock.epi also counts resumed ones)
        self._recent = np.full(max(RECENT_SIZE, n), np.nan)  # ring of finished returns

    def reset(self, seed: int | None = None) -> np.ndarray:
        """Resets every sub-env (discarding unfinished episodes); (num_envs, *obs_shape) float32.

        `seed` re-seeds sub-env i with seed + i (a resumed run); by default only the first reset
        uses the env's seed.
        """
        obs, _info = self.u_env.reset(seed=self._reset_seed if seed is None else seed)
        self._reset_seed = None  # later resets continue each sub-env's RNG instead of replaying it
        self._ep_returns[:] = 0.0
        self._ep_lengths[:] = 0
        return self._process_obs(obs, update=True)

    def _process_obs(self, obs: np.ndarray, update: bool) -> np.ndarray:
        """float32 (a copy we own), normalised if asked; final observations do not update the
        statistics because the rows they replace were already counted as next states."""
        state = obs.astype(np.float32)
        if self.obs_norm is None:
            return state
        if update:
            self.obs_norm.update(state)
        return self.obs_norm.normalize(state)

    def step(self, action: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        """One vector step; returns next_state, reward (scaled), terminated, truncated, info.

        Where an env finished, next_state is its reset observation and info["final_obs"] its
        terminal one; elsewhere info["final_obs"] equals next_state.
        """
        obs, reward, terminated, truncated, info = self.u_env.step(self._prep_action(action))
        done = terminated | truncated
        next_state = self._process_obs(obs, update=True)
        final_obs = next_state.copy()
        self._ep_returns += reward
        self._ep_lengths += 1
        num_done = 0
        if done.any():
            idx = np.flatnonzero(done)
            final_obs[idx] = self._process_obs(np.stack(info["final_obs"][idx]), update=False)
            self._record_episodes(idx)
            num_done = idx.size
        info["final_obs"] = final_obs
        self.clock.tick_step(num_done)
        return next_state, self._scale_reward(reward), terminated, truncated, info

    def _prep_action(self, action: Any) -> np.ndarray:
        """Discrete: int64 (num_envs,); Box: (num_envs, *shape) clipped to the space's bounds."""
        if self.is_discrete:
            return np.asarray(action, dtype=np.int64).reshape(self.num_envs)
        space = self.action_space
        action = np.asarray(action, dtype=space.dtype).reshape(self.num_envs, *space.shape)
        return np.clip(action, space.low, space.high)

    def _scale_reward(self, reward: np.ndarray) -> np.ndarray:
        if self.reward_scale is None:
            return reward.astype(np.float32)
        if self.reward_scale == "sign":
            return np.sign(reward).astype(np.float32)
        return (reward * self.reward_scale).astype(np.float32)

    def _record_episodes(self, idx: np.ndarray) -> None:
        """Stores the raw returns and lengths of the envs idx that just finished an episode."""
        returns = self._ep_returns[idx]
        self.last_returns[idx] = returns
        self.last_lengths[idx] = self._ep_lengths[idx]
        pos = (self.num_episodes + np.arange(idx.size)) % self._recent.size
        self._recent[pos] = returns
        self.num_episodes += idx.size
        self._ep_returns[idx] = 0.0
        self._ep_lengths[idx] = 0

    def recent_returns(self) -> np.ndarray:
        """Raw returns of the most recently finished episodes (up to RECENT_SIZE), oldest first."""
        n = min(self.num_episodes, self._recent.size)
        return self._recent[(self.num_episodes - n + np.arange(n)) % self._recent.size]

    @property
    def total_reward(self) -> float:
        """Mean over envs of each one's last finished raw return; nan before any finished."""
        finished = self.last_returns[~np.isnan(self.last_returns)]
        return float(finished.mean()) if finished.size else float("nan")

    @property
    def done(self) -> bool:
        return self.clock.frame >= self.max_frame

    def state_dict(self) -> dict[str, Any]:
        """What a resume restores: the clock and the observation statistics (plain numbers)."""
        return {"clock": self.clock.state_dict(),
                "obs_norm": self.obs_norm.state_dict() if self.obs_norm is not None else None}

    def load_state_dict(self, d: dict[str, Any]) -> None:
        if (d["obs_norm"] is None) != (self.obs_norm is None):
            raise LabError(f"env '{self.name}': normalize_state differs from the saved env state")
        self.clock.load_state_dict(d["clock"])
        if self.obs_norm is not None:
            self.obs_norm.load_state_dict(d["obs_norm"])

    def close(self) -> None:
        self.u_env.close()

    def __repr__(self) -> str:
        return f"Env({self.name}, num_envs={self.num_envs}, {self.clock})"
