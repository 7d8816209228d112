"""The lab's clock: counts vector steps, frames, episodes, optimiser steps and wall time."""

from __future__ import annotations

import time
from typing import Any

UNITS = ("t", "frame", "epi", "opt_step", "wall_t")


class Clock:
    """Counters of one session; `frame` = t · num_envs (every vector step is num_envs frames).

    Wall time accumulates across a save/resume: `load_state_dict` restores the time already
    spent and the clock keeps counting from there.
    """

    def __init__(self, max_frame: int, num_envs: int = 1):
        self.max_frame = max_frame
        self.num_envs = num_envs
        self.t = 0
        self.epi = 0
        self.opt_step = 0
        self._wall_offset = 0.0
        self._start = time.perf_counter()

    @property
    def frame(self) -> int:
        return self.t * self.num_envs

    @property
    def wall_t(self) -> float:
        """Seconds since start, plus those of earlier runs this clock was resumed from."""
        return self._wall_offset + time.perf_counter() - self._start

    def tick_step(self, num_done: int = 0) -> None:
        """One vector step, during which `num_done` episodes finished."""
        self.t += 1
        self.epi += num_done

    def tick_opt(self, n: int = 1) -> None:
        self.opt_step += n

    def get(self, unit: str) -> int | float:
        """The counter named `unit` (one of UNITS), e.g. for a schedule or checkpoint frequency."""
        if unit not in UNITS:
            raise ValueError(f"unknown clock unit '{unit}', expected one of {UNITS}")
        return getattr(self, unit)

    def state_dict(self) -> dict[str, Any]:
        """Plain numbers only, so it saves as JSON or with torch.save(weights_only=True)."""
        return {"t": self.t, "frame": self.frame, "epi": self.epi, "opt_step": self.opt_step,
                "wall_t": self.wall_t}

    def load_state_dict(self, d: dict[str, Any]) -> None:
        self.t, self.epi, self.opt_step = int(d["t"]), int(d["epi"]), int(d["opt_step"])
        self._wall_offset = float(d["wall_t"])
        self._start = time.perf_counter()

    def __repr__(self) -> str:
        return (f"Clock(t={self.t}, frame={self.frame}, epi={self.epi}, "
                f"opt_step={self.opt_step}, wall_t={self.wall_t:.1f})")
