"""Frame-once storage of frame-stacked states for Replay (issue 5): each frame is stored once.

A FrameStack observation (env/wrappers.py: the last k frames, oldest first) shares k-1 frames
with the previous step's, so a replay of whole stacks keeps every Atari frame k times over, and
its next states once more where episodes end. Here a ring of `rows + k - 1` frame slots per env
holds only the newest frame of each stored state; the k-frame stacks are rebuilt at sampling
time with one fancy-indexing gather. Per (row, env) there is
- `hist`: how many earlier rows of the same episode the state's stack reaches (0 … k-1); below
  that the stack repeats the episode's first frame, exactly as FrameStack's reset fills it, or
  holds zeros where the env pads a new episode's stack with zeros (ale-py's vector env);
- `next_ptr`: -1 where the next state's newest frame is the next row's (the usual case), else
  its index in a small side store: the final frame where the episode ended (terminated or
  truncated), or the true successor's frame where the next stored state does not continue it
  (an Env.reset() mid-episode, as when a resumed run starts over).
The k-1 extra slots keep the history of the oldest row alive across the ring's wrap-around.

A next state needs no storage of its own: FrameStack steps by shifting its stack one frame and
appending the new one, final observations included, so next_state = state[1:] + its newest
frame. `write` checks, bytewise, the two facts the layout relies on — that shift, and that a
state is either the previous next state or a fresh stack (one frame repeated, or zeros before
the first frame; the first unambiguous fresh stack decides which for the store) — so a sampled
batch is bit-identical to whole-stack storage; input that breaks them is a LabError naming the
way out (memory `frame_once: false`).
"""

from __future__ import annotations

import numpy as np
import torch

from slm_lab.lib.error import LabError

HINT = "set the memory's frame_once to false to store whole states"


def _bytes(x: np.ndarray) -> np.ndarray:
    """(n, ...) contiguous array as (n, nbytes) uint8, for bitwise equality (NaN and -0.0 included)."""
    return x.reshape(len(x), -1).view(np.uint8)


class SideFrames:
    """A FIFO of the few frames the ring does not hold, indexed by push count; it doubles when a
    push would overwrite a frame a live transition still points to (their owners, the absolute
    rows that point to them, never decrease, so checking the newest overwritten one suffices)."""

    def __init__(self, frame_size: int, dtype: np.dtype, capacity: int = 64):
        self.frames = np.zeros((capacity, frame_size), dtype)
        self.owner = np.full(capacity, -1, np.int64)
        self.count = 0  # frames pushed since the start

    @property
    def capacity(self) -> int:
        return len(self.frames)

    def push(self, frames: np.ndarray, owner: int, oldest_live: int) -> np.ndarray:
        """Store frames for the absolute row `owner`; returns their indices (for `get`)."""
        m = len(frames)
        while m > self.capacity or (self.count + m > self.capacity
                                    and self.owner[(self.count + m - 1) % self.capacity] >= oldest_live):
            self._grow()
        idxs = self.count + np.arange(m)
        slots = idxs % self.capacity
        self.frames[slots] = frames
        self.owner[slots] = owner
        self.count += m
        return idxs

    def _grow(self) -> None:
        old, cap = self.capacity, 2 * self.capacity
        idxs = np.arange(max(0, self.count - old), self.count)
        frames, owner = np.zeros((cap, self.frames.shape[1]), self.frames.dtype), np.full(cap, -1, np.int64)
        frames[idxs % cap], owner[idxs % cap] = self.frames[idxs % old], self.owner[idxs % old]
        self.frames, self.owner = frames, owner

    def get(self, idxs: np.ndarray) -> np.ndarray:
        return self.frames[idxs % self.capacity]


class FrameStore:
    """States and next states of a (rows, num_envs) replay ring whose states are k-frame stacks."""

    def __init__(self, rows: int, num_envs: int, k: int, obs_shape: tuple[int, ...], dtype: np.dtype):
        size = int(np.prod(obs_shape))
        if k < 2 or not obs_shape or obs_shape[0] % k:
            raise LabError(f"frame-once replay: observation shape {obs_shape} is not a stack of {k} frames")
        self.rows, self.num_envs, self.k = rows, num_envs, k
        self.obs_shape, self.frame_size, self.dtype = tuple(obs_shape), size // k, np.dtype(dtype)
        self.slots = rows + k - 1  # the oldest row's k-1 history frames stay alive
        self.frames = np.zeros((self.slots, num_envs, self.frame_size), self.dtype)
        self.hist = np.zeros((rows, num_envs), np.uint8 if k <= 256 else np.int64)
        self.next_ptr = np.full((rows, num_envs), -1, np.int64)
        self.side = SideFrames(self.frame_size, self.dtype, capacity=max(64, 4 * num_envs))
        self.latest_next = np.zeros((num_envs, k, self.frame_size), self.dtype)  # newest row's successor
        self.prev_done = np.zeros(num_envs, bool)
        self.steps = 0  # rows written since the start (absolute row of the next write)
        self.zero_pad: bool | None = None  # how fresh stacks are padded; None until one tells
        self._lags = np.arange(k - 1, -1, -1)  # stack position j holds the frame k-1-j rows back

    @property
    def nbytes(self) -> int:
        arrays = (self.frames, self.hist, self.next_ptr, self.side.frames, self.side.owner,
                  self.latest_next, self.prev_done)
        return sum(a.nbytes for a in arrays)

    def _stacks(self, x: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(x, dtype=self.dtype).reshape(self.num_envs, self.k, self.frame_size)

    def write(self, state: np.ndarray, next_state: np.ndarray, done: np.ndarray) -> None:
        """Store one vector step's states: one frame per env, plus side frames where needed."""
        st, nx = self._stacks(state), self._stacks(next_state)
        sb, nb = _bytes(st), _bytes(nx)
        fb = self.frame_size * self.dtype.itemsize
        if not np.array_equal(nb[:, :-fb], sb[:, fb:]):
            raise LabError("frame-once replay: a next state is not its state shifted by one frame, as "
                           f"FrameStack gives; {HINT}")
        a, row, k = self.steps, self.steps % self.rows, self.k
        cont = (sb == _bytes(self.latest_next)).all(axis=1) if a else np.zeros(self.num_envs, bool)
        fresh = ~cont
        if fresh.any():
            self._check_starts(sb[fresh].reshape(-1, k, fb))
        oldest_live = a + 1 - self.rows  # rows older than this are overwritten by now
        if a:
            prev = (a - 1) % self.rows
            # the previous row's successor is not this row's state: keep its newest frame aside
            redo = fresh & ~self.prev_done
            if redo.any():
                self.next_ptr[prev, redo] = self.side.push(self.latest_next[redo, -1], a - 1, oldest_live)
            hist = np.where(cont, np.minimum(self.hist[prev].astype(np.int64) + 1, k - 1), 0)
        else:
            hist = 0
        self.hist[row] = hist
        self.frames[a % self.slots] = st[:, -1]
        self.next_ptr[row] = -1
        if done.any():
            self.next_ptr[row, done] = self.side.push(nx[done, -1], a, oldest_live)
        self.latest_next[:] = nx
        self.prev_done[:] = done
        self.steps += 1

    def _check_starts(self, starts: np.ndarray) -> None:
        """Fresh stacks (n, k, frame bytes) must all be padded one way: the first frame repeated
        (FrameStack) or zeros before the newest (ale-py); an all-zero stack fits both."""
        repeat = (starts == starts[:, :1]).all(axis=(1, 2))
        zero = (starts[:, :-1] == 0).all(axis=(1, 2))
        if self.zero_pad is None and (repeat != zero).any():
            self.zero_pad = bool(zero[repeat != zero][0])
        fits = zero if self.zero_pad else repeat if self.zero_pad is False else repeat | zero
        if not fits.all():
            raise LabError("frame-once replay: a state neither continues the previous next state nor "
                           "starts an episode (one frame repeated, as FrameStack's reset gives, or zeros "
                           f"before the first frame, as ale-py's vector env gives, the same in every episode); {HINT}")

    def gather(self, t: np.ndarray, e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """States and next states of rows t, envs e: (batch, *obs_shape) each, in the stored dtype."""
        a = self.steps - 1 - (self.steps - 1 - t) % self.rows  # absolute rows
        hist = self.hist[t, e][:, None].astype(np.int64)
        stacks = self.frames[(a[:, None] - np.minimum(self._lags, hist)) % self.slots, e[:, None]]  # (batch, k, frame)
        if self.zero_pad:
            stacks[self._lags > hist] = 0
        nf = self.frames[(a + 1) % self.slots, e]
        newest = a == self.steps - 1
        nf[newest] = self.latest_next[e[newest], -1]
        ptr = self.next_ptr[t, e]
        side = ptr >= 0
        nf[side] = self.side.get(ptr[side])
        next_stacks = np.concatenate([stacks[:, 1:], nf[:, None]], axis=1)
        shape = (len(t), *self.obs_shape)
        return stacks.reshape(shape), next_stacks.reshape(shape)

    def state_dict(self) -> dict:
        arrays = {"frames": self.frames, "hist": self.hist, "next_ptr": self.next_ptr,
                  "side_frames": self.side.frames, "side_owner": self.side.owner,
                  "latest_next": self.latest_next, "prev_done": self.prev_done}
        return {"steps": self.steps, "side_count": self.side.count, "obs_shape": list(self.obs_shape),
                "zero_pad": self.zero_pad,
                **{k: torch.from_numpy(v) for k, v in arrays.items()}}

    def load_state_dict(self, state: dict) -> None:
        frames = state["frames"].numpy()
        if frames.shape != self.frames.shape or frames.dtype != self.frames.dtype:
            raise LabError(f"frame-once replay: saved frames {frames.shape} {frames.dtype} do not fit this "
                           f"memory's {self.frames.shape} {self.frames.dtype}")
        self.steps, self.side.count = state["steps"], state["side_count"]
        self.zero_pad = state.get("zero_pad")  # .get: stores saved before zero padding existed
        self.frames, self.hist, self.next_ptr = frames, state["hist"].numpy(), state["next_ptr"].numpy()
        self.side.frames, self.side.owner = state["side_frames"].numpy(), state["side_owner"].numpy()
        self.latest_next, self.prev_done = state["latest_next"].numpy(), state["prev_done"].numpy()
