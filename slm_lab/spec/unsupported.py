"""What some of the original lab's specs ask for and cannot exist here: a closed set of reasons.

A spec that needs one of them stops at load time with one `UnsupportedSpecError` line: the
reason's code, what in the spec needs it, why it cannot run here and what to use instead.
docs/UNSUPPORTED.md lists the original's specs that stop so (scripts/list_unsupported.py).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from slm_lab.lib.error import SpecError


@dataclass(frozen=True)
class Reason:
    why: str
    instead: str


REASONS = {
    "unity": Reason(
        "Unity ML-Agents envs run as Unity builds behind ml-agents' own bridge, not as gymnasium envs",
        "a gymnasium env of a similar task, or your own gymnasium.Env wrapper named as env "
        "'package.module:ClassName'"),
    "old_unity_name": Reason(
        "a Unity env name from the lab before the book, which the book's lab no longer registered",
        "a gymnasium id such as CartPole-v1"),
    "vizdoom": Reason(
        "vizdoom-v0 was the book's own wrapper of ViZDoom's scenario files, not a gymnasium id",
        "a gymnasium.Env that wraps ViZDoom with a Box observation and a Discrete action space, "
        "named as env 'package.module:ClassName'"),
    "playground": Reason(
        "MuJoCo Playground tasks are JAX programs that need the optional 'playground' extra "
        "(PyPI 'playground': jax, brax, mujoco-mjx), which is not installed",
        "pip install -e '.[playground]' (JAX on the CPU; playground[cuda] for a GPU), or a gymnasium "
        "MuJoCo v5 task such as HalfCheetah-v5"),
    "playground_assets": Reason(
        "MuJoCo Playground's locomotion and manipulation tasks load robot models from "
        "mujoco_menagerie, which is not fetched yet (playground would clone it from GitHub on first "
        "use; the lab downloads nothing during a run)",
        "a one-time fetch: python -c 'from mujoco_playground._src import mjx_env; "
        "mjx_env.ensure_menagerie_exists()', or a DM Control task such as playground/CheetahRun"),
    "no_gymnasium_equivalent": Reason(
        "Roboschool and pybullet are unmaintained, and gymnasium has no task like this one (their "
        "HalfCheetah, Hopper, Walker2d, Ant, Humanoid, InvertedPendulum, InvertedDoublePendulum and "
        "Reacher map to the MuJoCo v5 tasks of those names)",
        "the nearest MuJoCo v5 task, e.g. Humanoid-v5 for the Flagrun ones"),
    "multi_agent": Reason(
        "the lab trains one agent per run", "one spec per agent"),
    "multi_env": Reason(
        "the lab runs each agent in one env (of num_envs copies)",
        "one spec per env; a book spec_params env list runs a spec once per env"),
    "multi_body": Reason(
        "the book's body num pairs several agent bodies with envs; the lab runs one (num 1)",
        "env.num_envs copies of one env, or one spec per agent"),
    "not_in_original": Reason(
        "the original lab (book or v5) has no such class, so its own spec could not run there either",
        "the class it grew out of (DQN for HydraDQN; Normal for NormalTanh, Brax's tanh-squashed "
        "Gaussian, which v5's ppo_playground_humanoid names and its code never had)"),
}
# (section, key) of agent: class names the original's specs use that the original never had
NOT_IN_ORIGINAL = {("algorithm", "name"): {"HydraDQN"}, ("algorithm", "action_pdtype"): {"NormalTanh"}}
_OLD_UNITY_NAMES = {"gridworld", "3dball", "2dball", "tennis"}


class UnsupportedSpecError(SpecError):
    """A spec that needs what cannot exist here; `reason` is a key of REASONS."""

    def __init__(self, reason: str, subject: str, key_path: str):
        self.reason, self.subject = reason, subject
        about = REASONS[reason]
        super().__init__(f"cannot run here ({reason}): {subject}: {about.why}; instead use {about.instead}",
                         key_path=key_path)


def env_reason(env_id: str) -> str | None:
    """The reason an unregistered env id cannot exist here, or None when it is simply unknown."""
    if env_id.startswith("Unity"):
        return "unity"
    if env_id.lower() in _OLD_UNITY_NAMES:
        return "old_unity_name"
    if env_id.startswith("vizdoom"):
        return "vizdoom"
    if env_id.startswith("playground/"):
        return "playground"
    if env_id.startswith("Roboschool") or "BulletEnv" in env_id:
        return "no_gymnasium_equivalent"
    return None


def check_env_id(env_id: str) -> None:
    """UnsupportedSpecError when an env id gymnasium does not register has a reason here."""
    reason = env_reason(env_id)
    if reason is not None:
        raise UnsupportedSpecError(reason, f"env '{env_id}'", "env.name")


def check_section_count(section: str, count: int) -> None:
    """The book's agent and env sections are lists: more than one is multi-agent or multi-env."""
    if count != 1:
        reason = "multi_agent" if section == "agent" else "multi_env"
        raise UnsupportedSpecError(reason, f"{count} {section}s", section)


def check_body_num(num: Any) -> None:
    if num != 1:
        raise UnsupportedSpecError("multi_body", f"body num {num!r}", "body.num")


def check_components(agent: Any) -> None:
    """Component classes the original lab never had (its specs name them all the same)."""
    if not isinstance(agent, dict):
        return
    for (kind, key), names in NOT_IN_ORIGINAL.items():
        component = agent.get(kind)
        name = component.get(key) if isinstance(component, dict) else None
        if isinstance(name, str) and name in names:
            subject = f"{kind} '{name}'" if key == "name" else f"{key} '{name}'"
            raise UnsupportedSpecError("not_in_original", subject, f"agent.{kind}.{key}")
