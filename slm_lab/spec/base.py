"""Base of every typed spec section: unknown keys are errors, never silently ignored."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict


class SpecModel(BaseModel):
    """A strict spec section. Subclasses declare their keys as typed fields with defaults."""

    model_config = ConfigDict(extra="forbid", frozen=False, validate_assignment=True)


class ScheduleSpec(SpecModel):
    """A value decayed over clock steps (book ch. 4 explore_var, entropy_coef, clip_eps).

    `frequency` and `decay_rate` are only read by rate_decay and periodic_decay.
    """

    name: Literal["no_decay", "linear_decay", "rate_decay", "periodic_decay"] = "no_decay"
    start_val: float
    end_val: float | None = None
    start_step: int = 0
    end_step: int = 0
    frequency: float | None = None
    decay_rate: float | None = None
