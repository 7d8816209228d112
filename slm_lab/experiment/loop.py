"""The one loop that steps an agent in an env (docs/ARCHITECTURE.md §2), with callbacks.

A training session, the learning tests and every play without training (rigorous eval,
`enjoy@`, `eval@`) run `Loop`. What happens around the steps (checkpoint files, eval episodes,
the progress line, the trackers, a search's reports) is a `Callback` (slm_lab/experiment/
callbacks.py; trackers.Trackers holds TensorBoard, MLflow and W&B, so a new tracker is one
more `Tracker` there).
"""

from __future__ import annotations

import math
from collections.abc import Sequence


class Callback:
    """What a `Loop` calls at its events; each hook does nothing unless a subclass overrides it
    (Stable-Baselines3's `BaseCallback` style). Callbacks are called in the order given."""

    def on_start(self, loop: Loop) -> None:
        """After the env reset, before the first step."""

    def on_step(self, loop: Loop) -> bool | None:
        """After each step, its update and its checkpoints; False stops the loop."""

    def on_log(self, loop: Loop, row: dict) -> None:
        """At a log checkpoint, with the train row it added to the agent's metrics."""

    def on_checkpoint(self, loop: Loop) -> None:
        """At an eval checkpoint (an eval row, the files of the run)."""

    def on_end(self, loop: Loop) -> None:
        """Once the stepping is over: after the last checkpoints, or when a callback stopped it."""


class Loop:
    """The book's control loop (Algorithm 1.1), batched over `env.num_envs`.

    `learn`: the agent updates after each step, and the loop ends at the env's frame budget
    (`env.done`); otherwise it only acts, until a callback stops it. With checkpoint frequencies
    (frames), a log checkpoint adds a train row every `log_frequency` frames and an eval
    checkpoint comes every `eval_frequency`; the last frame is always logged and checkpointed
    unless a callback stopped the loop. `checkpoint_frame`: the frame of the last eval
    checkpoint so far (a resumed run's).
    """

    def __init__(self, agent, env, callbacks: Sequence[Callback] = (), learn: bool = True,
                 log_frequency: int | None = None, eval_frequency: int | None = None, checkpoint_frame: int = -1):
        self.agent, self.env, self.callbacks, self.learn = agent, env, list(callbacks), learn
        self.log_frequency, self.eval_frequency = log_frequency, eval_frequency
        self.checkpoint_frame = checkpoint_frame
        # the last step's (state, action, reward, final_obs, terminated, truncated), as the agent learns from it
        self.transition: tuple | None = None
        self.stopped = False  # a callback stopped the loop

    def run(self, seed: int | None = None) -> None:
        """Reset the env (`seed`: re-seed it, as a resumed run does) and step until the end."""
        env, agent, clock = self.env, self.agent, self.env.clock
        next_log, next_eval = (_next_multiple(clock.frame, f) for f in (self.log_frequency, self.eval_frequency))
        state = env.reset(seed=seed)
        self._call("on_start")
        while not (self.learn and env.done):
            action = agent.act(state)
            next_state, reward, terminated, truncated, info = env.step(action)
            self.transition = (state, action, reward, info["final_obs"], terminated, truncated)
            if self.learn:
                agent.update(*self.transition)
            state = next_state
            if clock.frame >= next_log:
                next_log += self.log_frequency
                self.log_checkpoint()
            if clock.frame >= next_eval:
                next_eval += self.eval_frequency
                self.eval_checkpoint()
            if False in [cb.on_step(self) for cb in self.callbacks]:  # every callback sees every step
                self.stopped = True
                break
        if not self.stopped:
            self._last_checkpoints()
        self._call("on_end")

    def log_checkpoint(self) -> None:
        row = self.agent.metrics.add_row("train")
        self._call("on_log", row)

    def eval_checkpoint(self) -> None:
        self._call("on_checkpoint")
        self.checkpoint_frame = self.env.clock.frame

    def _last_checkpoints(self) -> None:
        """The last frame is always logged and checkpointed, where the loop has checkpoints."""
        frame = self.env.clock.frame
        train_rows = self.agent.metrics.rows["train"] if self.log_frequency else None
        if self.log_frequency and (not train_rows or train_rows[-1]["frame"] != frame):
            self.log_checkpoint()
        if self.eval_frequency and self.checkpoint_frame != frame:
            self.eval_checkpoint()

    def _call(self, hook: str, *args) -> None:
        for cb in self.callbacks:
            getattr(cb, hook)(self, *args)


def _next_multiple(frame: int, frequency: int | None) -> float:
    """The first checkpoint frame after `frame` on the grid frequency, 2·frequency, ... (never
    without a frequency)."""
    return (frame // frequency + 1) * frequency if frequency else math.inf
