"""SAC's and CrossQ's entropy temperature α, and the checkpoint return, every N frames, from a
session of either lab.

    python benchmarks/alpha_by_frame.py PATH [PATH ...] [--every 10000]

PATH is a session of this lab, its TensorBoard folder `RUN/log/PRENAME` (the algorithm logs
`alpha` at each log checkpoint), or a session of the original lab, its
`RUN/info/PRENAME_session_df_train.csv` (an `alpha` column). Each session prints one line:
`FRAMEk α/return` at every multiple of --every where both were logged. The return is the
checkpoint's `total_reward`: in this lab the mean over the envs of each one's last episode, in
the original a 100-episode mean (docs/PARITY.md, "What the two labs measure differently").
A resumed session of this lab has one event file per run; a frame logged twice keeps the later.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pandas as pd


def read_tensorboard(folder: Path) -> dict[int, dict[str, float]]:
    """{frame: {tag: value}} of every scalar in a session's event files, oldest file first."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    rows: dict[int, dict[str, float]] = {}
    for events in sorted(folder.glob("events.out.tfevents.*"), key=lambda p: p.stat().st_mtime):
        acc = EventAccumulator(str(events), size_guidance={"scalars": 0})
        acc.Reload()
        for tag in acc.Tags()["scalars"]:
            for e in acc.Scalars(tag):
                rows.setdefault(int(e.step), {})[tag] = e.value
    return rows


def curve(path: Path) -> pd.DataFrame:
    """frame, alpha, total_reward of one session of either lab, by frame."""
    if path.suffix == ".csv":
        df = pd.read_csv(path)
    elif path.is_dir():
        df = pd.DataFrame.from_dict(read_tensorboard(path), orient="index")
        df["frame"] = df.index  # the step of every scalar
    else:
        raise SystemExit(f"alpha_by_frame: {path} is neither a session's TensorBoard folder nor a session_df CSV")
    missing = {"frame", "alpha", "total_reward"} - set(df.columns)
    if missing:
        raise SystemExit(f"alpha_by_frame: {path} has no {', '.join(sorted(missing))} (not a SAC or CrossQ session?)")
    return df[["frame", "alpha", "total_reward"]].drop_duplicates("frame", keep="last").sort_values("frame")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("paths", nargs="+", type=Path)
    parser.add_argument("--every", type=int, default=10000, help="frames between the values printed")
    args = parser.parse_args(argv)
    for path in args.paths:
        df = curve(path)
        df = df[(df["frame"] % args.every == 0) & df["alpha"].notna()]
        cells = [f"{int(r.frame) // 1000}k {r.alpha:.3f}/{r.total_reward:.0f}" for r in df.itertuples()]
        print(f"{path}: " + "  ".join(cells))
    return 0


if __name__ == "__main__":
    sys.exit(main())
