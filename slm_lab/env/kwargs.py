"""Env keys the lab does not read are keyword arguments of the env (as in v5's make_env).

Checked when the spec loads, against the env's constructor signature, so that a misspelt key
fails in one line before any run folder is made (an env whose constructor takes **kwargs
accepts any name; the values themselves are checked when the env is made).
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Iterable
from typing import Any

import gymnasium as gym

from slm_lab.env import ale_vector, playground, wrappers
from slm_lab.env.base import ensure_registered, resolve_env
from slm_lab.lib.error import SpecError, did_you_mean

# gymnasium.make's own keywords that a spec may pass on
MAKE_KEYWORDS = ("disable_env_checker",)
# keywords the lab sets itself, and the spec key to use instead
LAB_SET = {"render_mode": "the lab renders in enjoy@ mode", "max_episode_steps": "use env.max_t"}
ATARI_SET = {"frameskip": "the lab's Atari preprocessing skips 4 frames itself (MaxAndSkip)",
             "obs_type": "the lab's Atari preprocessing reads grayscale frames"}


def _creator(name: str) -> tuple[Callable | None, dict[str, str]]:
    """(constructor, keys the lab sets for it) of an env name; None when the id is unknown.
    ALE/…-v5 ids are built as ale-py's vector env (ale_vector.py), so its keywords count."""
    env_class, env_id = resolve_env(name)
    if env_class is not None:
        return env_class, LAB_SET
    ensure_registered(env_id)
    if env_id not in gym.registry:
        return None, LAB_SET  # reported as an unknown id where the env is made
    if ale_vector.uses_ale_vector(env_id, None):
        entry, reserved = gym.registry[env_id].vector_entry_point, {**LAB_SET, **ATARI_SET, **ale_vector.LAB_SET}
    else:
        atari = ATARI_SET if wrappers.is_atari(env_id) else {}
        entry, reserved = gym.registry[env_id].entry_point, {**LAB_SET, **atari}
    creator = gym.envs.registration.load_env_creator(entry) if isinstance(entry, str) else entry
    return creator, reserved


def _parameters(creator: Callable) -> tuple[set[str], bool]:
    """(keyword names, whether it takes **kwargs) of a constructor."""
    params = inspect.signature(creator).parameters.values()
    names = {p.name for p in params if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)}
    return names - {"self"}, any(p.kind is p.VAR_KEYWORD for p in params)


def check_env_kwargs(name: str, kwargs: dict[str, Any], lab_keys: Iterable[str]) -> None:
    """SpecError at `env.<key>` for a key that is neither the lab's nor the env's keyword."""
    creator, reserved = _creator(name)
    if creator is None:
        return
    names, takes_any = _parameters(creator)
    names -= reserved.keys()
    for key in kwargs:
        if key in reserved:
            raise SpecError(f"'{key}' is set by the lab for {name}: {reserved[key]}", key_path=f"env.{key}")
        if key not in names and key not in MAKE_KEYWORDS and not takes_any:
            hint = did_you_mean(key, [*lab_keys, *names])
            raise SpecError(f"unknown key '{key}'{hint}: neither a lab env key nor a keyword argument "
                            f"of {name} (it takes: {', '.join(sorted(names)) or 'none'})",
                            key_path=f"env.{key}")


def check_next_step(name: str) -> None:
    """SpecError at `env.autoreset_mode` where next_step cannot apply: an Atari game's score and
    a Playground task's final observation come from resets in the same step."""
    if not name.startswith(playground.PREFIX):
        env_class, env_id = resolve_env(name)
        if env_class is not None:
            return
        ensure_registered(env_id)
        if not wrappers.is_atari(env_id):
            return
    raise SpecError(f"env '{name}': next_step is for gymnasium's own vector envs; Atari and Playground envs "
                    "reset in the same step here (use same_step)", key_path="env.autoreset_mode")
