"""Regenerate the graphs docs/RESULTS.md shows: the demo run, a small search and a comparison.

Runs three things with the lab's CLI, in a work folder (their run folders land in its data/):
  1. the demo, `slm-lab run benchmark/ppo/ppo_cartpole.json ppo_cartpole train`;
  2. a second library spec on the same env and frame budget, a2c_gae_cartpole;
  3. a small search of sarsa_epsilon_greedy_cartpole (gamma by choice, lr loguniform);
then `slm-lab compare` of 1 and 2, and copies the PNGs (and a text summary of the numbers)
into --out under fixed names. --frames / --sessions / --trials shrink every run (the test
runs it tiny); without them the runs are the library's, the search cut to 20k frames, 2
sessions and 6 trials.

    python scripts/results_gallery.py --out docs/results            # about 10 min on 2 cores
    python scripts/results_gallery.py --out /tmp/g --frames 600 --sessions 2 --trials 2
    python scripts/results_gallery.py --demo-run data/ppo_cartpole_2026_01_01_120000
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

DEMO = ("benchmark/ppo/ppo_cartpole.json", "ppo_cartpole")
OTHER = ("benchmark/a2c/a2c_gae_cartpole.json", "a2c_gae_cartpole")
SEARCH = ("benchmark/sarsa/sarsa_cartpole.json", "sarsa_epsilon_greedy_cartpole")
DEMO_FRAMES = 100_000  # the demo's budget; the second spec runs the same, so the two compare
SEARCH_SETS = {"env.max_frame": 20_000, "meta.max_session": 2, "meta.max_trial": 6}


def lab(work: Path, *args: str) -> str:
    """Run `slm-lab ARGS` in `work`; its stdout (the run's summary), or exit with its error."""
    result = subprocess.run([sys.executable, "-m", "slm_lab.cli", *args], cwd=work, capture_output=True, text=True)
    if result.returncode != 0:
        sys.exit(f"slm-lab {' '.join(args)} failed:\n{result.stderr[-3000:]}")
    return result.stdout


def run(work: Path, spec: tuple[str, str], mode: str, sets: dict) -> tuple[Path, str]:
    """One lab run; (its run folder, its printed summary)."""
    before = set(work.joinpath("data").glob(f"{spec[1]}_*"))
    out = lab(work, "run", *spec, mode, *[a for k, v in sets.items() for a in ("--set", f"{k}={v}")])
    (run_dir,) = set(work.joinpath("data").glob(f"{spec[1]}_*")) - before
    return run_dir, out


def shrink(sets: dict, args: argparse.Namespace) -> dict:
    """The run's --set pairs with --frames / --sessions / --trials applied."""
    for key, value in (("env.max_frame", args.frames), ("meta.max_session", args.sessions),
                       ("meta.max_trial", args.trials)):
        if value is not None and (key != "meta.max_trial" or key in sets):
            sets = {**sets, key: value}
    return sets


def _summary(run_dir: Path) -> str:
    """The summary lines a train run prints, from its trial metrics."""
    from slm_lab.experiment.analysis import format_summary
    from slm_lab.experiment.run_data import RunDir
    from slm_lab.lib import util

    metrics = util.read_json(RunDir(run_dir).trial_metrics(RunDir.prename(DEMO[1], 0), top=True))
    headline, *rest = format_summary(metrics, ("final_return", "total_reward_ma", "strength", "stability",
                                               "consistency"))
    return "\n".join([f"{DEMO[1]} done: {headline}", *(f"  {line}" for line in rest)])


def gallery(out: Path, work: Path, args: argparse.Namespace) -> dict[str, Path]:
    """Run everything in `work`, copy the graphs into `out`; returns name → copied file."""
    from slm_lab.experiment.run_data import RunDir

    if args.demo_run:  # a finished demo run: its summary is rebuilt by retro
        demo = args.demo_run.resolve()
        lab(work, "retro", str(demo))
        demo_text = _summary(demo)
    else:
        demo, demo_text = run(work, DEMO, "train", shrink({}, args))
    other, other_text = run(work, OTHER, "train", shrink({"env.max_frame": DEMO_FRAMES}, args))
    search, _ = run(work, SEARCH, "search", shrink(SEARCH_SETS, args))
    profile = work / "compare_performance_profile.png"
    compare_text = lab(work, "compare", str(demo), str(other), "--out", str(profile))
    demo_run, search_run = RunDir(demo), RunDir(search)
    graphs = {
        "demo_trial_graph.png": demo_run.trial_graph(RunDir.prename(DEMO[1], 0)),
        "demo_session_graph.png": demo_run.session_graph(RunDir.prename(DEMO[1], 0, 0), "eval"),
        "search_experiment_graph.png": search_run.experiment_graph(SEARCH[1]),
        "search_multi_trial_graph.png": search_run.multi_trial_graph(SEARCH[1]),
        "compare_performance_profile.png": profile,
    }
    out.mkdir(parents=True, exist_ok=True)
    for name, src in graphs.items():
        shutil.copyfile(src, out / name)
    summary = "\n".join(["$ slm-lab run " + " ".join(DEMO) + " train", demo_text.strip(), "",
                         f"$ slm-lab run {' '.join(OTHER)} train --set env.max_frame={DEMO_FRAMES}",
                         other_text.strip(), "", f"$ slm-lab compare {demo.name} {other.name}",
                         compare_text.strip(), ""])
    # run folders are the work folder's: the summary names them without it
    (out / "summary.txt").write_text(summary.replace(f"{work}/", "").replace(str(work), "."))
    return {name: out / name for name in graphs}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("docs/results"), help="folder for the PNGs")
    parser.add_argument("--work", type=Path, help="work folder for the runs (default: a temporary one)")
    parser.add_argument("--demo-run", type=Path, help="a finished run folder of the demo, used instead of running it")
    parser.add_argument("--frames", type=int, help="env.max_frame of every run")
    parser.add_argument("--sessions", type=int, help="meta.max_session of every run")
    parser.add_argument("--trials", type=int, help="meta.max_trial of the search")
    args = parser.parse_args(argv)
    out = args.out.resolve()
    with tempfile.TemporaryDirectory(prefix="slm_gallery_") as tmp:
        work = (args.work or Path(tmp)).resolve()
        work.mkdir(parents=True, exist_ok=True)
        for name, path in gallery(out, work, args).items():
            print(f"{name}: {path.stat().st_size // 1024} KiB")


if __name__ == "__main__":
    main()
