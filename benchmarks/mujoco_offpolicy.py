"""SAC and CrossQ from the original's v5 files on a MuJoCo task, beside Stable-Baselines3's SAC.

Each side trains one session for the same number of env frames with the same seed, and each
trained actor is then evaluated deterministically (its squashed mean action) for 10 episodes
on fresh seeded envs, the protocol of the other benchmarks. The lab's sides are the v5 files
unchanged but for `${env}`, `${max_frame}` and one session: `benchmark_arc/sac/sac_mujoco_arc.yaml
sac_mujoco_arc` (16 envs, 4 gradient steps per vector step) and `benchmark/crossq/crossq_mujoco.yaml
crossq_mujoco`; SB3's SAC runs with its own defaults (1 env, one gradient step per step, 100
random steps), as a user of SB3 would run it. The table gives wall times and returns; the sides
do different amounts of arithmetic per frame (the v5 files: 1/4 gradient step per frame for SAC;
SB3: 1), so the wall ratio is the user's, not a per-update speed.

    pip install -e '.[benchmark]'
    python benchmarks/mujoco_offpolicy.py --v5-specs PATH/TO/v5 [--env HalfCheetah-v5] [--frames 100000]
        [--seed 0] [--sides sac crossq sb3]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import gymnasium as gym
from bench_util import pin_one_thread, timed_session
from cartpole_eval import evaluate, learn_sb3
from sac_vs_sb3 import greedy_policy

LAB = {"sac": ("benchmark_arc/sac/sac_mujoco_arc.yaml", "sac_mujoco_arc"),
       "crossq": ("benchmark/crossq/crossq_mujoco.yaml", "crossq_mujoco")}


def run_lab(v5: Path, side: str, env: str, frames: int, seed: int) -> dict:
    from slm_lab.spec.validate import load_spec

    spec_file, spec_name = LAB[side]
    spec = load_spec(v5 / spec_file, spec_name, sets={"env": env, "max_frame": str(frames), "meta.max_session": "1"})
    wall, session = timed_session(spec, seed)
    return {"wall_s": wall, "eval_return": evaluate(greedy_policy(session.agent.algorithm), seed, env),
            "updates": session.agent.algorithm.train_iter_count}  # critic gradient steps, as SB3's _n_updates


def run_sb3(env: str, frames: int, seed: int) -> dict:
    from stable_baselines3 import SAC

    model = SAC("MlpPolicy", gym.make(env), seed=seed, device="cpu", verbose=0)
    wall, ret = learn_sb3(model, frames, seed, env)
    return {"wall_s": wall, "eval_return": ret, "updates": model._n_updates}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--v5-specs", type=Path, required=True, metavar="DIR",
                        help="the original lab's v5 spec folder (benchmark/, benchmark_arc/)")
    parser.add_argument("--env", default="HalfCheetah-v5")
    parser.add_argument("--frames", type=int, default=100_000, help="env frames a side")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--sides", nargs="+", choices=[*LAB, "sb3"], default=[*LAB, "sb3"])
    args = parser.parse_args()
    pin_one_thread()
    results = {}
    for side in args.sides:
        start = time.perf_counter()
        results[side] = (run_sb3(args.env, args.frames, args.seed) if side == "sb3"
                         else run_lab(args.v5_specs, side, args.env, args.frames, args.seed))
        r = results[side]
        print(f"{side:7s}: wall {r['wall_s']:7.1f} s | {args.frames / r['wall_s']:6.1f} frames/s | "
              f"{r['updates']} gradient steps | eval return {r['eval_return']:8.1f} "
              f"({time.perf_counter() - start:.0f} s with evaluation)", flush=True)
    print(f"\n{args.env}, {args.frames} frames, seed {args.seed}, 1 torch thread")
    for side, r in results.items():
        ratio = f" | sb3 wall / this {results['sb3']['wall_s'] / r['wall_s']:.2f}x" if "sb3" in results else ""
        print(f"{side:7s} {r['wall_s']:8.1f} s  eval return {r['eval_return']:8.1f}{ratio}")


if __name__ == "__main__":
    main()
