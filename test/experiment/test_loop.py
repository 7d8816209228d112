"""The loop of slm_lab/experiment/loop.py on a counting env: steps, checkpoint grid, callbacks."""

import numpy as np

from slm_lab.experiment.evaluate import Episodes
from slm_lab.experiment.loop import Callback, Loop


class Clock:
    def __init__(self, frame=0, num_envs=2):
        self.t, self.frame = frame // num_envs, frame


class CountingEnv:
    """Two sub-envs; sub-env 0's episode ends every 3rd step with return t, sub-env 1's never."""

    num_envs = 2

    def __init__(self, max_frame, frame=0):
        self.max_frame, self.clock = max_frame, Clock(frame)
        self.last_returns = np.full(2, np.nan)
        self.resets = []

    def reset(self, seed=None):
        self.resets.append(seed)
        return np.zeros(2)

    def step(self, action):
        self.clock.t += 1
        self.clock.frame += self.num_envs
        terminated = np.array([self.clock.t % 3 == 0, False])
        if terminated[0]:
            self.last_returns[0] = self.clock.t
        state = np.full(2, float(self.clock.t))
        return state, np.ones(2), terminated, np.zeros(2, dtype=bool), {"final_obs": state}

    @property
    def done(self):
        return self.clock.frame >= self.max_frame


class Metrics:
    def __init__(self, env):
        self.env, self.rows = env, {"train": []}

    def add_row(self, kind):
        row = {"frame": self.env.clock.frame}
        self.rows[kind].append(row)
        return row


class CountingAgent:
    def __init__(self, env):
        self.env, self.metrics, self.updates = env, Metrics(env), []

    def act(self, state):
        return state

    def update(self, state, action, reward, next_state, terminated, truncated):
        self.updates.append(self.env.clock.frame)


class Recorder(Callback):
    """Every event it sees, with the frame; `stop_at`: on_step says stop at that frame."""

    def __init__(self, events, name="r", stop_at=None):
        self.events, self.name, self.stop_at = events, name, stop_at

    def on_start(self, loop):
        self.events.append((self.name, "start", loop.env.clock.frame))

    def on_step(self, loop):
        if loop.env.clock.frame == self.stop_at:
            self.events.append((self.name, "stop", loop.env.clock.frame))
            return False
        return None

    def on_log(self, loop, row):
        self.events.append((self.name, "log", row["frame"]))

    def on_checkpoint(self, loop):
        self.events.append((self.name, "checkpoint", loop.env.clock.frame))

    def on_end(self, loop):
        self.events.append((self.name, "end", loop.env.clock.frame))


def run(max_frame, log_frequency, eval_frequency, frame=0, checkpoint_frame=-1, **recorder):
    env = CountingEnv(max_frame, frame)
    agent, events = CountingAgent(env), []
    Loop(agent, env, [Recorder(events, **recorder)], log_frequency=log_frequency, eval_frequency=eval_frequency,
         checkpoint_frame=checkpoint_frame).run(seed=frame or None)
    return [e[1:] for e in events], agent, env


def test_a_learning_loop_updates_every_step_to_the_budget_with_checkpoints_on_the_grid():
    events, agent, env = run(max_frame=20, log_frequency=4, eval_frequency=10)
    assert agent.updates == list(range(2, 21, 2)) and env.resets == [None]
    assert events == [("start", 0), ("log", 4), ("log", 8), ("checkpoint", 10), ("log", 12), ("log", 16),
                      ("log", 20), ("checkpoint", 20), ("end", 20)]  # the last frame is on the grid


def test_the_last_frame_is_always_logged_and_checkpointed_before_the_end():
    events, _, _ = run(max_frame=22, log_frequency=8, eval_frequency=20)
    assert events == [("start", 0), ("log", 8), ("log", 16), ("checkpoint", 20), ("log", 22),
                      ("checkpoint", 22), ("end", 22)]


def test_a_resumed_loop_keeps_the_grid_and_reseeds_the_env():
    events, agent, env = run(max_frame=20, log_frequency=4, eval_frequency=10, frame=10, checkpoint_frame=10)
    assert env.resets == [10] and agent.updates == [12, 14, 16, 18, 20]
    assert events == [("start", 10), ("log", 12), ("log", 16), ("log", 20), ("checkpoint", 20), ("end", 20)]


def test_a_resumed_loop_at_its_budget_takes_no_step_and_checkpoints_nothing_twice():
    env = CountingEnv(20, frame=20)
    agent, events = CountingAgent(env), []
    agent.metrics.rows["train"].append({"frame": 20})  # the resumed rows end at the checkpoint
    Loop(agent, env, [Recorder(events)], log_frequency=4, eval_frequency=10, checkpoint_frame=20).run()
    assert agent.updates == [] and [e[1:] for e in events] == [("start", 20), ("end", 20)]


def test_a_callback_that_stops_the_loop_skips_the_last_checkpoints_and_every_callback_sees_the_step():
    env = CountingEnv(100)
    agent, events = CountingAgent(env), []
    loop = Loop(agent, env, [Recorder(events, "a", stop_at=6), Recorder(events, "b")], log_frequency=4,
                eval_frequency=10)
    loop.run()
    assert loop.stopped and agent.updates == [2, 4, 6]
    assert events == [("a", "start", 0), ("b", "start", 0), ("a", "log", 4), ("b", "log", 4),
                      ("a", "stop", 6), ("a", "end", 6), ("b", "end", 6)]


def test_a_play_loop_only_acts_and_ignores_the_frame_budget_until_a_callback_stops_it():
    env = CountingEnv(max_frame=0)  # done from the start: a play loop does not look
    agent, play = CountingAgent(env), Episodes(2)
    Loop(agent, env, [play], learn=False).run()
    assert agent.updates == [] and agent.metrics.rows["train"] == []
    assert play.returns == [3.0, 6.0] and env.clock.t == 6  # sub-env 0 ends every 3rd step
