"""What every benchmark script does alike, so that the lab and Stable-Baselines3 run comparably."""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from collections.abc import Callable, Sequence

import numpy as np
import torch
from torch import nn


def pin_one_thread() -> None:
    """One torch thread on both sides (OMP_NUM_THREADS reaches the lab's Session too)."""
    os.environ["OMP_NUM_THREADS"] = "1"
    torch.set_num_threads(1)


def add_seed_flags(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seeds", type=int, default=3, help="how many seeds")
    parser.add_argument("--first-seed", type=int, default=0, help="seeds first-seed .. first-seed + seeds - 1")


def seed_range(args: argparse.Namespace) -> range:
    return range(args.first_seed, args.first_seed + args.seeds)


def add_flush_denormal_flag(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--sb3-flush-denormal", action="store_true",
                        help="give SB3 the lab's flush-to-zero of subnormal floats too (default: SB3 as it ships)")


def before_sb3(flush_denormal: bool) -> None:
    """The lab's Session sets torch.set_flush_denormal(True) for its thread; SB3 does not."""
    torch.set_flush_denormal(flush_denormal)


def wall_ratio_line(label: str, lab_walls: Sequence[float], peer_walls: Sequence[float], peer: str = "sb3") -> str:
    """The ratio of mean walls, and each seed's own ratio with their median.

    Each seed's runs are next to each other in time, so on a machine whose speed drifts
    (a shared VM) the per-seed ratios and their median are the steadier reading.
    """
    per_seed = np.asarray(peer_walls) / np.asarray(lab_walls)
    return (f"{label} wall-time ratio {peer} / slm_lab: {np.mean(peer_walls) / np.mean(lab_walls):.2f}x "
            f"(per seed {', '.join(f'{r:.2f}' for r in per_seed)}; median {np.median(per_seed):.2f}x)")


def timed_session(spec, seed: int):
    """One lab session of `spec` (a Spec or a spec dict) in a throwaway folder: (wall s, session)."""
    from slm_lab.experiment.control import Session
    from slm_lab.experiment.run_data import RunDir
    from slm_lab.spec.validate import load_spec_dict

    spec = load_spec_dict(spec) if isinstance(spec, dict) else spec
    with tempfile.TemporaryDirectory() as tmp:
        session = Session(spec, RunDir.create(spec.name, tmp), 0, 0, seed=seed)
        start = time.perf_counter()
        session.run()
        return time.perf_counter() - start, session


def run_sides(args: argparse.Namespace, sides: Sequence[tuple[str, Callable]], steps: int) -> dict[str, list]:
    """Each side's (wall, eval return) per seed, `fn(seed, steps)`, seeds interleaved so that a
    busy machine slows every side alike."""
    results: dict[str, list[tuple[float, float]]] = {name: [] for name, _ in sides}
    for seed in seed_range(args):
        for name, fn in sides:
            if name == "sb3":
                before_sb3(args.sb3_flush_denormal)
            wall, ret = fn(seed, steps)
            results[name].append((wall, ret))
            print(f"{name:8s} seed {seed}: wall {wall:7.1f} s | {steps / wall:7.1f} steps/s | "
                  f"eval return {ret:7.1f}", flush=True)
    return results


def print_sides(results: dict[str, list], steps: int) -> None:
    print(f"\n{'impl':8s} {'wall s':>8s} {'steps/s':>8s} {'eval return (mean ± std)':>26s}")
    for name, rows in results.items():
        walls, rets = np.array(rows).T
        print(f"{name:8s} {walls.mean():8.1f} {steps / walls.mean():8.1f} {rets.mean():17.1f} ± {rets.std():5.1f}")


def mlp(d_in: int, hidden: Sequence[int], d_out: int, activation: type[nn.Module] = nn.ReLU) -> nn.Sequential:
    """A plain MLP, as the floors and the plain-PyTorch side build their nets."""
    layers, n = [], d_in
    for width in hidden:
        layers += [nn.Linear(n, width), activation()]
        n = width
    return nn.Sequential(*layers, nn.Linear(n, d_out))


def optim_step(optim: torch.optim.Optimizer, params: list[nn.Parameter], loss: torch.Tensor,
               max_norm: float | None = None) -> None:
    """zero-grad, backward, optional gradient-norm clip and step, as a hand-written loop does them."""
    optim.zero_grad()
    loss.backward()
    if max_norm is not None:
        nn.utils.clip_grad_norm_(params, max_norm)
    optim.step()


def env_alone(env_spec: dict, vec_steps: int, seed: int) -> float:
    """Seconds for `vec_steps` random-action steps of the gymnasium vector env the lab builds for
    `env_spec` (its wrappers included, the lab's own bookkeeping around it not): the env's part of
    a floor. The actions are drawn before the clock starts."""
    from slm_lab.env import make_env
    from slm_lab.spec.sections import EnvSpec

    vec = make_env(EnvSpec(**env_spec), seed).u_env
    vec.reset(seed=seed)
    actions = [vec.action_space.sample() for _ in range(vec_steps)]
    start = time.perf_counter()
    for a in actions:
        vec.step(a)
    wall = time.perf_counter() - start
    vec.close()
    return wall


def floor_line(label: str, env_s: float, nets_s: float, lab_walls: Sequence[float], peer_walls: Sequence[float],
               peer: str = "sb3") -> str:
    """The floor (env alone + nets alone, each measured in isolation) beside the medians of both
    sides: peer / floor bounds what any implementation of the same arithmetic can gain over the peer."""
    floor = env_s + nets_s
    return (f"{label} floor {floor:.1f} s (env alone {env_s:.1f} s + nets alone {nets_s:.1f} s); "
            f"slm_lab / floor {np.median(lab_walls) / floor:.2f}x, {peer} / floor {np.median(peer_walls) / floor:.2f}x "
            f"(the most any same-arithmetic {label} can gain over {peer})")


def main_with_floor(label: str, description: str, default_steps: int, steps_help: str, run_lab: Callable,
                    run_sb3: Callable, env_spec: Callable[[int], dict], nets_alone: Callable[[int], float],
                    run_lab_compiled: Callable | None = None) -> None:
    """The command line of a one-env benchmark against SB3: both sides per seed, then its floor
    (`env_spec(steps)` stepped alone, `nets_alone(steps)`), the table, the ratio and the floor line.
    `run_lab_compiled`: a third side behind `--compile`, the lab with its spec's `compile` key on."""
    parser = argparse.ArgumentParser(description=description)
    add_seed_flags(parser)
    parser.add_argument("--steps", type=int, default=default_steps, help=steps_help)
    add_flush_denormal_flag(parser)
    if run_lab_compiled is not None:
        parser.add_argument("--compile", action="store_true",
                            help="a third side: the lab with agent.algorithm.compile true (its compiling timed in)")
    args = parser.parse_args()
    pin_one_thread()
    sides = [("slm_lab", run_lab), ("sb3", run_sb3)]
    if getattr(args, "compile", False):
        sides.insert(1, ("compiled", run_lab_compiled))
    results = run_sides(args, sides, args.steps)
    torch.set_flush_denormal(True)
    env_s = env_alone(env_spec(args.steps), args.steps, args.first_seed)
    nets_s = nets_alone(args.steps)
    print_sides(results, args.steps)
    lab_walls, sb3_walls = [w for w, _ in results["slm_lab"]], [w for w, _ in results["sb3"]]
    print(wall_ratio_line(label, lab_walls, sb3_walls))
    if "compiled" in results:
        print(wall_ratio_line(label, lab_walls, [w for w, _ in results["compiled"]], peer="slm_lab eager"))
    print(floor_line(label, env_s, nets_s, lab_walls, sb3_walls))
