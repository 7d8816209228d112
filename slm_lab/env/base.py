"""The lab's Env: a gymnasium vector env (always, num_envs ≥ 1) with the lab's bookkeeping.

It auto-resets in the same step, keeps terminated and truncated apart, gives the true
successor of every env in info["final_obs"], tracks episode returns on raw rewards, scales
rewards, normalises observations and ticks the Clock (docs/CONTRACTS.md, "Env").
"""

from __future__ import annotations

import functools
import importlib
import os
import sys
import warnings
from collections.abc import Callable
from types import ModuleType
from typing import Any

import gymnasium as gym
import numpy as np

from slm_lab.env import playground, wrappers
from slm_lab.env.ale_vector import make_ale_vector_env, uses_ale_vector
from slm_lab.env.clock import Clock
from slm_lab.env.normalize import ReturnNorm, RunningNorm, clip_bound
from slm_lab.env.vector import make_vector_env
from slm_lab.lib.error import LabError, did_you_mean
from slm_lab.lib.logger import get_logger

# the book's specs use CartPole-v0 (200-step cap) on purpose
warnings.filterwarnings("ignore", message=".*The environment .* is out of date", category=DeprecationWarning)
from slm_lab.spec.sections import EnvSpec

logger = get_logger(__name__)

RECENT_SIZE = 100  # finished-episode returns kept for metrics, at least one per env
ATARI_SKIP = 4  # frames per agent step (MaxAndSkip)
ATARI_FRAME_OP_LEN = 4  # the book's and Mnih et al.'s stack, also for v5 specs that give none
ATARI_SIZE = (84, 84)  # frames' (width, height) unless env.image_downsize says otherwise


def ensure_registered(name: str) -> None:
    """Registers ale-py's Atari ids on first need: importing ale_py is slow and often unneeded."""
    if name in gym.registry:
        return
    try:
        import ale_py
    except ImportError:
        return
    gym.register_envs(ale_py)


def _check_spec(env_spec: EnvSpec) -> str | None:
    """Fails early, with the env name, on an unknown id or preprocessing keys that do not fit it;
    returns the gymnasium id the name resolves to (None for an env class or a Playground task)."""
    if env_spec.name.startswith(playground.PREFIX):
        return None  # spec/env_ids.py checked the task name against Playground's registry
    env_class, env_id = resolve_env(env_spec.name)
    if env_class is None:
        ensure_registered(env_id)
        if env_id not in gym.registry:
            hint = did_you_mean(env_id, gym.registry.keys())
            raise LabError(f"env '{env_spec.name}' is not a registered gymnasium id{hint}")
    if env_id is not None and wrappers.is_atari(env_id):
        return env_id
    for key in ("life_loss_info", "image_downsize"):
        if getattr(env_spec, key):
            raise LabError(f"env '{env_spec.name}': {key} needs an Atari (ALE) env")
    if env_spec.frame_op is not None and env_spec.frame_op_len is None:
        raise LabError(f"env '{env_spec.name}': frame_op '{env_spec.frame_op}' needs frame_op_len")
    return env_id


def make_single_env(env_spec: EnvSpec, render_mode: str | None = None, training: bool = True) -> gym.Env:
    """One sub-env with its wrapper chain: the one place per-env preprocessing goes.

    `training` False (eval, enjoy, random baselines) plays full Atari games: no life-loss ends.
    """
    kwargs: dict[str, Any] = env_spec.env_kwargs
    if render_mode:
        kwargs["render_mode"] = render_mode
    if env_spec.repeat_action_probability is not None:
        kwargs["repeat_action_probability"] = env_spec.repeat_action_probability
    env_class, env_id = resolve_env(env_spec.name)
    if env_class is not None:
        env = _construct(env_spec, env_class, **kwargs)
        return _stack_frames(gym.wrappers.TimeLimit(env, env_spec.max_t) if env_spec.max_t else env, env_spec)
    ensure_registered(env_id)
    if wrappers.is_atari(env_id):
        return _make_atari(env_spec, env_id, kwargs, training)
    # max_episode_steps replaces the id's registered TimeLimit rather than stacking a second one
    return _stack_frames(_construct(env_spec, gym.make, env_id, max_episode_steps=env_spec.max_t, **kwargs),
                         env_spec)


def _construct(env_spec: EnvSpec, make: Callable[..., gym.Env], *args: Any, **kwargs: Any) -> gym.Env:
    """make(*args, **kwargs); an env that rejects the spec's keyword arguments is bad input."""
    try:
        return make(*args, **kwargs)
    except (TypeError, ValueError, AssertionError) as err:  # gymnasium envs check values by assert
        if not env_spec.env_kwargs:
            raise
        raise LabError(f"env '{env_spec.name}' rejects the spec's keyword arguments "
                       f"{env_spec.env_kwargs}: {err}") from err


def _make_atari(env_spec: EnvSpec, env_id: str, kwargs: dict[str, Any], training: bool) -> gym.Env:
    """An ALE game with the book's preprocessing (wrappers.wrap_atari), frames resized to
    image_downsize ([width, height], 84×84 by default).

    frameskip=1 because MaxAndSkip does the skipping (ALE/*-v5 ids would skip 4 on their own);
    their sticky actions (0.25) stay unless the spec sets repeat_action_probability. max_t counts
    agent steps, so the emulator's limit is max_t · 4 frames, below the return tracking.
    """
    max_frames = env_spec.max_t * ATARI_SKIP if env_spec.max_t else None
    env = _construct(env_spec, gym.make, env_id, max_episode_steps=max_frames, frameskip=1,
                     obs_type="grayscale", **kwargs)
    return wrappers.wrap_atari(env, training, env_spec.frame_op or "concat",
                               env_spec.frame_op_len or ATARI_FRAME_OP_LEN,
                               episodic_life=env_spec.life_loss_info is not False,
                               size=env_spec.image_downsize or ATARI_SIZE)


def _make_ale_native(env_spec: EnvSpec, env_id: str, training: bool) -> gym.vector.VectorEnv:
    """ale_vector's env for the spec: a lost life ends an episode only in training, where the
    spec asks (v5's default is off); eval plays whole games."""
    kwargs = dict(env_spec.env_kwargs)
    if env_spec.repeat_action_probability is not None:
        kwargs["repeat_action_probability"] = env_spec.repeat_action_probability
    return _construct(env_spec, make_ale_vector_env, env_id, env_spec.num_envs, kwargs,
                      stack=env_spec.frame_op_len or ATARI_FRAME_OP_LEN, size=env_spec.image_downsize or ATARI_SIZE,
                      life_loss=training and bool(env_spec.life_loss_info), max_t=env_spec.max_t)


def _stack_frames(env: gym.Env, env_spec: EnvSpec) -> gym.Env:
    """frame_op over the last frame_op_len observations, e.g. the seq_len a RecurrentNet reads."""
    if env_spec.frame_op is None and env_spec.frame_op_len is None:
        return env
    return wrappers.FrameStack(env, env_spec.frame_op or "concat", env_spec.frame_op_len)


def _stack_len(env_spec: EnvSpec, is_atari: bool) -> int | None:
    """k where make_single_env tops each env with a FrameStack of k frames, else None."""
    return env_spec.frame_op_len or ATARI_FRAME_OP_LEN if is_atari else env_spec.frame_op_len


def _is_class_path(name: str) -> bool:
    return ":" in name


def import_env_module(module_name: str, name: str) -> ModuleType:
    """Import the module a `module:...` env name names, from the working directory too.

    The `slm-lab` console script does not put the working directory on sys.path (`python
    run_lab.py` and `python -m` do), so it is appended here: `examples.corridor:Corridor-v0` works
    from the repo root in every entry point, in spawned session processes (which inherit the
    working directory) and in Ray workers (which the search changes to the driver's folder).
    """
    cwd = os.getcwd()
    if cwd not in sys.path and "" not in sys.path:
        sys.path.append(cwd)
    try:
        return importlib.import_module(module_name)
    except Exception as err:  # noqa: BLE001 - a module that fails as it runs cannot be imported either
        pythonpath = os.environ.get("PYTHONPATH") or "unset"
        raise LabError(f"env '{name}': cannot import module {module_name} ({type(err).__name__}: {err}); "
                       f"the working directory is {cwd} and PYTHONPATH is {pythonpath}: run from the "
                       f"folder that holds the module, or add that folder to PYTHONPATH") from err


def resolve_env(name: str) -> tuple[type[gym.Env] | None, str | None]:
    """(env class, None) or (None, gymnasium id) of an env name.

    - `CartPole-v1`: a registered gymnasium id;
    - `package.module:ClassName`: a gymnasium.Env subclass, constructed directly;
    - `package.module:EnvId-v0` (gymnasium's own form): the module is imported first, so that
      the `gymnasium.register` calls it makes run, then the id it registered is made.
    """
    if not _is_class_path(name):
        return None, name
    module_name, _, attr = name.partition(":")
    module = import_env_module(module_name, name)
    env_class = getattr(module, attr, None)
    if env_class is None:
        if attr in gym.registry:
            return None, attr
        hint = did_you_mean(attr, [*gym.registry.keys(), *dir(module)])
        raise LabError(f"env '{name}': {module_name} has no gymnasium.Env class {attr} and registers "
                       f"no env id {attr}{hint}")
    if not (isinstance(env_class, type) and issubclass(env_class, gym.Env)):
        raise LabError(f"env '{name}': {attr} is not a gymnasium.Env subclass")
    return env_class, None


def _action_info(space: gym.Space, name: str) -> tuple[bool, int]:
    """(is_discrete, action_dim) of a single-env action space."""
    if isinstance(space, gym.spaces.Discrete):
        return True, int(space.n)
    if isinstance(space, gym.spaces.Box):
        return False, int(space.shape[0])
    raise LabError(f"env '{name}': action space {space} is not supported yet (Discrete or Box)")


class Env:
    """A vector env of `num_envs` copies of one gymnasium id; see docs/CONTRACTS.md."""

    def __init__(self, env_spec: EnvSpec, seed: int | None = None, render_mode: str | None = None,
                 training: bool = True):
        env_id = _check_spec(env_spec)
        self.name = env_spec.name
        self.training = training
        # Atari episodes (lives, in training) are not games: scores come from wrappers.GameReturn
        self.is_atari = env_id is not None and wrappers.is_atari(env_id)
        self.num_envs = env_spec.num_envs
        self.max_frame = env_spec.max_frame
        self.max_t = env_spec.max_t
        self.reward_scale = env_spec.reward_scale
        self.seed = seed
        # ALE/…-v5 ids step in ale-py's own vector env with its preprocessing, as in v5
        self.ale_native = uses_ale_vector(env_id, render_mode)
        # training only: evaluation's episodes are scored alike either way
        self.next_step = training and env_spec.autoreset_mode == "next_step"
        self.u_env = self._make_vector_env(env_spec, env_id, render_mode, training)
        self.observation_space = self.u_env.single_observation_space
        self.action_space = self.u_env.single_action_space
        self.is_discrete, self.action_dim = _action_info(self.action_space, self.name)
        self.state_dim: tuple[int, ...] = self.observation_space.shape
        # k when each observation is a FrameStack of the last k frames (oldest first), else None:
        # a replay memory then stores each frame once (memory/frames.py)
        self.frame_op_len = _stack_len(env_spec, self.is_atari)
        # uint8 images stay uint8 end to end (4x less memory; a ConvNet with normalize scales them)
        self.is_image = self.observation_space.dtype == np.uint8 and len(self.state_dim) >= 2
        self.clock = Clock(self.max_frame, self.num_envs)
        self._init_normalization(env_spec)
        self._reset_seed = seed
        if seed is not None:
            self.action_space.seed(seed)
            self.u_env.action_space.seed(seed)
        self._init_episode_tracking()
        logger.info(f"Env {self.name}: num_envs={self.num_envs}, obs {self.state_dim}, "
                    f"action {self.action_space}, max_t={self.max_t}, max_frame={self.max_frame}")

    def _make_vector_env(self, env_spec: EnvSpec, env_id: str | None, render_mode: str | None,
                         training: bool) -> gym.vector.VectorEnv:
        if self.ale_native:
            return _make_ale_native(env_spec, env_id, training)
        if env_spec.name.startswith(playground.PREFIX):
            if render_mode:
                raise LabError(f"env '{env_spec.name}': rendering a Playground task is not supported")
            return playground.PlaygroundVectorEnv(env_spec.name, self.num_envs, env_spec.max_t, self.seed)
        return make_vector_env(functools.partial(make_single_env, env_spec, render_mode, training), self.num_envs,
                               env_id, render_mode, self.next_step)

    def _init_normalization(self, env_spec: EnvSpec) -> None:
        """Observation and reward statistics (v5's keys; the book's normalize_state is
        normalize_obs), updated in training only: eval envs get the training env's (evaluate.py)."""
        normalize_obs = env_spec.normalize_obs or env_spec.normalize_state
        self.clip_obs = clip_bound(env_spec.clip_obs, normalize_obs)  # raw observations too
        self.obs_norm = RunningNorm(self.state_dim, clip=self.clip_obs) if normalize_obs else None
        self.reward_norm = ReturnNorm(self.num_envs, env_spec._gamma) if env_spec.normalize_reward else None
        if self.reward_norm is not None:
            self.reward_norm.frozen = not self.training
        clip = clip_bound(env_spec.clip_reward, env_spec.normalize_reward)
        if clip is None and self.ale_native:
            clip = 1.0  # v5 clips every reward of its ALE vector env to [-1, 1]
        self.clip_reward = (-clip, clip) if isinstance(clip, float) else clip

    def _init_episode_tracking(self) -> None:
        n = self.num_envs
        self._ep_returns = np.zeros(n, dtype=np.float64)  # running raw return of each env
        self._ep_lengths = np.zeros(n, dtype=np.int64)
        self._resetting = np.zeros(n, dtype=bool)  # next_step: the envs this step resets
        self.last_returns = np.full(n, np.nan)  # raw return of each env's last finished episode
        self.last_lengths = np.zeros(n, dtype=np.int64)
        self.num_episodes = 0  # finished since construction (clock.epi also counts resumed ones)
        self._recent = np.full(max(RECENT_SIZE, n), np.nan)  # ring of finished returns

    def reset(self, seed: int | None = None) -> np.ndarray:
        """Resets every sub-env (discarding unfinished episodes); (num_envs, *obs_shape) float32
        (uint8 for images).

        `seed` re-seeds sub-env i with seed + i (a resumed run); by default only the first reset
        uses the env's seed.
        """
        # a new game even where EpisodicLife would only move on to the next life
        options = {"new_game": True} if self.is_atari else None
        obs, _info = self.u_env.reset(seed=self._reset_seed if seed is None else seed, options=options)
        self._reset_seed = None  # later resets continue each sub-env's RNG instead of replaying it
        self._ep_returns[:] = 0.0
        self._ep_lengths[:] = 0
        self._resetting[:] = False
        if self.reward_norm is not None:
            self.reward_norm.reset()
        return self._process_obs(obs, update=True)

    def _process_obs(self, obs: np.ndarray, update: bool) -> np.ndarray:
        """float32 or uint8 images (a copy we own), normalised or clipped if asked; final observations
        do not update the statistics because the rows they replace were already counted as next
        states."""
        if self.obs_norm is None and self.clip_obs is None:
            return obs.copy() if self.is_image else obs.astype(np.float32)
        state = obs.astype(np.float32)
        if self.obs_norm is None:
            return np.clip(state, -self.clip_obs, self.clip_obs, out=state)
        if update:
            self.obs_norm.update(state)
        return self.obs_norm.normalize(state)

    def step(self, action: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        """One vector step; returns next_state, reward (scaled), terminated, truncated, info.

        Where an env finished, next_state is its reset observation and info["final_obs"] its
        terminal one; elsewhere info["final_obs"] equals next_state. With next_step autoreset,
        next_state is the terminal observation, and the next step resets that env (reward 0).
        """
        obs, reward, terminated, truncated, info = self.u_env.step(self._prep_action(action))
        done = terminated | truncated
        next_state = self._process_obs(obs, update=True)
        final_obs = next_state.copy()
        self._ep_returns += reward
        self._ep_lengths += 1
        if self.next_step:  # a reset step is no step of an episode
            self._ep_lengths[self._resetting] = 0
            self._resetting = done
        num_done = 0
        if done.any():
            idx = np.flatnonzero(done)
            if not self.next_step:
                final_obs[idx] = self._process_obs(np.stack(info["final_obs"][idx]), update=False)
            ended, returns = self._ended_games(idx, info)
            self._record_episodes(ended, returns)
            num_done = ended.size
        info["final_obs"] = final_obs
        self.clock.tick_step(num_done)
        return next_state, self._shape_reward(reward, terminated, truncated), terminated, truncated, info

    def _prep_action(self, action: Any) -> np.ndarray:
        """Discrete: int64 (num_envs,); Box: (num_envs, *shape) clipped to the space's bounds."""
        if self.is_discrete:
            return np.asarray(action, dtype=np.int64).reshape(self.num_envs)
        space = self.action_space
        action = np.asarray(action, dtype=space.dtype).reshape(self.num_envs, *space.shape)
        return np.clip(action, space.low, space.high)

    def _shape_reward(self, reward: np.ndarray, terminated: np.ndarray, truncated: np.ndarray) -> np.ndarray:
        """What learners see: reward_scale, then normalize_reward, then clip_reward (float32)."""
        if self.reward_scale == "sign":
            reward = np.sign(reward)
        elif self.reward_scale is not None:
            reward = reward * self.reward_scale
        if self.reward_norm is not None:
            reward = self.reward_norm(reward, terminated, truncated)
        if self.clip_reward is not None:
            reward = np.clip(reward, *self.clip_reward)
        return reward.astype(np.float32)

    def _ended_games(self, idx: np.ndarray, info: dict) -> tuple[np.ndarray, np.ndarray]:
        """Of the envs idx that just finished an episode, those whose game ended, and raw returns.

        Atari: a lost life ends an episode in training but not the game; the game's return is
        summed below every wrapper, so it includes rewards the agent never saw (no-ops, FIRE).
        """
        if not self.is_atari:
            return idx, self._ep_returns[idx]
        final_info = info["final_info"]
        if "game_return" not in final_info:
            return idx[:0], self._ep_returns[:0]
        ended = idx[final_info["_game_return"][idx]]
        return ended, final_info["game_return"][ended].astype(np.float64)

    def _record_episodes(self, idx: np.ndarray, returns: np.ndarray) -> None:
        """Stores the raw returns and lengths of the envs idx that just finished a game."""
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
        """What a resume restores: the clock and the observation and reward statistics (plain
        numbers)."""
        return {"clock": self.clock.state_dict(),
                "obs_norm": self.obs_norm.state_dict() if self.obs_norm is not None else None,
                "reward_norm": self.reward_norm.state_dict() if self.reward_norm is not None else None}

    def load_state_dict(self, d: dict[str, Any]) -> None:
        for key, keys in (("obs_norm", "normalize_obs / normalize_state"), ("reward_norm", "normalize_reward")):
            # .get: checkpoints written before reward statistics existed have no reward_norm
            if (d.get(key) is None) != (getattr(self, key) is None):
                raise LabError(f"env '{self.name}': {keys} differs from the saved env state")
        self.clock.load_state_dict(d["clock"])
        if self.obs_norm is not None:
            self.obs_norm.load_state_dict(d["obs_norm"])
        if self.reward_norm is not None:
            self.reward_norm.load_state_dict(d["reward_norm"])

    def close(self) -> None:
        self.u_env.close()

    def __repr__(self) -> str:
        return f"Env({self.name}, num_envs={self.num_envs}, {self.clock})"
