"""Old Gym, Roboschool and pybullet env ids → current gymnasium ids, checked against gymnasium's
registry; an unregistered id that cannot exist here gets its reason (spec/unsupported.py)."""

from __future__ import annotations

import functools
import importlib.util
import re
from typing import Any

from slm_lab.lib.error import SpecError, did_you_mean
from slm_lab.lib.logger import get_logger
from slm_lab.spec import unsupported

logger = get_logger(__name__)

# CartPole-v0 is kept on purpose: the book's results depend on its 200-step cap.
ENV_ID_MAP = {
    "Pendulum-v0": "Pendulum-v1",
    "LunarLander-v2": "LunarLander-v3",
    "LunarLanderContinuous-v2": "LunarLanderContinuous-v3",
    "BipedalWalker-v2": "BipedalWalker-v3",
    "BipedalWalkerHardcore-v2": "BipedalWalkerHardcore-v3",
    "CarRacing-v0": "CarRacing-v3",
    "CarRacing-v1": "CarRacing-v3",
    "CarRacing-v2": "CarRacing-v3",
}
MUJOCO_ENVS = ("Ant", "HalfCheetah", "Hopper", "Humanoid", "HumanoidStandup", "InvertedDoublePendulum",
               "InvertedPendulum", "Pusher", "Reacher", "Swimmer", "Walker2d")
_OLD_MUJOCO = re.compile(rf"({'|'.join(MUJOCO_ENVS)})-v[0-4]")
# the book's Roboschool and pybullet tasks that gymnasium's MuJoCo v5 has (same robot, same goal;
# models, rewards and returns differ, so the book's scores do not carry over)
BULLET_TASKS = {"HalfCheetah": "HalfCheetah", "Hopper": "Hopper", "Walker2d": "Walker2d", "Walker2D": "Walker2d",
                "Ant": "Ant", "Humanoid": "Humanoid", "InvertedPendulum": "InvertedPendulum",
                "InvertedDoublePendulum": "InvertedDoublePendulum", "Reacher": "Reacher"}
_BULLET = re.compile(rf"(?:Roboschool({'|'.join(BULLET_TASKS)})-v1|({'|'.join(BULLET_TASKS)})BulletEnv-v0)")


@functools.cache
def registered_env_ids() -> frozenset[str]:
    """All ids gymnasium knows, Atari (ale-py) included."""
    import gymnasium

    try:
        import ale_py

        gymnasium.register_envs(ale_py)
    except ImportError:  # without ale-py only Atari ids are missing, reported as unknown
        pass
    return frozenset(gymnasium.envs.registry)


PLAYGROUND_PREFIX = "playground/"  # MuJoCo Playground task ids (env/playground.py)


@functools.cache
def playground_tasks() -> frozenset[str] | None:
    """MuJoCo Playground's task names; None without the optional `playground` extra."""
    if importlib.util.find_spec("mujoco_playground") is None:
        return None
    from mujoco_playground import registry

    return frozenset(registry.ALL_ENVS)


def playground_tasks_missing_assets() -> frozenset[str]:
    """The Playground tasks that cannot load yet: its locomotion and manipulation tasks load robot
    models from mujoco_menagerie, which playground would clone from GitHub on the task's first
    load; the lab downloads nothing at run time, so that clone is a set-up step."""
    from mujoco_playground import registry
    from mujoco_playground._src import mjx_env

    if mjx_env.MENAGERIE_PATH.exists():
        return frozenset()
    return frozenset(registry.locomotion.ALL_ENVS) | frozenset(registry.manipulation.ALL_ENVS)


def _check_playground_id(env_id: str) -> None:
    tasks = playground_tasks()
    if tasks is None:
        unsupported.check_env_id(env_id)
    task = env_id.removeprefix(PLAYGROUND_PREFIX)
    if task not in tasks:
        raise SpecError(f"unknown MuJoCo Playground task '{task}'{did_you_mean(task, tasks)}", key_path="env.name")
    if task in playground_tasks_missing_assets():
        raise unsupported.UnsupportedSpecError("playground_assets", f"env '{env_id}'", key_path="env.name")


def is_entry_point(env_name: str) -> bool:
    """`package.module:ClassName` names a custom env class, not a registry id."""
    return ":" in env_name


def _current_id(env_id: str) -> str:
    if mujoco := _OLD_MUJOCO.fullmatch(env_id):
        return f"{mujoco.group(1)}-v5"
    if bullet := _BULLET.fullmatch(env_id):
        return f"{BULLET_TASKS[bullet.group(1) or bullet.group(2)]}-v5"
    return ENV_ID_MAP.get(env_id, env_id)


def map_env_id(env_id: str) -> str:
    """The current gymnasium id for `env_id`; logs when it changes. Unregistered: an
    UnsupportedSpecError where the id cannot exist here, else a SpecError."""
    if is_entry_point(env_id):
        return env_id
    if env_id.startswith(PLAYGROUND_PREFIX):
        _check_playground_id(env_id)
        return env_id
    new_id = _current_id(env_id)
    registry = registered_env_ids()
    if new_id not in registry:
        unsupported.check_env_id(env_id)
        raise SpecError(f"unknown env id '{env_id}'{did_you_mean(new_id, registry)}", key_path="env.name")
    if new_id != env_id:
        logger.info(f"env id {env_id} mapped to {new_id}")
    return new_id


def check_env_supported(env: Any) -> None:
    """UnsupportedSpecError for an env section whose id cannot exist here."""
    name = env.get("name") if isinstance(env, dict) else None
    if isinstance(name, str) and name.startswith(PLAYGROUND_PREFIX):
        _check_playground_id(name)
    elif isinstance(name, str) and not is_entry_point(name) and _current_id(name) not in registered_env_ids():
        unsupported.check_env_id(name)


def map_spec_env_ids(spec: dict) -> dict:
    """The canonical dict with env.name mapped, and env names in `env.name` search lists too."""
    env = spec.get("env")
    if isinstance(env, dict) and isinstance(env.get("name"), str):
        env["name"] = map_env_id(env["name"])
    for key, values in spec.get("search", {}).items():
        if key.rpartition("__")[0] == "env.name" and isinstance(values, list):
            spec["search"][key] = [map_env_id(v) if isinstance(v, str) else v for v in values]
    return spec
