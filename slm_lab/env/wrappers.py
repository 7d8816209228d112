"""Atari preprocessing (Mnih et al. 2015; book ch. 14.1) and frame stacking, as gymnasium wrappers.

The chain `wrap_atari` builds, bottom (emulator) to top (agent):
GameReturn → NoopReset → MaxAndSkip → EpisodicLife (training only) → FireReset → ResizeFrame →
FrameStack. GameReturn sits at the bottom so that the score the lab reports is the full game's
raw return across all lives, including rewards of frames the agent never sees (no-ops, FIRE).
"""

from __future__ import annotations

from typing import Any, Literal

import gymnasium as gym
import numpy as np

ATARI_ENTRY_POINT = "ale_py.env:AtariEnv"
NOOP, FIRE = 0, 1
FrameOp = Literal["concat", "stack"]


def is_atari(name: str) -> bool:
    """Whether a registered id is an ALE game (NoFrameskip-v4, ALE/*-v5, ...), by its entry point."""
    return name in gym.registry and gym.registry[name].entry_point == ATARI_ENTRY_POINT


class GameReturn(gym.Wrapper):
    """Puts the raw return of the whole game into info["game_return"] on the step that ends it.

    Placed directly on the emulator, below the life-loss wrapper, a life lost is not a game over.
    """

    def __init__(self, env: gym.Env):
        super().__init__(env)
        self._return = 0.0

    def reset(self, **kwargs: Any) -> tuple[Any, dict]:
        self._return = 0.0
        return self.env.reset(**kwargs)

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._return += float(reward)
        if terminated or truncated:
            info["game_return"] = self._return
        return obs, reward, terminated, truncated, info


class NoopReset(gym.Wrapper):
    """After a reset, takes a random number of no-ops in [1, noop_max] (Mnih et al. 2015's
    "up to 30 no-op actions" start condition), so episodes do not all start the same."""

    def __init__(self, env: gym.Env, noop_max: int = 30):
        super().__init__(env)
        self.noop_max = noop_max

    def reset(self, **kwargs: Any) -> tuple[Any, dict]:
        obs, info = self.env.reset(**kwargs)
        for _ in range(self.unwrapped.np_random.integers(1, self.noop_max + 1)):
            obs, _, terminated, truncated, info = self.env.step(NOOP)
            if terminated or truncated:
                obs, info = self.env.reset()
        return obs, info


class MaxAndSkip(gym.Wrapper):
    """Repeats an action `skip` frames, sums their rewards and returns the pixel-wise max of the
    last two frames: Atari sprites flicker, drawn on alternate frames only (Mnih et al. 2015)."""

    def __init__(self, env: gym.Env, skip: int = 4):
        super().__init__(env)
        self.skip = skip
        self._last2 = np.zeros((2, *env.observation_space.shape), env.observation_space.dtype)

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict]:
        total, terminated, truncated, info = 0.0, False, False, {}
        for i in range(self.skip):
            obs, reward, terminated, truncated, info = self.env.step(action)
            total += float(reward)
            if i >= self.skip - 2:
                self._last2[i - (self.skip - 2)] = obs
            if terminated or truncated:
                # an early end leaves no second frame: the last frame alone is the observation
                return obs, total, terminated, truncated, info
        return self._last2.max(axis=0), total, terminated, truncated, info


class EpisodicLife(gym.Wrapper):
    """A life lost ends the episode for learning (terminated: no bootstrapping past it) while the
    game goes on; the emulator resets only at game over (Mnih et al. 2015). Training only."""

    def __init__(self, env: gym.Env):
        super().__init__(env)
        self.lives = 0
        self.game_over = True

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.game_over = terminated or truncated
        lives = self.unwrapped.ale.lives()
        # lives > 0: some games sit at 0 lives for a few frames before the game over they signal
        if 0 < lives < self.lives:
            terminated = True
        self.lives = lives
        return obs, reward, terminated, truncated, info

    def reset(self, **kwargs: Any) -> tuple[Any, dict]:
        """A vector env's auto-reset moves on to the next life; options {"new_game": True} (the
        lab's Env.reset) starts a new game even mid-game."""
        if self.game_over or (kwargs.get("options") or {}).get("new_game"):
            obs, info = self.env.reset(**kwargs)
        else:  # a life was lost: one no-op moves on from the lost-life frame, the game continues
            obs, _, terminated, truncated, info = self.env.step(NOOP)
            if terminated or truncated:
                obs, info = self.env.reset(**kwargs)
        self.game_over = False
        self.lives = self.unwrapped.ale.lives()
        return obs, info


class FireReset(gym.Wrapper):
    """Presses FIRE (then action 2) after a reset, for games that wait for it to start a round."""

    def reset(self, **kwargs: Any) -> tuple[Any, dict]:
        self.env.reset(**kwargs)
        obs = info = None
        for action in (FIRE, 2):
            obs, _, terminated, truncated, info = self.env.step(action)
            if terminated or truncated:
                obs, info = self.env.reset(**kwargs)
        return obs, info


def area_weights(n_in: int, n_out: int) -> np.ndarray:
    """(n_out, n_in) matrix averaging each output pixel's input span, as OpenCV's INTER_AREA."""
    scale = n_in / n_out
    lo = np.arange(n_out)[:, None] * scale
    j = np.arange(n_in)[None, :]
    overlap = np.clip(np.minimum(j + 1, lo + scale) - np.maximum(j, lo), 0.0, None)
    return (overlap / scale).astype(np.float32)


def sparse_area_weights(n_in: int, n_out: int) -> tuple[np.ndarray, np.ndarray]:
    """area_weights as (n_out, K) input indices and weights: each output pixel spans K inputs."""
    w = area_weights(n_in, n_out)
    k = int((w > 0).sum(axis=1).max())
    idx = (w > 0).argmax(axis=1)[:, None] + np.arange(k)
    padded = np.pad(w, ((0, 0), (0, k)))  # indices past the edge get weight 0
    return np.minimum(idx, n_in - 1), np.take_along_axis(padded, idx, axis=1)


class ResizeFrame(gym.ObservationWrapper):
    """Grayscale frames area-resized to (height, width) uint8; `size` is (width, height) as the
    book's env.image_downsize gives it, 84×84 by default (Mnih et al. 2015).

    A few weighted row and column gathers, not a matrix product: BLAS threads contend with the
    lab's sessions on a busy CPU (4 ms a frame, against 0.1 ms), and OpenCV is not a dependency.
    """

    def __init__(self, env: gym.Env, size: tuple[int, int] = (84, 84)):
        super().__init__(env)
        shape = env.observation_space.shape
        if len(shape) != 2:
            raise ValueError(f"ResizeFrame needs grayscale (height, width) frames, got shape {shape}")
        width, height = size
        self._rows, self._cols = sparse_area_weights(shape[0], height), sparse_area_weights(shape[1], width)
        self.observation_space = gym.spaces.Box(0, 255, (height, width), np.uint8)

    def observation(self, frame: np.ndarray) -> np.ndarray:
        (ri, rw), (ci, cw) = self._rows, self._cols
        x = frame.astype(np.float32)
        y = rw[:, :1] * x[ri[:, 0]]
        for k in range(1, ri.shape[1]):
            y += rw[:, k:k + 1] * x[ri[:, k]]
        out = cw[:, 0] * y[:, ci[:, 0]]
        for k in range(1, ci.shape[1]):
            out += cw[:, k] * y[:, ci[:, k]]
        return (out + 0.5).astype(np.uint8)


class FrameStack(gym.Wrapper):
    """The last k observations: "stack" → (k, *shape), "concat" → (k·shape[0], *shape[1:]).

    Frames live once in a ring of 2k slots, each written twice, so every observation is a
    contiguous view of k slots (no per-step stacking copy). The view is only valid until the
    next step: the vector env copies it at once. A reset starts a fresh ring, so a final
    observation handed out before an auto-reset stays intact. A 2-d frame (a grayscale image)
    gives (k, H, W) under either op, the channel-first stack a ConvNet reads.
    """

    def __init__(self, env: gym.Env, frame_op: FrameOp, k: int):
        super().__init__(env)
        if frame_op not in ("concat", "stack"):
            raise ValueError(f"frame_op must be 'concat' or 'stack', got {frame_op!r}")
        self.k = k
        space = env.observation_space
        self._frame_shape = space.shape
        image = len(space.shape) == 2
        self._out_shape = ((k, *space.shape) if frame_op == "stack" or image
                           else (k * space.shape[0], *space.shape[1:]))
        low, high = (np.broadcast_to(b, space.shape) for b in (space.low, space.high))
        self.observation_space = gym.spaces.Box(np.stack([low] * k).reshape(self._out_shape),
                                                np.stack([high] * k).reshape(self._out_shape),
                                                dtype=space.dtype)
        self._ring = np.zeros((2 * k, *space.shape), space.dtype)
        self._pos = 0

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict]:
        obs, info = self.env.reset(**kwargs)
        self._ring = np.empty_like(self._ring)
        self._ring[:] = obs  # the first observation fills the whole stack, as in the book's lab
        self._pos = 0
        return self._view(), info

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._pos = (self._pos + 1) % self.k
        self._ring[self._pos] = obs
        self._ring[self._pos + self.k] = obs
        return self._view(), reward, terminated, truncated, info

    def _view(self) -> np.ndarray:
        # slots pos+1 .. pos+k hold the last k frames, oldest first
        return self._ring[self._pos + 1:self._pos + 1 + self.k].reshape(self._out_shape)


def wrap_atari(env: gym.Env, training: bool, frame_op: FrameOp, frame_op_len: int,
               episodic_life: bool, size: tuple[int, int] = (84, 84)) -> gym.Env:
    """The book's Atari chain on a raw frameskip-1 grayscale ALE env (see the module docstring)."""
    env = NoopReset(GameReturn(env), noop_max=30)
    env = MaxAndSkip(env, skip=4)
    if training and episodic_life:
        env = EpisodicLife(env)
    meanings = env.unwrapped.get_action_meanings()
    if len(meanings) >= 3 and meanings[FIRE] == "FIRE":
        env = FireReset(env)
    return FrameStack(ResizeFrame(env, size), frame_op, frame_op_len)
