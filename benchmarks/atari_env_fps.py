"""Random-policy frames per second of an Atari game through the lab's Env (issue 5).

Measures the env alone, the book's preprocessing included (no-op reset, max-and-skip 4,
episodic life, fire reset, 84×84 grayscale, 4-frame stack): the ceiling any algorithm's
training FPS on this machine lies under. "frames" are the lab's clock frames (agent steps ×
num_envs); the emulator runs 4 times as many.

    python benchmarks/atari_env_fps.py [--env PongNoFrameskip-v4] [--num-envs 8] [--steps 500]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from slm_lab.env import make_env
from slm_lab.spec.sections import EnvSpec


def env_fps(name: str, num_envs: int, steps: int, seed: int = 0) -> dict:
    """Frames per second of `steps` vector steps of uniformly random actions (after a warm-up)."""
    env = make_env(EnvSpec(name=name, num_envs=num_envs, max_frame=10**9), seed=seed)
    rng = np.random.default_rng(seed)
    env.reset()
    for _ in range(10):  # warm-up: the first steps include resets' no-ops
        env.step(rng.integers(env.action_dim, size=num_envs))
    start = time.perf_counter()
    for _ in range(steps):
        env.step(rng.integers(env.action_dim, size=num_envs))
    wall = time.perf_counter() - start
    env.close()
    frames = steps * num_envs
    return {"env": name, "num_envs": num_envs, "frames": frames, "wall_s": round(wall, 2),
            "fps": round(frames / wall, 1), "emulator_fps": round(4 * frames / wall, 1)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="PongNoFrameskip-v4")
    parser.add_argument("--num-envs", type=int, default=8)
    parser.add_argument("--steps", type=int, default=500)
    args = parser.parse_args()
    print(env_fps(args.env, args.num_envs, args.steps))


if __name__ == "__main__":
    main()
