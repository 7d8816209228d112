"""The env and meta sections of the canonical spec (docs/ARCHITECTURE.md §3)."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import Field

from slm_lab.spec.base import SpecModel


class EnvSpec(SpecModel):
    """Environment: a gymnasium id (old Gym ids are mapped), vectorisation and preprocessing."""

    name: str
    num_envs: int = Field(1, ge=1)
    max_t: int | None = Field(None, ge=1)
    max_frame: int = Field(ge=1)
    normalize_state: bool = False
    reward_scale: float | Literal["sign"] | None = None
    frame_op: Literal["concat", "stack"] | None = None
    frame_op_len: int | None = Field(None, ge=1)
    life_loss_info: bool | None = None  # None: on for Atari in training (the book), as v5 specs set
    repeat_action_probability: float | None = Field(None, ge=0.0, le=1.0)
    seed: int | None = None


class MetaSpec(SpecModel):
    """Run control: sessions, trials, checkpoint frequencies (in frames), search settings."""

    distributed: Literal[False, "shared", "synced"] = False
    eval_frequency: int = Field(1000, ge=1)
    log_frequency: int | None = Field(None, ge=1)
    max_session: int = Field(1, ge=1)
    max_trial: int = Field(1, ge=1)
    rigorous_eval: int | None = Field(None, ge=0)
    train_mode: bool | None = None
    search: Literal["RandomSearch"] | None = None
    search_resources: dict[str, float] = Field(default_factory=dict)
    search_scheduler: dict[str, Any] | None = None
    random_seed: int | None = None
    checkpoint_memory: bool = False  # also checkpoint a replay memory for train@ (size-checked)
