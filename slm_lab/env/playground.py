"""MuJoCo Playground tasks (`playground/NAME`) as a gymnasium vector env, as v5 runs them.

Playground's tasks are JAX programs: all copies step at once in one jitted call (MJX physics),
with brax's episode wrapper (time limit, action repeat) and playground's auto-reset to each
copy's cached first state, as v5's adapter wraps them. Arrays cross into numpy at this boundary.
What this adapter adds for the lab's Env: the true successor of every copy in info["final_obs"]
(the auto-reset overwrites it with the reset observation), and terminated apart from truncated
(brax marks a time limit in info["truncation"]).

Optional: `pip install -e '.[playground]'` (PyPI `playground`: jax, brax, mujoco-mjx). On a CPU
the physics runs MJX's JAX implementation; on a GPU, MuJoCo Warp's (v5's choice).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector.utils import batch_space

from slm_lab.spec.env_ids import PLAYGROUND_PREFIX as PREFIX
EPISODE_LENGTH = 1000  # physics steps, v5's (playground's dm_control suite length); env.max_t replaces it
ACTION_REPEAT = {"PendulumSwingup": 4}  # v5's, from playground's own training configs


def _wrapped(name: str, max_t: int | None):
    """The task, vmapped, in brax's episode wrapper, with the final observation kept, auto-reset;
    max_t counts agent steps (each `ACTION_REPEAT` physics steps)."""
    import jax
    from brax.envs.wrappers import training as brax_training
    from mujoco_playground import registry, wrapper

    class FinalObs(wrapper.Wrapper):
        """info["final_obs"]: the step's observation before the auto-reset above replaces it."""

        def reset(self, rng):
            state = self.env.reset(rng)
            state.info["final_obs"] = state.obs
            return state

        def step(self, state, action):
            state = self.env.step(state, action)
            state.info["final_obs"] = state.obs
            return state

    config = registry.get_default_config(name)
    overrides = {"impl": "warp" if jax.default_backend() == "gpu" else "jax"} if hasattr(config, "impl") else {}
    if getattr(config, "njmax", None) == 0:
        overrides["njmax"] = None  # as v5: let playground size the constraint buffer
    env = registry.load(name, config_overrides=overrides)
    repeat = ACTION_REPEAT.get(name, 1)
    env = brax_training.EpisodeWrapper(brax_training.VmapWrapper(env), max_t * repeat if max_t else EPISODE_LENGTH,
                                       repeat)
    return env, wrapper.BraxAutoResetWrapper(FinalObs(env))


def _jit(fn):
    import jax

    return jax.jit(fn)


def _key(seed: int):
    import jax

    return jax.random.PRNGKey(seed)


def _split(key, num: int) -> tuple[Any, Any]:
    """(the next key, `num` keys for the copies' resets)."""
    import jax

    key, sub = jax.random.split(key)
    return key, jax.random.split(sub, num)


def _state_obs(obs: Any) -> Any:
    """The actor's observation: a dict's "state" entry (not its privileged state), else its entries
    joined in key order."""
    if not isinstance(obs, dict):
        return obs
    if "state" in obs:
        return obs["state"]
    import jax.numpy as jnp

    return jnp.concatenate([obs[k] for k in sorted(obs)], axis=-1)


class PlaygroundVectorEnv(gym.vector.VectorEnv):
    """`num_envs` copies of a Playground task; same-step auto-reset, actions in [-1, 1]."""

    def __init__(self, name: str, num_envs: int, max_t: int | None = None, seed: int | None = None):
        self.task = name.removeprefix(PREFIX)
        base, env = _wrapped(self.task, max_t)
        self._reset_fn, self._step_fn = _jit(env.reset), _jit(env.step)
        obs_size = base.observation_size
        if isinstance(obs_size, dict):
            obs_size = obs_size["state"] if "state" in obs_size else sum(int(np.prod(s)) for s in obs_size.values())
        self.num_envs = num_envs
        self.single_observation_space = gym.spaces.Box(-np.inf, np.inf, (int(np.prod(obs_size)),), np.float32)
        self.single_action_space = gym.spaces.Box(-1.0, 1.0, (base.action_size,), np.float32)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.metadata = {"autoreset_mode": gym.vector.AutoresetMode.SAME_STEP}
        self._key = _key(0 if seed is None else seed)
        self._state = None

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        if seed is not None:
            self._key = _key(seed)
        self._key, keys = _split(self._key, self.num_envs)
        self._state = self._reset_fn(keys)
        return np.asarray(_state_obs(self._state.obs), np.float32), {}

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        self._state = state = self._step_fn(self._state, np.asarray(actions, np.float32))
        done = np.asarray(state.done, bool)
        truncated = done & np.asarray(state.info["truncation"], bool)
        info = {"final_obs": np.asarray(_state_obs(state.info["final_obs"]), np.float32)}
        return (np.asarray(_state_obs(state.obs), np.float32), np.asarray(state.reward, np.float32),
                done & ~truncated, truncated, info)

    def close(self, **kwargs: Any) -> None:
        self._state = None
