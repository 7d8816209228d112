"""What every benchmark script does alike, so that the lab and Stable-Baselines3 run comparably."""

from __future__ import annotations

import argparse
import os
from collections.abc import Sequence

import numpy as np
import torch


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
