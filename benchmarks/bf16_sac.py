"""Does bfloat16 cost SAC return? The lab's SAC on Pendulum-v1 with SB3's defaults
(sac_vs_sb3.py), its nets' hidden layers in float32 and under bfloat16 autocast
(`agent.net.precision`), seeds interleaved; each trained actor evaluated greedily for 10 episodes.

Where the machine has no native bfloat16 (an AVX2-only CPU) the lab runs such a net float32 with
a warning; `--emulate` makes it use autocast anyway, emulated and slow, so that the learning
check runs on any machine (the walls then say nothing about speed).

    python benchmarks/bf16_sac.py [--seeds 2] [--steps 5000] [--emulate]
"""

from __future__ import annotations

import argparse

import numpy as np
from bench_util import add_seed_flags, pin_one_thread, seed_range, timed_session
from cartpole_eval import evaluate
from sac_vs_sb3 import ENV, greedy_policy, lab_spec

from slm_lab.agent.net import net_util


def with_precision(spec: dict, precision: str) -> dict:
    return {**spec, "agent": {**spec["agent"], "net": {**spec["agent"]["net"], "precision": precision}}}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add_seed_flags(parser)
    parser.add_argument("--steps", type=int, default=5_000)
    parser.add_argument("--emulate", action="store_true", help="autocast where bfloat16 is not native")
    args = parser.parse_args()
    pin_one_thread()
    if args.emulate:
        net_util.has_native_bf16 = lambda device: True
    rows: dict[str, list[tuple[float, float]]] = {"float32": [], "bfloat16": []}
    for seed in seed_range(args):
        for precision, out in rows.items():
            wall, session = timed_session(with_precision(lab_spec(args.steps), precision), seed)
            ret = evaluate(greedy_policy(session.agent.algorithm), seed, ENV)
            out.append((wall, ret))
            print(f"{precision:8s} seed {seed}: wall {wall:7.1f} s | eval return {ret:7.1f}", flush=True)
    for precision, out in rows.items():
        walls, rets = np.array(out).T
        print(f"{precision:8s} wall {walls.mean():7.1f} s | eval return {rets.mean():7.1f} ± {rets.std():5.1f}")


if __name__ == "__main__":
    main()
