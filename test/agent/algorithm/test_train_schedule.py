"""TrainSchedule: when each algorithm trains, in its memory's unit, against hand-counted steps."""

from types import SimpleNamespace

import numpy as np
import pytest

from slm_lab.agent.algorithm.train_schedule import TrainSchedule
from slm_lab.agent.memory.onpolicy import OnPolicyBatchReplay, OnPolicyReplay

from test.agent.algorithm.learning import cartpole_spec, make_agent
from test.agent.memory.test_replay import make as make_replay
from test.agent.memory.test_replay import step as replay_step


def test_frames_fall_on_the_multiples_of_every_after_start():
    mem = make_replay(max_size=100, num_envs=2)
    sched = TrainSchedule.of(mem, every=4, start=5)
    due = []
    for t in range(6):
        replay_step(mem, t, num_envs=2)
        due.append(sched.due(mem))
    # seen = 2, 4, 6, 8, 10, 12: multiples of 4 passed at 4, 8, 12; seen > 5 only from 6
    assert due == [False, False, False, True, False, True]


def test_frames_keep_the_grid_when_num_envs_does_not_divide_every():
    mem = make_replay(max_size=100, num_envs=4)
    sched = TrainSchedule.of(mem, every=6, start=0)
    due_at = []
    for t in range(9):
        replay_step(mem, t, num_envs=4)
        if sched.due(mem):
            due_at.append(mem.count)
    assert due_at == [8, 12, 20, 24, 32, 36]  # the multiples 6, 12, 18, ... each passed once


def test_frame_start_defaults_to_the_batch_size_and_every_to_at_least_one():
    mem = make_replay(max_size=100, batch_size=3)
    sched = TrainSchedule.of(mem, every=0)
    assert (sched.unit, sched.every, sched.start) == ("frame", 1, 3)
    due = []
    for t in range(4):
        replay_step(mem, t)
        due.append(sched.due(mem))
    assert due == [False, False, False, True]


def on_policy_step(memory, done):
    n = memory.num_envs
    zeros = np.zeros((n, 2), np.float32)
    memory.update(zeros, np.zeros(n, np.int64), np.zeros(n, np.float32), zeros, np.asarray(done), np.zeros(n, bool))


def test_steps_and_episodes_count_since_the_last_sample():
    steps = OnPolicyBatchReplay(OnPolicyBatchReplay.Spec(name="OnPolicyBatchReplay"), SimpleNamespace(num_envs=2))
    sched = TrainSchedule.of(steps, every=3, start=99)
    assert (sched.unit, sched.start) == ("step", 0)  # start is for replays only
    due = []
    for _ in range(2):
        for _ in range(3):
            on_policy_step(steps, [False, False])
            due.append(sched.due(steps))
        steps.sample()
    assert due == [False, False, True] * 2
    episodes = OnPolicyReplay(OnPolicyReplay.Spec(name="OnPolicyReplay"), SimpleNamespace(num_envs=2))
    sched = TrainSchedule.of(episodes, every=3)
    due = []
    for done in ([True, False], [True, True], [False, False]):
        on_policy_step(episodes, done)
        due.append(sched.due(episodes))
    assert due == [False, True, True]  # 1, then 3 finished: due until a sample takes them
    episodes.sample()
    assert not sched.due(episodes)


@pytest.mark.parametrize("algorithm, memory, expected", [
    ({"name": "Reinforce", "training_frequency": 3}, {"name": "OnPolicyReplay"}, ("episode", 3, 0, 1, 1)),
    ({"name": "ActorCritic", "num_step_returns": 5, "training_frequency": 2}, {"name": "OnPolicyBatchReplay"},
     ("step", 5, 0, 1, 1)),
    ({"name": "ActorCritic", "num_step_returns": 5, "training_frequency": 2}, {"name": "OnPolicyReplay"},
     ("episode", 2, 0, 1, 1)),
    ({"name": "PPO", "time_horizon": 16, "training_frequency": 2}, {"name": "OnPolicyBatchReplay"},
     ("step", 16, 0, 1, 1)),
    ({"name": "DQN", "action_pdtype": "Argmax", "explore_var_spec": {"start_val": 0.1}, "training_frequency": 4,
      "training_start_step": 100, "training_iter": 3, "training_batch_iter": 2},
     {"name": "Replay", "batch_size": 8}, ("frame", 4, 100, 3, 2)),
    ({"name": "SoftActorCritic", "action_pdtype": "Categorical"}, {"name": "Replay", "batch_size": 8},
     ("frame", 1, 8, 2, 1)),  # training_iter None: one gradient step per frame of the 2 envs
])
def test_each_algorithm_builds_its_schedule_from_its_own_keys(algorithm, memory, expected):
    net = {"type": "MLPNet", "hid_layers": [4]}
    sched = make_agent(cartpole_spec(algorithm, net, memory, max_frame=100, num_envs=2)).algorithm.schedule
    assert (sched.unit, sched.every, sched.start, sched.iters, sched.batch_iters) == expected
