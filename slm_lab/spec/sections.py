"""The env and meta sections of the canonical spec (docs/ARCHITECTURE.md §3)."""

from __future__ import annotations

import contextlib
from typing import Any, Literal

from pydantic import ConfigDict, Field, PositiveFloat, PositiveInt, PrivateAttr, field_validator, model_validator

from slm_lab.spec.base import SpecModel


class EnvSpec(SpecModel):
    """Environment: a gymnasium id (old Gym ids are mapped), vectorisation and preprocessing.

    Any other key is a keyword argument of the env (`gymnasium.make`, e.g. LunarLander's
    `continuous`), checked against the env's signature (env/kwargs.py) when the spec loads.
    """

    model_config = ConfigDict(SpecModel.model_config, extra="allow")

    name: str
    num_envs: int = Field(1, ge=1)
    max_t: int | None = Field(None, ge=1)
    max_frame: int = Field(ge=1)
    normalize_state: bool = False  # the book's key: normalize_obs (with clip_obs) under its name
    normalize_obs: bool = False  # running mean/std of each observation entry (v5)
    # ±bound of observations (normalised or raw); "auto": 10 when normalising, else none (v5's default)
    clip_obs: PositiveFloat | Literal["auto"] | None = "auto"
    normalize_reward: bool = False  # reward / running std of the discounted return (algorithm's gamma)
    # ±bound or [low, high] of rewards; "auto": 10 when normalising them, else none (v5's default)
    clip_reward: PositiveFloat | tuple[float, float] | Literal["auto"] | None = "auto"
    reward_scale: float | Literal["sign"] | None = None
    frame_op: Literal["concat", "stack"] | None = None
    frame_op_len: int | None = Field(None, ge=1)
    image_downsize: tuple[PositiveInt, PositiveInt] | None = None  # Atari frames' [width, height] (84, 84)
    life_loss_info: bool | None = None  # None: on for Atari in training (the book), as v5 specs set
    repeat_action_probability: float | None = Field(None, ge=0.0, le=1.0)
    seed: int | None = None
    # same_step: a copy whose episode ends is reset in that step, its final observation kept apart.
    # next_step (gymnasium's default, as the original lab ran): the following step resets it,
    # ignores its action and gives reward 0, and training stores that step as the original did
    autoreset_mode: Literal["same_step", "next_step"] = "same_step"
    # the algorithm's discount, which normalize_reward discounts returns with (set by Spec)
    _gamma: float = PrivateAttr(0.99)

    @field_validator("max_frame", "max_t", mode="before")
    @classmethod
    def _numeric_string(cls, value: Any) -> Any:
        """'1e7' (YAML 1.2 reads it as a number, PyYAML leaves it a string) → 10000000."""
        if isinstance(value, str):
            with contextlib.suppress(ValueError):
                number = float(value)
                if number.is_integer():
                    return int(number)
        return value

    @field_validator("clip_reward")
    @classmethod
    def _clip_range(cls, value: Any) -> Any:
        if isinstance(value, tuple) and not value[0] < value[1]:
            raise ValueError("expected [low, high] with low < high")
        return value

    @model_validator(mode="after")
    def _env_kwargs(self) -> EnvSpec:
        if self.model_extra:
            from slm_lab.env.kwargs import check_env_kwargs  # the env package imports this module

            check_env_kwargs(self.name, self.model_extra, type(self).model_fields)
        return self

    @model_validator(mode="after")
    def _next_step_env(self) -> EnvSpec:
        if self.autoreset_mode == "next_step":
            from slm_lab.env.kwargs import check_next_step  # the env package imports this module

            check_next_step(self.name)
        return self

    @property
    def env_kwargs(self) -> dict[str, Any]:
        """The keys the lab does not read: keyword arguments of the env."""
        return dict(self.model_extra or {})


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
    # experiment trackers beside TensorBoard (slm_lab/experiment/trackers.py), each an optional extra
    trackers: list[Literal["mlflow", "wandb"]] = Field(default_factory=list)
    mlflow_uri: str | None = None  # unset: MLFLOW_TRACKING_URI, else MLflow's default store
    wandb_project: str | None = None  # unset: WANDB_PROJECT, else "slm-lab"
    wandb_mode: Literal["offline", "online"] | None = None  # unset: WANDB_MODE, else offline

    @field_validator("trackers", mode="before")
    @classmethod
    def _tracker_names(cls, value: Any) -> Any:
        """`--set meta.trackers=mlflow,wandb` gives a string: its comma-separated names, each once."""
        if isinstance(value, str):
            value = [name.strip() for name in value.split(",") if name.strip()]
        if isinstance(value, list) and all(isinstance(name, str) for name in value):
            return list(dict.fromkeys(value))
        return value  # anything else: pydantic's own error
