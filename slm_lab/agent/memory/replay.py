"""Experience replay (Lin 1992; Mnih et al. 2015; book ch. 4.3): a preallocated numpy ring buffer.

Transitions are laid out (time, env): one vector step fills one time row for every env, so the
next state of (t, e) is the state of (t + 1, e) and is not stored twice. Only where an episode
ended (done) is the successor different — the true final observation, which the env gives in
info["final_obs"] — and only those rows are written into `final_states`. That array is made with
np.zeros, whose pages the OS maps lazily, so for image states only the done rows cost memory.
The successor of the newest row is kept in `latest_next` until the next step arrives.

Frame-stacked states (the env's FrameStack, e.g. Atari's 4 × 84 × 84 uint8) are stored frame
once (frames.py): each frame once, not k times plus final stacks, the stacks rebuilt at sampling
time, bit-identical. That is the default wherever the env says it stacks frames
(`env.frame_op_len`) and does not normalise states; `frame_once: false` turns it off.

The replay counts transitions (`unit` "frame", `count` = transitions stored since the start, a
vector step adds num_envs), as the original lab did; the algorithm's TrainSchedule turns that
count into training.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Literal

import numpy as np
import torch
from pydantic import Field, field_validator

from slm_lab.agent.memory.base import Memory, MemorySpec
from slm_lab.agent.memory.frames import FrameStore
from slm_lab.lib.error import LabError
from slm_lab.lib.logger import get_logger

logger = get_logger(__name__)

COUNTERS = ("head", "size", "seen_size", "last_sample_seen")
GATHER_FLOATS = 1 << 22  # states per gather of sample_batches, in floats: 16 MiB (4 Atari batches of 32)
STATE_DTYPES = {"float32": np.float32, "float16": np.float16, "uint8": np.uint8}


class Replay(Memory):
    """Uniform replay; with `use_cer` (Combined Experience Replay, Zhang & Sutton 2017) each batch
    ends with the transitions added since the previous batch (at most batch_size of them)."""

    class Spec(MemorySpec):
        batch_size: int = Field(32, ge=1)
        max_size: int = Field(10000, ge=1)
        use_cer: bool = False
        # None: uint8 for uint8 observations (images), else float32
        state_dtype: Literal["float32", "float16", "uint8"] | None = None
        # None: frame once where the env stacks frames (env.frame_op_len) unnormalised
        frame_once: bool | None = None

        @field_validator("max_size", mode="before")
        @classmethod
        def _int_size(cls, v):
            """The original files write sizes like 1e6."""
            return int(v) if isinstance(v, float) and v.is_integer() else v

    unit = "frame"

    def __init__(self, memory_spec: Spec, env):
        super().__init__(memory_spec, env)
        self.batch_size = memory_spec.batch_size
        self.use_cer = memory_spec.use_cer
        self.rows = max(1, memory_spec.max_size // self.num_envs)  # time rows of the ring
        self.max_size = self.rows * self.num_envs
        self.state_dtype = self._state_dtype(memory_spec.state_dtype, env)
        self.frame_op_len = self._frame_op_len(memory_spec.frame_once, env)  # None: whole states
        self.buffers: dict[str, np.ndarray] | None = None  # made on the first update
        self.frame_store: FrameStore | None = None  # states, in frame-once layout
        self.head = 0  # next time row to write
        self.size = 0  # filled time rows
        self.seen_size = 0  # transitions seen since the start
        self.last_sample_seen = 0  # seen_size at the last sample (CER)
        self.batch_idxs: np.ndarray | None = None  # flat row*num_envs + env of the last sample

    @staticmethod
    def _state_dtype(name: str | None, env) -> np.dtype:
        if name is not None:
            return STATE_DTYPES[name]
        return np.uint8 if getattr(env.observation_space, "dtype", None) == np.uint8 else np.float32

    @staticmethod
    def _frame_op_len(frame_once: bool | None, env) -> int | None:
        """k where states are k-frame stacks to store frame once, else None."""
        k = getattr(env, "frame_op_len", None)
        shape = getattr(env.observation_space, "shape", None) or ()
        normalized = getattr(env, "obs_norm", None) is not None
        possible = k is not None and k >= 2 and len(shape) >= 1 and shape[0] % k == 0 and not normalized
        if frame_once and not possible:
            raise LabError(f"memory frame_once: true needs an env that stacks frames (frame_op_len ≥ 2, "
                           f"got {k}) without normalize_state (got {normalized})")
        return k if possible and frame_once is not False else None

    def _allocate(self, state: np.ndarray, action: np.ndarray) -> dict[str, np.ndarray]:
        n, e, obs = self.rows, self.num_envs, state.shape[1:]
        action_dtype = np.int64 if np.issubdtype(action.dtype, np.integer) else np.float32
        buffers = {"actions": np.zeros((n, e, *action.shape[1:]), action_dtype),
                   "rewards": np.zeros((n, e), np.float32),
                   "terminateds": np.zeros((n, e), bool), "truncateds": np.zeros((n, e), bool)}
        if self.frame_op_len:
            self.frame_store = FrameStore(n, e, self.frame_op_len, obs, self.state_dtype)
            per = (self.frame_store.nbytes + sum(b.nbytes for b in buffers.values())) / self.max_size
            logger.info(f"{type(self).__name__}: {self.frame_op_len}-frame stacks stored frame once, "
                        f"{per:.0f} bytes a transition ({self.max_size} transitions)")
            return buffers
        return {"states": np.zeros((n, e, *obs), self.state_dtype),
                "final_states": np.zeros((n, e, *obs), self.state_dtype), **buffers}

    def update(self, state, action, reward, next_state, terminated, truncated) -> None:
        """Store one vector step: O(num_envs) copies, plus the final observations of done envs."""
        action = np.asarray(action)
        if self.buffers is None:
            self.buffers = self._allocate(state, action)
            if self.frame_store is None:
                self.latest_next = np.zeros_like(self.buffers["states"][0])
        b, t = self.buffers, self.head
        done = terminated | truncated
        if self.frame_store is not None:
            self.frame_store.write(state, next_state, done)
        else:
            b["states"][t] = state
            if done.any():
                b["final_states"][t, done] = next_state[done]
            self.latest_next[:] = next_state
        b["actions"][t] = action.reshape(b["actions"].shape[1:])
        b["rewards"][t] = reward
        b["terminateds"][t] = terminated
        b["truncateds"][t] = truncated
        self.head = (t + 1) % self.rows
        self.size = min(self.size + 1, self.rows)
        self.seen_size += self.num_envs

    @property
    def count(self) -> int:
        return self.seen_size

    @property
    def nbytes(self) -> int:
        if self.buffers is None:
            return 0
        store = self.frame_store.nbytes if self.frame_store is not None else self.latest_next.nbytes
        return store + sum(b.nbytes for b in self.buffers.values())

    @property
    def layout(self) -> str:
        """How states are stored: "frames" (frame once) or "states" (whole); checkpoints record it."""
        return "frames" if self.frame_op_len else "states"

    def state_dict(self) -> dict:
        """Counters and buffers (as tensors, so a checkpoint loads with weights_only)."""
        counters = {k: getattr(self, k) for k in COUNTERS}
        layout = self.layout
        if self.buffers is None:
            return {"counters": counters, "layout": layout, "buffers": None}
        if self.frame_store is not None:
            arrays, frames = self.buffers, self.frame_store.state_dict()
        else:
            arrays, frames = {**self.buffers, "latest_next": self.latest_next}, None
        return {"counters": counters, "layout": layout, "frames": frames,
                "buffers": {k: torch.from_numpy(v) for k, v in arrays.items()}}

    def load_state_dict(self, state: dict) -> None:
        layout = self.layout
        if state.get("layout", "states") != layout:
            raise LabError(f"the saved replay memory stores {state.get('layout', 'states')}, this one {layout} "
                           "(memory frame_once): resume with the spec the checkpoint was made with")
        for k, v in state["counters"].items():
            setattr(self, k, v)
        if state["buffers"] is not None:
            self.buffers = {k: v.numpy() for k, v in state["buffers"].items()}
            if layout == "frames":
                frames = state["frames"]
                self.frame_store = FrameStore(self.rows, self.num_envs, self.frame_op_len,
                                              tuple(frames["obs_shape"]), self.state_dtype)
                self.frame_store.load_state_dict(frames)
            else:
                self.latest_next = self.buffers.pop("latest_next")
                self._end_saved_episodes()

    def _end_saved_episodes(self) -> None:
        """A resumed run resets its envs, so the episodes the newest saved row leaves unfinished
        end there: truncated, with the saved next states as their final states (else that row's
        next states would become the resumed run's first states). The frames layout keeps them
        as side frames itself (FrameStore.write)."""
        if self.size == 0:
            return
        b, t = self.buffers, (self.head - 1) % self.rows
        cut = ~(b["terminateds"][t] | b["truncateds"][t])
        b["final_states"][t, cut] = self.latest_next[cut]
        b["truncateds"][t, cut] = True

    def sample_idxs(self, batch_size: int) -> np.ndarray:
        """Uniform flat indices (time row * num_envs + env) over the filled rows."""
        return np.random.randint(self.size * self.num_envs, size=batch_size)

    def _apply_cer(self, idxs: np.ndarray) -> np.ndarray:
        """Put the transitions added since the last sample at the end of the batch."""
        num_new = min(self.seen_size - self.last_sample_seen, len(idxs), self.size * self.num_envs)
        self.last_sample_seen = self.seen_size
        if num_new > 0:
            newest = ((self.head - 1) % self.rows) * self.num_envs + self.num_envs - 1
            idxs[-num_new:] = (newest - np.arange(num_new)[::-1]) % self.max_size
        return idxs

    def sample(self) -> dict[str, torch.Tensor]:
        """A batch of batch_size transitions as tensors (states float32)."""
        return next(self.sample_batches(1))

    def sample_batches(self, n: int) -> Iterator[dict[str, torch.Tensor]]:
        """n batches, the ones n calls of sample() would draw, gathered a chunk at a time.

        Nothing is stored while an algorithm trains on them, so drawing every index first is
        the same draw (the same RNG stream); one gather of many rows costs a fraction of many
        small ones (in a DQN run on CartPole, 9 µs an update instead of 142 µs).
        """
        bs = self.batch_size
        shape = self.frame_store.obs_shape if self.frame_store is not None else self.buffers["states"].shape[2:]
        per_chunk = max(1, GATHER_FLOATS // (bs * int(np.prod(shape))))
        for first in range(0, n, per_chunk):
            k = min(per_chunk, n - first)
            idxs = self.sample_idxs(k * bs)
            if self.use_cer and first == 0:  # later batches find no transition newer than the first's
                idxs[:bs] = self._apply_cer(idxs[:bs])
            chunk = self._gather(idxs)
            for i in range(k):
                rows = slice(i * bs, (i + 1) * bs)
                self.batch_idxs = idxs[rows]
                yield {key: v[rows] for key, v in chunk.items()}

    def _gather(self, idxs: np.ndarray) -> dict[str, torch.Tensor]:
        b = self.buffers
        t, e = np.divmod(idxs, self.num_envs)
        terminated, truncated = b["terminateds"][t, e], b["truncateds"][t, e]
        done = terminated | truncated
        if self.frame_store is not None:
            states, next_states = self.frame_store.gather(t, e)
        else:
            states = b["states"][t, e]
            next_states = b["states"][(t + 1) % self.rows, e]
            newest = t == (self.head - 1) % self.rows
            next_states[newest] = self.latest_next[e[newest]]
            next_states[done] = b["final_states"][t[done], e[done]]
        # torch's float() (not numpy's astype) for uint8 images: its allocator reuses freed pages,
        # where two fresh 3.6 MB numpy arrays fault theirs in every batch (3x slower for Atari)
        return {"states": torch.from_numpy(states).float(),
                "actions": torch.from_numpy(b["actions"][t, e]),
                "rewards": torch.from_numpy(b["rewards"][t, e]),
                "next_states": torch.from_numpy(next_states).float(),
                "terminateds": torch.from_numpy(terminated), "truncateds": torch.from_numpy(truncated),
                "dones": torch.from_numpy(done)}
