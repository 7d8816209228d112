from types import SimpleNamespace

import numpy as np
import pytest
from gymnasium import spaces

from slm_lab.agent.memory import MEMORIES, PLANNED_MEMORIES
from slm_lab.agent.memory.replay import Replay
from slm_lab.env.clock import Clock


def fake_env(num_envs=1, obs_dtype=np.float32, max_frame=1000):
    space = spaces.Box(0, 255, (2,), dtype=obs_dtype)
    return SimpleNamespace(num_envs=num_envs, observation_space=space, clock=Clock(max_frame, num_envs),
                           max_frame=max_frame)


def make(max_size=4, batch_size=2, num_envs=1, use_cer=False, cls=Replay, **kw):
    spec = cls.Spec(name=cls.__name__, max_size=max_size, batch_size=batch_size, use_cer=use_cer, **kw)
    return cls(spec, fake_env(num_envs))


def step(mem, t, num_envs=1, terminated=None, truncated=None, final=None):
    """Vector step t: state (t, env), next state (t + 1, env) unless `final` replaces it."""
    e = np.arange(num_envs)
    state = np.stack([np.full(num_envs, t), e], 1).astype(np.float32)
    next_state = np.stack([np.full(num_envs, t + 1), e], 1).astype(np.float32)
    if final is not None:
        next_state = final
    f = np.zeros(num_envs, bool)
    mem.update(state, e.copy(), np.full(num_envs, float(t), np.float32), next_state,
               f if terminated is None else terminated, f if truncated is None else truncated)


def test_registered():
    assert MEMORIES["Replay"] is Replay and "Replay" not in PLANNED_MEMORIES


def test_max_size_accepts_scientific_notation():
    assert Replay.Spec(name="Replay", max_size=1e4).max_size == 10000


def test_next_states_come_from_the_following_row_and_the_newest_buffer():
    mem = make(max_size=8)
    for t in range(3):
        step(mem, t)
    batch = mem._gather(np.arange(3))
    # the next state of row t is the state stored at row t + 1; the newest row's is latest_next
    assert batch["next_states"][:, 0].tolist() == [1.0, 2.0, 3.0]
    assert batch["rewards"].tolist() == [0.0, 1.0, 2.0]


def test_done_rows_give_the_final_observation():
    mem = make(max_size=8)
    step(mem, 0, truncated=np.array([True]), final=np.array([[7.0, 7.0]], np.float32))
    step(mem, 1)  # the reset state, then its successor
    batch = mem._gather(np.arange(2))
    assert batch["next_states"].tolist() == [[7.0, 7.0], [2.0, 0.0]]
    assert batch["truncateds"].tolist() == [True, False] and batch["dones"].tolist() == [True, False]


def test_ring_buffer_wraps_around():
    mem = make(max_size=3)
    for t in range(5):  # rows: t=3 overwrote row 0, t=4 row 1; t=2 stays in row 2
        step(mem, t)
    assert mem.size == 3 and mem.head == 2
    assert mem.buffers["states"][:, 0, 0].tolist() == [3.0, 4.0, 2.0]
    batch = mem._gather(np.arange(3))
    # row 2 (t=2) is followed by row 0 (t=3) across the wrap; row 1 (t=4) is the newest
    assert batch["next_states"][:, 0].tolist() == [4.0, 5.0, 3.0]


def test_vector_envs_interleave_by_env():
    mem = make(max_size=8, num_envs=2)
    for t in range(2):
        step(mem, t, num_envs=2)
    assert mem.max_size == 8 and mem.rows == 4
    batch = mem._gather(np.arange(4))  # flat index = row * num_envs + env
    assert batch["states"].tolist() == [[0, 0], [0, 1], [1, 0], [1, 1]]
    assert batch["next_states"].tolist() == [[1, 0], [1, 1], [2, 0], [2, 1]]


def test_cer_includes_the_latest_transitions():
    np.random.seed(0)
    mem = make(max_size=100, batch_size=4, num_envs=2, use_cer=True)
    for t in range(20):
        step(mem, t, num_envs=2)
    batch = mem.sample()
    # 40 new transitions since no sample yet: the batch ends with the 4 newest, in order
    assert batch["states"][-4:].tolist() == [[18, 0], [18, 1], [19, 0], [19, 1]]
    step(mem, 20, num_envs=2)
    assert mem.sample()["states"][-2:].tolist() == [[20, 0], [20, 1]]


def test_the_replay_counts_every_transition_it_stored_in_frames():
    mem = make(max_size=4, num_envs=2)
    assert Replay.unit == "frame" and mem.count == 0
    for t in range(5):
        step(mem, t, num_envs=2)
    assert mem.count == 10 and mem.size == 2  # sampling and the ring's wrap-around do not lower it
    mem.sample()
    assert mem.count == 10


def test_state_dtype():
    mem = make(state_dtype="float16")
    step(mem, 0)
    assert mem.buffers["states"].dtype == np.float16
    image_mem = Replay(Replay.Spec(name="Replay"), fake_env(obs_dtype=np.uint8))
    assert image_mem.state_dtype == np.uint8


def test_state_dict_round_trip():
    mem = make(max_size=8)
    for t in range(3):
        step(mem, t)
    other = make(max_size=8)
    other.load_state_dict(mem.state_dict())
    assert other.head == 3 and other.seen_size == 3
    assert other._gather(np.arange(3))["next_states"].tolist() == mem._gather(np.arange(3))["next_states"].tolist()


def test_a_restored_replay_ends_its_unfinished_episodes_at_the_newest_row():
    mem = make(max_size=8, num_envs=2)
    step(mem, 0, num_envs=2)
    step(mem, 1, num_envs=2, terminated=np.array([True, False]), final=np.array([[9, 0], [2, 1]], np.float32))
    other = make(max_size=8, num_envs=2)
    other.load_state_dict(mem.state_dict())
    reset = np.array([[50, 0], [50, 1]], np.float32)  # the resumed run's first states: a new episode each
    other.update(reset, np.arange(2), np.zeros(2, np.float32), reset + 1, np.zeros(2, bool), np.zeros(2, bool))
    row1 = other._gather(np.array([2, 3]))  # row 1, envs 0 and 1
    # env 0 had terminated: unchanged; env 1's episode was cut by the stop: truncated, its saved
    # next state (2, 1) kept instead of the reset state (50, 1)
    assert row1["terminateds"].tolist() == [True, False] and row1["truncateds"].tolist() == [False, True]
    assert row1["next_states"].tolist() == [[9.0, 0.0], [2.0, 1.0]]


@pytest.mark.parametrize("batch_size", [1, 64])
def test_sample_shapes(batch_size):
    mem = make(max_size=50, batch_size=batch_size, num_envs=4)
    for t in range(10):
        step(mem, t, num_envs=4)
    batch = mem.sample()
    assert batch["states"].shape == (batch_size, 2) and batch["actions"].shape == (batch_size,)
    assert batch["states"][:, 0].max() <= 9


@pytest.mark.parametrize("use_cer", [False, True])
@pytest.mark.parametrize("gather_floats", [1 << 22, 8])  # one gather; a chunk of 2 batches (2 × 2 × 2 floats)
def test_sample_batches_are_the_batches_of_successive_samples(monkeypatch, use_cer, gather_floats):
    monkeypatch.setattr("slm_lab.agent.memory.replay.GATHER_FLOATS", gather_floats)

    def filled():
        mem = make(max_size=16, batch_size=2, use_cer=use_cer)
        for t in range(10):
            step(mem, t)
        return mem

    one_by_one, batched = filled(), filled()
    np.random.seed(3)
    expected = [one_by_one.sample() for _ in range(5)]
    np.random.seed(3)
    got = list(batched.sample_batches(5))
    for e, g in zip(expected, got, strict=True):
        assert {k: v.tolist() for k, v in g.items()} == {k: v.tolist() for k, v in e.items()}
    if use_cer:  # the newest transition (t = 9) ends the first batch only
        assert got[0]["rewards"][-1] == 9.0 and batched.last_sample_seen == batched.seen_size
