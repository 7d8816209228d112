"""Episode returns read back from a replay, by window of frames, with the tail counted.

    python benchmarks/replay_returns.py FILE.pt [FILE.pt ...] [--window 25000] [--below -400 -600]
        [--min-len 200]

A checkpoint's returns (`total_reward`) are one number an env per checkpoint, or a 100-episode
mean in the original: a few bad episodes can move a moving average without showing what they
were. The replay holds every transition of the last `max_size` frames, so it gives each
episode's return. FILE is a session's resume checkpoint (`meta.checkpoint_memory=true`) or a
`benchmarks/original_handover.py dump` of a session of the original (the same layout, with the
original's extra transition of each autoreset, reward 0, counted in its episode).

An episode is the rows of one env after an ended one up to the next that ends, so the oldest
(cut) one is left out; `--min-len` leaves out those shorter than that many steps, such as those
that a resume cut short. Its frame is that of its last row, counting back from the file's
frame by `num_envs` a row.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from slm_lab.experiment import checkpoint


def replay_of(path: str) -> tuple[np.ndarray, np.ndarray, int]:
    """(rewards, dones) as (time, env) rows oldest first, and the frame of the newest row."""
    ckpt = checkpoint.load(Path(path))  # weights_only, and a clear error for a missing or corrupt file
    if "memory" in ckpt:  # a resume checkpoint of this lab
        memory = ckpt["memory"]
        if memory is None or memory.get("buffers") is None:
            raise SystemExit(f"{path}: holds no replay (the run needs meta.checkpoint_memory=true)")
        b, c = memory["buffers"], memory["counters"]
        order = (c["head"] - c["size"] + np.arange(c["size"])) % b["rewards"].shape[0]
        frame = int(ckpt["env"]["clock"]["frame"])
    elif "rewards" in ckpt:  # an original_handover dump: rows already oldest first
        b, order, frame = ckpt, np.arange(ckpt["rewards"].shape[0]), int(ckpt["frame"])
    else:
        raise SystemExit(f"{path}: neither a resume checkpoint nor an original_handover dump")
    done = (b["terminateds"] | b["truncateds"]).numpy()[order]
    return b["rewards"].numpy()[order].astype(np.float64), done, frame


def episodes(rewards: np.ndarray, done: np.ndarray, frame: int, min_len: int = 1) -> np.ndarray:
    """(end frame, return) of every whole episode, rows (time, env)."""
    rows, num_envs = rewards.shape
    out = []
    for e in range(num_envs):
        ends = np.flatnonzero(done[:, e])
        sums = np.cumsum(rewards[:, e])
        for a, c in zip(ends[:-1], ends[1:]):
            if c - a >= min_len:
                out.append((frame - (rows - 1 - c) * num_envs, sums[c] - sums[a]))
    return np.array(out, dtype=np.float64).reshape(-1, 2)


def by_window(eps: np.ndarray, window: int, below: list[float]) -> list[dict]:
    """Count, mean, median, worst and the fraction below each threshold, per window of frames."""
    rows = []
    for lo in np.arange(eps[:, 0].min() // window * window, eps[:, 0].max(), window) if len(eps) else []:
        x = eps[(eps[:, 0] > lo) & (eps[:, 0] <= lo + window), 1]
        if len(x):
            rows.append({"from": int(lo), "to": int(lo + window), "n": len(x), "mean": x.mean(),
                         "median": float(np.median(x)), "worst": x.min(),
                         **{f"<{b:g}": float((x < b).mean()) for b in below}})
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("files", nargs="+")
    parser.add_argument("--window", type=int, default=25000, help="frames a window")
    parser.add_argument("--below", type=float, nargs="*", default=[-400.0, -600.0], help="tail thresholds")
    parser.add_argument("--min-len", type=int, default=1, help="leave out episodes shorter than this")
    args = parser.parse_args(argv)
    for path in args.files:
        rewards, done, frame = replay_of(path)
        print(f"{path} (frame {frame})")
        for r in by_window(episodes(rewards, done, frame, args.min_len), args.window, args.below):
            tail = " ".join(f"{k} {r[k]:.3f}" for k in r if k.startswith("<"))
            print(f"  {r['from'] // 1000:>4}k-{r['to'] // 1000}k  n {r['n']:4d}  mean {r['mean']:8.1f}  "
                  f"median {r['median']:8.1f}  worst {r['worst']:8.1f}  {tail}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
