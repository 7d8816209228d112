"""A live progress line in a terminal (frame, fps, latest return, ETA); log lines otherwise."""

from __future__ import annotations

import sys
import time

from slm_lab.experiment.loop import Callback, Loop

REFRESH_S = 1.0
EVERY_T = 64  # steps between looks at the clock: the return it shows is a nanmean over envs


class ProgressLine(Callback):
    """Rewrites one stderr line at most once a second. Inactive when stderr is not a terminal
    (CI, log files), where the sessions' periodic log lines report progress instead."""

    def __init__(self, name: str, max_frame: int, active: bool | None = None):
        self.name, self.max_frame = name, max_frame
        self.active = sys.stderr.isatty() if active is None else active
        self._last = (time.perf_counter(), 0)  # (time, frame) of the last refresh

    def on_step(self, loop: Loop) -> None:
        if self.active and loop.env.clock.t % EVERY_T == 0:  # total_reward costs: skip it unless shown
            self.update(loop.env.clock.frame, loop.env.total_reward)

    def on_end(self, loop: Loop) -> None:
        self.close()

    def update(self, frame: int, total_reward: float) -> None:
        now = time.perf_counter()
        last_t, last_frame = self._last
        if not self.active or now - last_t < REFRESH_S:
            return
        fps = (frame - last_frame) / (now - last_t)
        eta = (self.max_frame - frame) / fps if fps > 0 else float("inf")
        sys.stderr.write(f"\r{self.name} frame {frame}/{self.max_frame} | fps {fps:.0f} | "
                         f"return {total_reward:.2f} | ETA {_fmt(eta)}   ")
        sys.stderr.flush()
        self._last = (now, frame)

    def close(self) -> None:
        if self.active:
            sys.stderr.write("\n")
            sys.stderr.flush()


def _fmt(seconds: float) -> str:
    if seconds == float("inf"):
        return "?"
    minutes, s = divmod(int(seconds), 60)
    h, m = divmod(minutes, 60)
    return f"{h}:{m:02d}:{s:02d}"
