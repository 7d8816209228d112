"""Frame-once replay (memory/frames.py): batches bit-identical to whole-stack storage, ~1 frame a transition."""

from types import SimpleNamespace

import gymnasium as gym
import numpy as np
import pytest
import torch

from slm_lab.agent.memory.frames import FrameStore, SideFrames
from slm_lab.agent.memory.prioritized import PrioritizedReplay
from slm_lab.agent.memory.replay import Replay
from slm_lab.env import make_env
from slm_lab.env.clock import Clock
from slm_lab.lib.error import LabError
from slm_lab.spec.sections import EnvSpec



class RandomFrames(gym.Env):
    """Random frames every step (uint8 images or float vectors); episodes end at random, often
    after one step, terminated or truncated."""

    action_space = gym.spaces.Discrete(2)
    shape, dtype, p_end = (7, 6), np.uint8, 0.15

    def __init__(self, render_mode=None):
        self.observation_space = gym.spaces.Box(0, 255, self.shape, self.dtype)

    def _frame(self):
        if self.dtype == np.uint8:
            return self.np_random.integers(0, 256, self.shape, dtype=np.uint8)
        return self.np_random.standard_normal(self.shape).astype(self.dtype)

    def reset(self, seed=None, options=None):
        super().reset(seed=seed)
        return self._frame(), {}

    def step(self, action):
        end = self.np_random.random() < self.p_end
        terminated = end and self.np_random.random() < 0.5
        return self._frame(), 1.0, terminated, end and not terminated, {}


class RandomVectors(RandomFrames):
    shape, dtype = (3,), np.float32


class RandomFramesOftenDone(RandomFrames):
    p_end = 0.8


class FullReplay:
    """The straightforward reference: a copy of every state and next state."""

    def __init__(self, rows):
        self.rows, self.head, self.size = rows, 0, 0
        self.states = self.next_states = None

    def update(self, state, next_state):
        if self.states is None:
            self.states = np.zeros((self.rows, *state.shape), np.float32)
            self.next_states = np.zeros_like(self.states)
        self.states[self.head], self.next_states[self.head] = state, next_state
        self.head, self.size = (self.head + 1) % self.rows, min(self.size + 1, self.rows)

    def gather(self, idxs):
        t, e = np.divmod(idxs, self.states.shape[1])
        return self.states[t, e], self.next_states[t, e]


def lab_env(cls=RandomFrames, num_envs=3, frame_op="concat", k=4, **kw):
    name = f"{__name__}:{cls.__name__}"
    return make_env(EnvSpec(name=name, num_envs=num_envs, frame_op=frame_op, frame_op_len=k,
                            max_frame=10**9, **kw), seed=0)


def memory(env, cls=Replay, max_size=30, **kw):
    kw.setdefault("batch_size", 16)
    return cls(cls.Spec(name=cls.__name__, max_size=max_size, **kw), env)


def run(env, memories, steps, seed=0, reset_at=()):
    """The Session's loop: memories get (state, action, reward, final_obs, terminated, truncated)."""
    rng = np.random.default_rng(seed)
    state = env.reset()
    for i in range(steps):
        if i in reset_at:  # a reset mid-episode, as a resumed run does
            state = env.reset()
        action = rng.integers(2, size=env.num_envs)
        next_state, reward, terminated, truncated, info = env.step(action)
        for mem in memories:
            if isinstance(mem, FullReplay):
                mem.update(state, info["final_obs"])
            else:
                mem.update(state, action, reward, info["final_obs"], terminated, truncated)
        state = next_state
        yield i


def assert_same_batch(a: dict, b: dict):
    assert a.keys() == b.keys()
    for k in a:
        assert a[k].dtype == b[k].dtype and torch.equal(a[k], b[k]), k


@pytest.mark.parametrize("cls, frame_op, k", [(RandomFrames, "concat", 4), (RandomFrames, "stack", 2),
                                              (RandomVectors, "concat", 3), (RandomVectors, "stack", 4),
                                              (RandomFramesOftenDone, "concat", 4)])
def test_frame_once_batches_equal_whole_states_and_the_reference(cls, frame_op, k):
    """Episode ends (terminated and truncated, one-step episodes), the ring's wrap-around (10 or 80
    rows, 200 steps), 3 envs: every stored transition, at every step, matches bit for bit."""
    env = lab_env(cls, frame_op=frame_op, k=k)
    rows = 80 if cls is RandomFramesOftenDone else 10  # 80 rows: ~190 live final frames
    frames, states = memory(env, max_size=3 * rows), memory(env, max_size=3 * rows, frame_once=False)
    ref = FullReplay(rows)
    assert frames.frame_store is None and frames.frame_op_len == k and states.frame_op_len is None
    for _ in run(env, [frames, states, ref], 200):
        idxs = np.arange(frames.size * env.num_envs)
        batch = frames._gather(idxs)
        assert_same_batch(batch, states._gather(idxs))
        ref_states, ref_next = ref.gather(idxs)
        assert np.array_equal(batch["states"].numpy(), ref_states)
        assert np.array_equal(batch["next_states"].numpy(), ref_next)
    assert "states" not in frames.buffers and frames.buffers.keys() < states.buffers.keys()
    assert frames.frame_store.steps == 200 and frames.head == states.head
    if cls is RandomFramesOftenDone:  # more live final frames than the side store started with
        assert frames.frame_store.side.capacity > 64


@pytest.mark.parametrize("cls", [Replay, PrioritizedReplay])
@pytest.mark.parametrize("use_cer", [False, True])
def test_sampling_matches_whole_state_storage(cls, use_cer):
    env = lab_env(num_envs=2)
    frames, states = memory(env, cls, max_size=40, use_cer=use_cer), memory(env, cls, max_size=40, use_cer=use_cer,
                                                                             frame_once=False)
    for i in run(env, [frames, states], 120):
        if i % 7 == 6:
            for mem in (frames, states):
                np.random.seed(i)
                mem._batch = mem.sample()
                if cls is PrioritizedReplay:
                    mem.update_priorities(np.random.default_rng(i).random(mem.batch_size))
            assert_same_batch(frames._batch, states._batch)
            assert np.array_equal(frames.batch_idxs, states.batch_idxs)


def test_reset_mid_episode_keeps_the_true_successor():
    """Env.reset() while episodes run (a resumed run): the stored transition before it keeps its
    real next state (whole-state storage would give it the reset state instead)."""
    env = lab_env(num_envs=2)
    frames, ref = memory(env, max_size=40), FullReplay(20)
    for _ in run(env, [frames, ref], 60, reset_at=(5, 6, 23, 41)):
        idxs = np.arange(frames.size * env.num_envs)
        batch = frames._gather(idxs)
        ref_states, ref_next = ref.gather(idxs)
        assert np.array_equal(batch["states"].numpy(), ref_states)
        assert np.array_equal(batch["next_states"].numpy(), ref_next)


def test_state_dict_round_trip_then_continue(tmp_path):
    env = lab_env(num_envs=2)
    frames, ref = memory(env, cls=PrioritizedReplay), FullReplay(15)
    memories = [frames, ref]
    steps = run(env, memories, 100)
    for _ in range(37):
        next(steps)
    path = tmp_path / "memory.pt"
    torch.save(frames.state_dict(), path)
    other = memory(env, cls=PrioritizedReplay)
    other.load_state_dict(torch.load(path, weights_only=True))
    idxs = np.arange(frames.size * env.num_envs)
    assert_same_batch(other._gather(idxs), frames._gather(idxs))
    memories.append(other)  # the loaded memory goes on from where the saved one was
    for _ in steps:
        pass
    batch, ref_states = other._gather(idxs), ref.gather(idxs)
    assert_same_batch(batch, frames._gather(idxs))
    assert np.array_equal(batch["states"].numpy(), ref_states[0])
    assert np.array_equal(batch["next_states"].numpy(), ref_states[1])
    with pytest.raises(LabError, match="frame_once"):
        memory(env, frame_once=False).load_state_dict(frames.state_dict())


def fake_env(num_envs, obs_shape=(4, 84, 84), k=4, obs_norm=None):
    space = gym.spaces.Box(0, 255, obs_shape, np.uint8)
    return SimpleNamespace(num_envs=num_envs, observation_space=space, frame_op_len=k, obs_norm=obs_norm,
                           clock=Clock(10**6, num_envs), max_frame=10**6)


def test_bytes_per_transition_is_about_one_frame():
    """84×84×4 uint8 Atari states: one 84·84-byte frame a transition, plus a few dozen bytes
    (action, reward, flags, history, side pointer, the k-1 extra ring rows, the side store)."""
    num_envs, max_size = 8, 100_000
    per_transition = {}
    for frame_once in (None, False):
        mem = memory(fake_env(num_envs), max_size=max_size, frame_once=frame_once)
        state = np.broadcast_to(np.arange(84 * 84, dtype=np.uint8).reshape(1, 1, 84, 84), (num_envs, 4, 84, 84))
        next_state = state.copy()
        mem.update(state, np.zeros(num_envs, np.int64), np.zeros(num_envs, np.float32), next_state,
                   np.zeros(num_envs, bool), np.zeros(num_envs, bool))
        per_transition[frame_once] = mem.nbytes / mem.max_size
    frame = 84 * 84
    assert frame < per_transition[None] < frame + 40, per_transition  # 7056 + ~31 bytes
    assert per_transition[False] > 2 * 4 * frame  # whole states and final states, 8 frames


def test_frame_once_default_and_errors():
    assert memory(fake_env(2)).frame_op_len == 4
    assert memory(fake_env(2, k=None)).frame_op_len is None  # no FrameStack: whole states
    assert memory(fake_env(2, obs_norm=object())).frame_op_len is None  # normalised stacks
    with pytest.raises(LabError, match="frame_once: true needs"):
        memory(fake_env(2, k=None), frame_once=True)
    mem = memory(fake_env(1, obs_shape=(3, 2), k=3))
    z = np.zeros(1, np.float32)
    f = np.zeros(1, bool)
    state = np.array([[[1, 1], [1, 1], [1, 1]]], np.uint8)
    with pytest.raises(LabError, match="not its state shifted"):
        mem.update(state, np.zeros(1, np.int64), z, np.full_like(state, 2), f, f)
    mem.update(state, np.zeros(1, np.int64), z, np.array([[[1, 1], [1, 1], [2, 2]]], np.uint8), f, f)
    with pytest.raises(LabError, match="neither continues"):  # a mid-episode stack out of nowhere
        mem.update(np.array([[[5, 5], [6, 6], [7, 7]]], np.uint8), np.zeros(1, np.int64), z,
                   np.array([[[6, 6], [7, 7], [8, 8]]], np.uint8), f, f)


def test_side_frames_grow_and_keep_live_frames():
    side = SideFrames(frame_size=1, dtype=np.int64, capacity=2)
    idxs = [side.push(np.array([[i]]), owner=i, oldest_live=0)[0] for i in range(5)]  # all live: grows
    assert side.capacity == 8 and side.get(np.array(idxs)).ravel().tolist() == [0, 1, 2, 3, 4]
    side.push(np.arange(4).reshape(4, 1) + 10, owner=9, oldest_live=5)  # owners 0-4 dead: reused in place
    assert side.capacity == 8 and side.get(np.arange(5, 9)).ravel().tolist() == [10, 11, 12, 13]


def test_gather_shapes_for_atari_states():
    """A batch of 32 from an 84×84 store with one-step episodes (every next frame a side frame)."""
    store = FrameStore(rows=50, num_envs=2, k=4, obs_shape=(4, 84, 84), dtype=np.uint8)
    rng = np.random.default_rng(0)
    for _ in range(60):
        frame = rng.integers(0, 256, (2, 1, 84, 84), dtype=np.uint8)
        store.write(np.repeat(frame, 4, axis=1), np.concatenate([np.repeat(frame, 3, axis=1), frame], 1),
                    np.ones(2, bool))
    states, next_states = store.gather(rng.integers(50, size=32), rng.integers(2, size=32))
    assert states.shape == next_states.shape == (32, 4, 84, 84)
    assert (states == states[:, :1]).all()  # one-step episodes: each state repeats its only frame


class ZeroPadStacks:
    """Stacks as ale-py's vector env makes them: a new episode's stack is zeros, then its first
    frame; each step shifts one frame in. Frames are never all zero, so the padding is unambiguous."""

    def __init__(self, num_envs, k, frame_size, seed=0):
        self.rng, self.k, self.frame_size = np.random.default_rng(seed), k, frame_size
        self.stacks = np.zeros((num_envs, k, frame_size), np.uint8)
        self.stacks[:, -1] = self._frames(num_envs)

    def _frames(self, n):
        return self.rng.integers(1, 256, (n, self.frame_size), dtype=np.uint8)

    def step(self):
        """(state, final next state, done) of one vector step; the stacks move on to the reset ones."""
        state = self.stacks.copy()
        final = np.concatenate([state[:, 1:], self._frames(len(state))[:, None]], axis=1)
        done = self.rng.random(len(state)) < 0.3
        self.stacks = final.copy()
        self.stacks[done] = 0
        self.stacks[done, -1] = self._frames(int(done.sum()))
        return state, final, done


def test_zero_padded_starts_rebuild_bit_identically():
    """ale-py's zero-padded episode starts are stored once a frame and rebuilt with their zeros."""
    k, size, rows = 4, 5, 40
    store, source = FrameStore(rows, 2, k, (k * size,), np.uint8), ZeroPadStacks(2, k, size)
    states, nexts = [], []
    for _ in range(60):  # past the ring's wrap-around
        state, final, done = source.step()
        store.write(state.reshape(2, -1), final.reshape(2, -1), done)
        states.append(state.reshape(2, -1))
        nexts.append(final.reshape(2, -1))
    assert store.zero_pad is True
    t, e = np.divmod(np.arange(rows * 2), 2)
    got_states, got_nexts = store.gather(t, e)
    absolute = 60 - 1 - (60 - 1 - t) % rows
    np.testing.assert_array_equal(got_states, np.stack(states)[absolute, e])
    np.testing.assert_array_equal(got_nexts, np.stack(nexts)[absolute, e])


def test_a_store_refuses_a_second_kind_of_padding():
    k, size = 4, 3
    store = FrameStore(10, 1, k, (k * size,), np.uint8)
    zero_start = np.zeros((1, k, size), np.uint8)
    zero_start[0, -1] = 7
    shifted = np.concatenate([zero_start[:, 1:], np.full((1, 1, size), 8, np.uint8)], axis=1)
    store.write(zero_start.reshape(1, -1), shifted.reshape(1, -1), np.array([True]))
    repeat_start = np.full((1, k, size), 9, np.uint8)
    nxt = np.concatenate([repeat_start[:, 1:], np.full((1, 1, size), 5, np.uint8)], axis=1)
    with pytest.raises(LabError, match="the same in every episode"):
        store.write(repeat_start.reshape(1, -1), nxt.reshape(1, -1), np.array([False]))
