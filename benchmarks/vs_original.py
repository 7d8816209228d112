"""Learning parity measured against the original SLM Lab itself: one spec file, both labs.

    python benchmarks/vs_original.py SPEC_FILE SPEC_NAME --original-python PATH
        [--sessions N] [--frames F] [--seed S] [--set VAR=VALUE ...] [--timeout SECONDS]
    python benchmarks/vs_original.py --read-only RUN_OURS RUN_ORIGINAL

The first form trains SPEC_NAME of SPEC_FILE as a `train` trial in this lab, then in the
original lab (kengz/SLM-Lab v5.3), one after the other; the second only reads two finished
run folders. Either way it prints, per lab, each session's `total_reward_ma` and
`final_return`, the trial figures, their interquartile mean with a 95% bootstrap interval,
the probability that a session of ours scores above one of the original's with its interval
(slm_lab/lib/stats.py), and the wall times, and it draws both labs' session curves on one
graph.

The original is not installed, imported or depended on here: PATH is the python of an
install of it (its checkout and environment; `bash benchmarks/install_original.sh DIR` makes
one, PATH is then DIR/venv/bin/python), run as a separate process through
its own command line (`slm-lab run SPEC_FILE SPEC_NAME train`). That command line differs
from ours in what it can be told:
- it reads SPEC_FILE relative to `slm_lab/spec/` under its working directory, so the file is
  placed there, in a working folder of this script, and run from it;
- its `-s VAR=VALUE` only fills `${VAR}` placeholders, so --sessions and --frames are written
  into that copy of the spec (ours gets them as `--set meta.max_session=N --set
  env.max_frame=F`); --set VAR=VALUE goes to both labs and fills placeholders in both;
- it draws each session's seed from the clock, so --seed reaches ours only
  (`meta.random_seed`: session s gets seed + s · num_envs);
- it writes its run folder under its own source folder (`data/` beside its `slm_lab/`);
- by default it gives every session as many torch threads as the machine has cores (ours
  shares the cores out among the sessions); --original-threads N runs it with its own
  `--no-optimize-perf` and OMP_NUM_THREADS=N instead, e.g. 1 for 4 sessions on 2 cores as
  ours does (an oversubscribed, shared machine makes every tiny op wait on its threads).
Both labs run their sessions side by side in processes, so a trial's wall time is that of
its slowest session; the process wall time (start-up included) is printed too.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from slm_lab.experiment import analysis  # noqa: E402  (after the repo is on the path)
from slm_lab.experiment.random_baseline import get_random_baseline  # noqa: E402
from slm_lab.experiment.run_data import RunDir  # noqa: E402
from slm_lab.lib import plot, stats, util  # noqa: E402
from slm_lab.spec.loader import read_spec_file  # noqa: E402

METRICS = ("total_reward_ma", "final_return")
LAB_COLORS = {"ours": "tab:blue", "original": "tab:orange"}
ORIGINAL_CLI = "from slm_lab.cli import cli; cli()"  # what its `slm-lab` console script calls
ORIGINAL_ROOT = "from slm_lab import ROOT_DIR; print(ROOT_DIR)"  # where its data/ folder goes


class ParityError(Exception):
    """A one-line reason the comparison cannot go on (bad folder, failed run)."""


@dataclass
class LabRun:
    """One lab's trial 0 of a run folder, read into the figures both labs are compared on."""
    lab: str
    root: Path
    spec_name: str
    spec: dict
    sessions: list[int]
    dfs: list[pd.DataFrame]  # each session's checkpoint rows (frame, wall_t, total_reward, ...)
    scores: dict[str, np.ndarray]  # METRICS → one value per session
    trial: dict[str, float]  # the lab's own trial figures, as its trial file holds them
    seeds: list[int] | None = None
    process_wall_s: float | None = None  # measured around the lab's command, when this script ran it
    notes: list[str] = field(default_factory=list)

    @property
    def session_wall_s(self) -> float:
        """The slowest session's last `wall_t`: sessions run side by side in both labs."""
        return max(float(df["wall_t"].iloc[-1]) for df in self.dfs)


def _session_files(info: Path, prename: str, suffix: str) -> dict[int, Path]:
    pattern = re.compile(rf"{re.escape(prename)}_s(\d+)_{re.escape(suffix)}$")
    found = {int(m.group(1)): p for p in info.iterdir() if (m := pattern.match(p.name))}
    if not found:
        raise ParityError(f"{info} has no {prename}_s*_{suffix}: did the run finish?")
    return dict(sorted(found.items()))


def _trial_spec(root: Path) -> tuple[str, dict]:
    """(spec name, file content) of the run folder's trial-0 spec file."""
    paths = sorted(root.glob("*_t0_spec.json"))
    if len(paths) != 1:
        raise ParityError(f"{root}: expected one *_t0_spec.json in a run folder, found {len(paths)}")
    return paths[0].name.removesuffix("_t0_spec.json"), util.read_json(paths[0])


def _final_return(df: pd.DataFrame) -> float:
    returns = df["total_reward"].dropna()
    return float(returns.iloc[-1]) if len(returns) else float("nan")


def read_ours(root: str | Path) -> LabRun:
    """Our layout: `{name}_t0_spec.json` holds `{"_run": {..., "seeds"}, name: spec}`; per
    session info/`{name}_t0_sK_session_metrics_scalar.json` and `..._session_df_eval.csv`."""
    run = RunDir(root)
    name, content = _trial_spec(run.root)
    prename = RunDir.prename(name, 0)
    dfs = run.session_dfs(prename)
    if not dfs:
        raise ParityError(f"{run.root}: no session dataframe of {prename} in info/: did the run finish?")
    metrics = {s: run.session_metrics(f"{prename}_s{s}") for s in dfs}
    rows = [util.read_json(p) for p in metrics.values()]
    scores = {m: np.array([r[m] for r in rows], dtype=float) for m in METRICS}
    trial = util.read_json(run.trial_metrics(prename, top=True))
    if any(trial[m] is None for m in METRICS):
        raise ParityError(f"{run.root}: no checkpoint of {prename} saw a finished episode, so its trial has no "
                          f"{' or '.join(METRICS)}: give --frames past the spec's meta.eval_frequency and an episode")
    return LabRun("ours", run.root, name, content[name], list(metrics), [pd.read_csv(p) for p in dfs.values()],
                  scores, {m: float(trial[m]) for m in METRICS}, seeds=content.get("_run", {}).get("seeds"))


def read_original(root: str | Path) -> LabRun:
    """The original's layout: `{name}_t0_spec.json` is the spec itself; per session
    info/`{name}_t0_sK_session_metrics_scalar_eval.json` and `..._session_df_eval.csv` (without
    rigorous eval its eval rows are its train rows). It records no `final_return`: that is the
    last checkpoint's return, read from the dataframe as ours computes it."""
    root = Path(root)
    name, spec = _trial_spec(root)
    prename = f"{name}_t0"
    metrics = _session_files(root / "info", prename, "session_metrics_scalar_eval.json")
    dfs = [pd.read_csv(p) for p in _session_files(root / "info", prename, "session_df_eval.csv").values()]
    tr_ma = np.array([util.read_json(p)["total_reward_ma"] for p in metrics.values()], dtype=float)
    scores = {"total_reward_ma": tr_ma, "final_return": np.array([_final_return(df) for df in dfs])}
    trial_file = util.read_json(root / f"{prename}_trial_metrics_scalar.json")
    trial = {"total_reward_ma": float(trial_file["total_reward_ma"]),
             "final_return": float(np.nanmean(scores["final_return"]))}
    return LabRun("original", root, name, spec, list(metrics), dfs, scores, trial,
                  notes=["seeds drawn from the clock", "trial final_return: mean over sessions (not recorded by it)"])


def _fmt(x: float) -> str:
    return "nan" if not np.isfinite(x) else f"{x:.1f}"


def _interval(point: float, low: float, high: float, digits: int = 1) -> str:
    if not np.isfinite(low):
        return f"{point:.{digits}f} [no interval]"
    return f"{point:.{digits}f} [{low:.{digits}f}, {high:.{digits}f}]"


def check_same_trial(ours: LabRun, original: LabRun) -> list[str]:
    """The two runs must be of one env; a differing budget is allowed but said."""
    env = (ours.spec["env"]["name"], original.spec["env"]["name"])
    if env[0] != env[1]:
        raise ParityError(f"the runs are of different envs: ours {env[0]}, original {env[1]}")
    warnings = []
    for what, get in (("max_frame", lambda s: s["env"]["max_frame"]), ("sessions", lambda s: s["meta"]["max_session"])):
        a, b = get(ours.spec), get(original.spec)
        if a != b:
            warnings.append(f"warning: {what} differs: ours {a}, original {b}")
    return warnings


def report(ours: LabRun, original: LabRun) -> list[str]:
    """The printed comparison: sessions, trial figures, IQMs, P(ours > original), walls."""
    algorithm = ours.spec["agent"]["algorithm"]["name"]
    lines = [f"{ours.spec_name}: {algorithm} on {ours.spec['env']['name']}, "
             f"{plot.format_frames(int(ours.spec['env']['max_frame']))} frames",
             *check_same_trial(ours, original)]
    for run in (ours, original):
        about = ([f"seeds {run.seeds}"] if run.seeds else []) + run.notes
        lines.append(f"{run.lab:>8}: {run.root} ({len(run.sessions)} sessions; {'; '.join(about)})")
        for i, s in enumerate(run.sessions):
            lines.append(f"          s{s}: total_reward_ma {_fmt(run.scores['total_reward_ma'][i]):>6}  "
                         f"final_return {_fmt(run.scores['final_return'][i]):>6}  wall {run.dfs[i]['wall_t'].iloc[-1]:.0f} s")
        lines.append(f"          trial: total_reward_ma {_fmt(run.trial['total_reward_ma'])}  "
                     f"final_return {_fmt(run.trial['final_return'])}")
        lines.append("          IQM [95% CI]: " + "  ".join(
            f"{m} {_interval(*stats.iqm_interval(run.scores[m]))}" for m in METRICS))
        process = f"; process {run.process_wall_s:.0f} s" if run.process_wall_s is not None else ""
        lines.append(f"          wall: slowest session {run.session_wall_s:.0f} s{process}")
    for m in METRICS:
        p, low, high = stats.improvement_interval([ours.scores[m]], [original.scores[m]])
        lines.append(f"P(ours > original) on {m}: {_interval(p, low, high, 2)}  {verdict(low, high)}")
    lines.append(f"wall ratio ours / original (slowest session): {ours.session_wall_s / original.session_wall_s:.2f}")
    return lines


def verdict(low: float, high: float) -> str:
    """Worse or better only when the interval of P(ours > original) leaves out 0.5."""
    if not np.isfinite(low):
        return "(too few sessions for an interval)"
    if high < 0.5:
        return "→ ours WORSE beyond the interval"
    return "→ ours better beyond the interval" if low > 0.5 else "→ no difference the interval can tell"


def draw(ours: LabRun, original: LabRun, out: str | Path) -> Path:
    """Both labs' session curves on one figure: smoothed checkpoint returns above, the
    compared `total_reward_ma` below; one colour per lab, one line per session."""
    env = ours.spec["env"]["name"]
    info = plot.GraphInfo(f"{ours.spec_name}: this lab vs the original SLM Lab v5.3",
                          ours.spec["agent"]["algorithm"]["name"], env, int(ours.spec["env"]["max_frame"]),
                          len(ours.sessions), get_random_baseline(env), analysis.reward_threshold(env))
    fig, axes = plot.new_figure(2, info.title("session curves"))
    for ax, col, ylabel in ((axes[0, 0], "total_reward", "return (centred moving average)"),
                            (axes[1, 0], "total_reward_ma", "total_reward_ma")):
        for run in (ours, original):
            for i, df in enumerate(run.dfs):
                rows = plot.smoothed_returns(df) if col == "total_reward" else df
                ax.plot(rows["frame"], rows[col], color=LAB_COLORS[run.lab], lw=1, alpha=0.8,
                        label=f"{run.lab} ({len(run.dfs)} sessions)" if i == 0 else None)
        plot.add_references(ax, info)
        ax.set_ylabel(ylabel)
        ax.legend(fontsize="small", loc="lower right")
    axes[1, 0].set_xlabel("frame")
    out = Path(out)
    plot.save(fig, out)
    return out


def original_spec_copy(spec_file: Path, spec_name: str, workdir: Path, sessions: int | None,
                       frames: int | None) -> Path:
    """The spec file where the original reads it (`slm_lab/spec/` under its working folder),
    with --sessions and --frames written in: its command line cannot set spec keys."""
    dest = workdir / "slm_lab" / "spec" / spec_file.name
    dest.parent.mkdir(parents=True, exist_ok=True)
    if sessions is None and frames is None:
        shutil.copyfile(spec_file, dest)
        return dest
    specs = read_spec_file(spec_file)
    spec = specs[spec_name]
    if sessions is not None:
        spec["meta"]["max_session"] = sessions
    if frames is not None:
        spec["env"]["max_frame"] = frames
    is_yaml = dest.suffix.lower() in (".yaml", ".yml")
    dest.write_text(yaml.safe_dump(specs, sort_keys=False) if is_yaml else json.dumps(specs, indent=2) + "\n")
    return dest


def ours_command(python: str, spec_file: Path, spec_name: str, args: argparse.Namespace) -> list[str]:
    keys = {"meta.max_session": args.sessions, "env.max_frame": args.frames, "meta.random_seed": args.seed}
    sets = [*(f"{k}={v}" for k, v in keys.items() if v is not None), *args.set]
    return [python, "-m", "slm_lab.cli", "run", str(spec_file), spec_name, "train",
            *(a for s in sets for a in ("--set", s))]


def original_command(python: str, spec_copy: Path, spec_name: str, args: argparse.Namespace) -> list[str]:
    perf = ["--no-optimize-perf"] if args.original_threads is not None else []
    return [python, "-c", ORIGINAL_CLI, "run", spec_copy.name, spec_name, "train",
            *(a for s in args.set for a in ("-s", s)), *perf]


def _run_logged(cmd: list[str], cwd: Path, env: dict, log_path: Path, timeout: float | None) -> float:
    """Run `cmd` with its output in `log_path`; its wall time. A whole process group is ended
    on timeout, since both labs run their sessions in child processes."""
    start = time.monotonic()
    with open(log_path, "w") as log:
        proc = subprocess.Popen(cmd, cwd=cwd, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
        try:
            code = proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, 15)
            proc.wait()
            raise ParityError(f"{cmd[0]} ran past --timeout {timeout:.0f} s; its output is in {log_path}") from None
    if code != 0:
        raise ParityError(f"{' '.join(cmd[:2])} ... exited {code}; its output is in {log_path}")
    return time.monotonic() - start


def _new_folder(data: Path, spec_name: str, before: set[Path]) -> Path:
    new = sorted(set(data.glob(f"{spec_name}*")) - before) if data.is_dir() else []
    if len(new) != 1:
        raise ParityError(f"expected one new run folder {data}/{spec_name}_*, found {len(new)}")
    return new[0]


def _original_env(threads: int | None = None) -> dict:
    """Our PYTHONPATH would make the original's python import this lab's slm_lab."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    return env if threads is None else {**env, "OMP_NUM_THREADS": str(threads)}


def run_both(args: argparse.Namespace) -> tuple[LabRun, LabRun]:
    spec_file = Path(args.spec_file).resolve()
    work = Path(args.work or f"data/vs_original/{args.spec_name}_{util.get_ts()}").resolve()
    (work / "ours").mkdir(parents=True, exist_ok=True)
    ours_env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(REPO), os.environ.get("PYTHONPATH")]))}
    ours_wall = _run_logged(ours_command(args.ours_python, spec_file, args.spec_name, args), work / "ours",
                            ours_env, work / "ours.log", args.timeout)
    ours = read_ours(_new_folder(work / "ours" / "data", args.spec_name, set()))
    ours.process_wall_s = ours_wall

    copy = original_spec_copy(spec_file, args.spec_name, work / "original", args.sessions, args.frames)
    # asked from its working folder: from ours, `python -c` would find this lab's slm_lab/ first
    root = subprocess.run([args.original_python, "-c", ORIGINAL_ROOT], cwd=work / "original", env=_original_env(),
                          capture_output=True, text=True, check=False)
    if root.returncode != 0:
        raise ParityError(f"{args.original_python} cannot import the original slm_lab: {root.stderr.strip()[-300:]}")
    data = Path(root.stdout.strip().splitlines()[-1]) / "data"
    before = set(data.glob(f"{args.spec_name}*")) if data.is_dir() else set()
    original_wall = _run_logged(original_command(args.original_python, copy, args.spec_name, args),
                                work / "original", _original_env(args.original_threads), work / "original.log",
                                args.timeout)
    original = read_original(_new_folder(data, args.spec_name, before))
    original.process_wall_s = original_wall
    if args.original_threads is not None:
        original.notes.append(f"{args.original_threads} torch thread(s) per session")
    return ours, original


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("spec_file", nargs="?", help="JSON or YAML spec file (a path)")
    parser.add_argument("spec_name", nargs="?", help="name of the spec inside the file")
    parser.add_argument("--original-python", help="the python of your own install of the original SLM Lab")
    parser.add_argument("--ours-python", default=sys.executable, help="the python that runs this lab")
    parser.add_argument("--sessions", type=int, help="sessions per trial in both labs (default: the spec's)")
    parser.add_argument("--frames", type=int, help="env.max_frame in both labs (default: the spec's)")
    parser.add_argument("--seed", type=int, help="our first session's seed (the original's come from the clock)")
    parser.add_argument("--set", action="append", default=[], metavar="VAR=VALUE",
                        help="fill ${VAR} placeholders of the spec file in both labs (repeatable)")
    parser.add_argument("--original-threads", type=int,
                        help="torch threads per session of the original (default: its own choice, all cores)")
    parser.add_argument("--timeout", type=float, help="seconds each lab's trial may run")
    parser.add_argument("--work", help="working folder: our run, the original's spec copy, both logs")
    parser.add_argument("--read-only", nargs=2, metavar=("RUN_OURS", "RUN_ORIGINAL"),
                        help="only read two finished run folders")
    parser.add_argument("--out", help="graph PNG (default: SPEC_NAME_vs_original.png)")
    args = parser.parse_args(argv)
    if args.read_only is None and not (args.spec_file and args.spec_name and args.original_python):
        parser.error("give SPEC_FILE SPEC_NAME --original-python PATH, or --read-only RUN_OURS RUN_ORIGINAL")
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    try:
        if args.read_only:
            ours, original = read_ours(args.read_only[0]), read_original(args.read_only[1])
        else:
            ours, original = run_both(args)
        lines = report(ours, original)
        out = draw(ours, original, args.out or f"{ours.spec_name}_vs_original.png")
    except (ParityError, OSError) as err:
        print(f"vs_original: error: {err}", file=sys.stderr)
        return 2
    print("\n".join([*lines, f"graph: {out}"]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
