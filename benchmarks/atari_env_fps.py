"""Random-policy frames per second of an Atari game through the lab's Env, both Atari paths.

Measures the env alone, preprocessing included (no-op reset, frame skip 4 with max-pooling,
fire reset, 84×84 grayscale, 4-frame stack): the ceiling any algorithm's training FPS on this
machine lies under. The book's `…NoFrameskip-v4` ids run the book's wrapper chain in Python,
one copy after another; `ALE/…-v5` ids run ale-py's own vector env, preprocessing in C++
threads (env/ale_vector.py). "frames" are the lab's clock frames (agent steps × num_envs); the
emulator runs 4 times as many.

    python benchmarks/atari_env_fps.py [--envs PongNoFrameskip-v4 ALE/Pong-v5] [--num-envs 8] [--steps 500]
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
    parser.add_argument("--envs", nargs="+", default=["PongNoFrameskip-v4", "ALE/Pong-v5"])
    parser.add_argument("--num-envs", type=int, default=8)
    parser.add_argument("--steps", type=int, default=500)
    args = parser.parse_args()
    results = [env_fps(env, args.num_envs, args.steps) for env in args.envs]
    for r in results:
        print(r)
    for r in results[1:]:
        print(f"{r['env']} / {results[0]['env']}: {r['fps'] / results[0]['fps']:.2f}x the frames per second")


if __name__ == "__main__":
    main()
