"""`ALE/…-v5` ids through ale-py's own vector env, with its native preprocessing, as v5 runs them.

ale-py steps its copies of a game in C++ threads and does the Atari preprocessing there
(no-op starts up to 30, frame skip 4 with max-pooling of the last two frames, FIRE on reset,
84×84 grayscale, a stack of 4 frames padded with zeros at a new game), so no Python runs per
copy per step. The book's `…NoFrameskip-v4` ids keep the book's wrapper chain (wrappers.py),
and so does rendering (enjoy@), which the vector env cannot do.

What the lab keeps for itself, as with the wrapper chain: reward clipping (done in Env, on top
of any normalisation, as v5 clips every Atari reward to [-1, 1]), and the game's raw return
across lives (GameReturns below), which is what the lab reports.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv, VectorWrapper

from slm_lab.lib.logger import get_logger

logger = get_logger(__name__)

ALE_VECTOR_ENTRY_POINT = "ale_py.vector_env:AtariVectorEnv"
# keys the lab sets on the vector env itself; a spec sets them through the lab's env keys
LAB_SET = {"num_envs": "use env.num_envs", "autoreset_mode": "the lab resets in the same step",
           "stack_num": "use env.frame_op_len", "img_height": "use env.image_downsize",
           "img_width": "use env.image_downsize", "reward_clipping": "the lab clips rewards itself",
           "episodic_life": "use env.life_loss_info", "life_loss_info": "use env.life_loss_info",
           "max_num_frames_per_episode": "use env.max_t (agent steps)"}


def uses_ale_vector(env_id: str | None, render_mode: str | None) -> bool:
    """An id registered with ale-py's vector entry point (the `ALE/…-v5` ones), when not rendering."""
    spec = gym.registry.get(env_id) if env_id is not None else None
    return render_mode is None and spec is not None and spec.vector_entry_point == ALE_VECTOR_ENTRY_POINT


def make_ale_vector_env(env_id: str, num_envs: int, kwargs: dict[str, Any], *, stack: int,
                        size: tuple[int, int], life_loss: bool, max_t: int | None) -> VectorEnv:
    """num_envs copies of the game, auto-resetting in the same step, rewards unclipped.

    `life_loss`: a lost life ends the learner's episode (terminated) while the game goes on, as
    v5's `life_loss_info: true`; `size` is (width, height); max_t counts agent steps.
    """
    skip = gym.registry[env_id].kwargs.get("frameskip", 4)
    if max_t:
        kwargs = {**kwargs, "max_num_frames_per_episode": max_t * skip}
    env = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point",
                       autoreset_mode=AutoresetMode.SAME_STEP, reward_clipping=False, episodic_life=False,
                       life_loss_info=life_loss, stack_num=stack, img_width=size[0], img_height=size[1],
                       **kwargs)
    logger.info(f"{env_id}: {num_envs} copies in ale-py's vector env (native preprocessing, {stack}-frame stack)")
    return GameReturns(env, life_loss)


class GameReturns(VectorWrapper):
    """info["final_info"]["game_return"] (masked by "_game_return") on the step a game ends, as
    the wrapper chain's GameReturn gives it through SyncVectorEnv.

    A game ends where an episode ends, except a lost life under life_loss_info: the env then
    reports terminated without a reset, and its lives went down. At a game's end the env resets
    in the same step, so its lives go back up (or stay 0 in a game without lives).

    At a lost life the game goes on, so the true successor is the observation the step returns;
    ale-py 0.12's info["final_obs"] holds a stale stack there (its newest frame first), so it is
    replaced by that observation.
    """

    def __init__(self, env: VectorEnv, life_loss: bool):
        super().__init__(env)
        self.life_loss = life_loss
        self._returns = np.zeros(self.num_envs, np.float64)
        self._lives = np.zeros(self.num_envs, np.int64)

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict]:
        obs, info = self.env.reset(**kwargs)
        self._returns[:] = 0.0
        self._lives[:] = info["lives"]
        return obs, info

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        obs, reward, terminated, truncated, info = self.env.step(actions)
        self._returns += reward
        lives = np.asarray(info["lives"], np.int64)
        lost_life = terminated & ~truncated & (lives < self._lives) & self.life_loss
        over = (terminated | truncated) & ~lost_life
        if lost_life.any():
            info["final_obs"][lost_life] = obs[lost_life]
        info["final_info"] = {"game_return": np.where(over, self._returns, 0.0), "_game_return": over}
        self._returns[over] = 0.0
        self._lives[:] = lives
        return obs, reward, terminated, truncated, info
