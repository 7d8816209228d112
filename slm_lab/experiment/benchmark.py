"""The benchmark almanac: `slm-lab benchmark` collects finished train runs into docs/BENCHMARKS.md.

For every (spec file, spec name) it takes the newest *full* train run found under the data
folders: a run whose top-level spec records `mode: train` (dev and search runs are skipped, see
lab.py), with no dotted `--set` override (such a run is not the library's spec as it stands),
whose trial 0 finished (`{spec_name}_t0_trial_metrics_scalar.json`) at the spec's `max_frame`.
Each row gives the trial's `total_reward_ma` (the mean over sessions, the original's figure), the
interquartile mean of the sessions' `total_reward_ma` with its 95% stratified bootstrap interval
(analysis.calc_intervals), `final_return`, the frame budget, the sessions,
the wall time (the slowest session's last `wall_t`; sessions run side by side) and the machine
the run recorded (`_run.machine`, run_data.machine_info). Tables are grouped by env family;
each trial graph is copied beside the page and linked. A spec with no run under the data
folders keeps the row (and graph) the page already had.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path

import pandas as pd

from slm_lab.experiment.run_data import RunDir, machine_info
from slm_lab.lib import logger, util
from slm_lab.spec.loader import SPEC_DIR, read_spec_file

log = logger.get_logger(__name__)
FAMILIES = ("Classic control", "Box2D", "MuJoCo", "Atari", "Other")
_ENTRY_FAMILIES = {"gymnasium.envs.classic_control": "Classic control", "gymnasium.envs.box2d": "Box2D",
                   "gymnasium.envs.mujoco": "MuJoCo", "ale_py": "Atari"}
_CLASSIC = re.compile(r"(CartPole|Acrobot|MountainCar|MountainCarContinuous|Pendulum)-v\d+")
_BOX2D = re.compile(r"(LunarLander|LunarLanderContinuous|BipedalWalker|BipedalWalkerHardcore|CarRacing)-v\d+")
_MUJOCO = re.compile(r"(Ant|HalfCheetah|Hopper|Humanoid|HumanoidStandup|InvertedDoublePendulum|"
                     r"InvertedPendulum|Pusher|Reacher|Swimmer|Walker2d)-v\d+")
_ATARI = re.compile(r"(ALE/.+-v\d+|.+NoFrameskip-v\d+|.+Deterministic-v\d+|.+-ram(NoFrameskip)?-v\d+)")


@dataclass
class BenchmarkRow:
    spec_file: str
    spec_name: str
    algorithm: str
    agent: str
    env: str
    max_frame: int
    sessions: int
    total_reward_ma: float
    ma_interval: tuple[float, float, float]  # IQM over sessions, 95% CI low, high
    final_return: float
    wall_s: float | None
    machine: dict | None
    run_dir: Path
    graph: Path | None
    ts: str

    @property
    def family(self) -> str:
        return env_family(self.env)


def env_family(env_id: str) -> str:
    """Classic control, Box2D, MuJoCo, Atari or Other, by gymnasium's entry point or the id's form."""
    import gymnasium as gym

    spec = gym.registry.get(env_id)
    if spec is not None and isinstance(spec.entry_point, str):
        for prefix, family in _ENTRY_FAMILIES.items():
            if spec.entry_point.startswith(prefix):
                return family
    for pattern, family in ((_CLASSIC, "Classic control"), (_BOX2D, "Box2D"), (_MUJOCO, "MuJoCo"),
                            (_ATARI, "Atari")):
        if pattern.fullmatch(env_id):
            return family
    return "Other"


@dataclass
class PageRow:
    """A row of the page as it stands, kept as written while no run of its spec is at hand
    (a fresh clone, or old run folders deleted): the page is the record of the runs."""
    spec_file: str
    spec_name: str
    family: str
    line: str
    graph: str | None  # its graph's file name


_PAGE_ROW = re.compile(r"^\| `(?P<name>[^`]+)` \(`(?P<file>[^`]+)`\) \|")
_HEADER = ["spec", "algorithm", "env", "frames", "sessions", "total_reward_ma", "IQM [95% CI]", "final_return",
           "wall time", "machine", "graph"]
_GRAPH_LINK = re.compile(r"\[curve\]\((?P<path>[^)]+)\) \|$")


def read_page(page: Path) -> list[PageRow]:
    """The rows of an almanac page write_page wrote, with the env family of their section."""
    rows: list[PageRow] = []
    family = None
    for line in page.read_text().splitlines() if page.exists() else []:
        if line.startswith("## "):
            family = line[3:]
        elif family in FAMILIES and (m := _PAGE_ROW.match(line)):
            link = _GRAPH_LINK.search(line)
            rows.append(PageRow(m["file"], m["name"], family, _with_interval_cell(line),
                                Path(link["path"]).name if link else None))
    return rows


def _with_interval_cell(line: str) -> str:
    """A row of a page written before the interval column, with `–` in that column (its run
    folder, which holds the sessions' figures, is not at hand)."""
    cells = line.split(" | ")
    if len(cells) == len(_HEADER) - 1:
        cells.insert(_HEADER.index("IQM [95% CI]"), "–")
    return " | ".join(cells)


def _spec_file_label(spec_file: str | None) -> str:
    """A spec file as a reader would type it: relative to slm_lab/spec/ or the cwd when inside."""
    if not spec_file:
        return "?"
    path = Path(spec_file)
    parts = path.resolve().parts
    for i in range(len(parts) - 2):  # the original lab's libraries, wherever a user keeps them
        if parts[i] == "specs" and parts[i + 1] in ("book", "v5"):
            return f"original {parts[i + 1]}: " + "/".join(parts[i + 2:])
    for base, prefix in ((SPEC_DIR, "slm_lab/spec/"), (Path.cwd(), "")):
        try:
            return prefix + path.resolve().relative_to(base.resolve()).as_posix()
        except ValueError:
            continue
    return Path(os.path.relpath(path.resolve(), Path.cwd().resolve())).as_posix()


def _is_override(key: str) -> bool:
    return "." in key


def _wall_time(run_dir: Path, prename: str, sessions: list[int]) -> float | None:
    """The slowest session's last wall_t (s), from the eval (else train) session dataframes."""
    walls = []
    for s in sessions:
        for kind in ("eval", "train"):
            path = RunDir(run_dir).session_df(f"{prename}_s{s}", kind)
            if path.exists():
                df = pd.read_csv(path, usecols=lambda c: c == "wall_t")
                if "wall_t" in df and len(df):
                    walls.append(float(df["wall_t"].iloc[-1]))
                    break
    return max(walls) if walls else None


def _read_run(run_dir: Path) -> tuple[BenchmarkRow | None, str]:
    """(row, "") or (None, why the folder is left out)."""
    name = RunDir.split_name(run_dir.name)
    if name is None:
        return None, "not a run folder"
    spec_name, ts = name
    files, prename = RunDir(run_dir), RunDir.prename(spec_name, 0)
    spec_path, metrics_path = files.spec_file(spec_name), files.trial_metrics(prename, top=True)
    if not spec_path.exists():
        return None, "not a run folder"
    try:
        saved = util.read_json(spec_path)
        run, spec = saved.get("_run", {}), saved[spec_name]
    except (ValueError, KeyError, OSError):
        return None, "unreadable spec"
    mode = run.get("mode")
    if mode != "train":
        return None, f"{mode} mode" if mode else "no recorded mode"
    if any(_is_override(k) for k in run.get("sets", {})):
        return None, "--set overrides"
    if not metrics_path.exists():
        return None, "unfinished"
    metrics = util.read_json(metrics_path)
    max_frame = int(spec["env"]["max_frame"])
    if metrics.get("frame") is None or metrics["frame"] < max_frame:
        return None, "unfinished"
    sessions = metrics.get("sessions") or list(range(int(metrics.get("num_sessions", spec["meta"]["max_session"]))))
    graph = files.trial_graph(prename, top=True)
    return BenchmarkRow(
        spec_file=_spec_file_label(spec.get("spec_file")), spec_name=spec_name,
        algorithm=spec["agent"]["algorithm"]["name"], agent=spec["agent"]["name"], env=spec["env"]["name"],
        max_frame=max_frame, sessions=len(sessions), total_reward_ma=_num(metrics.get("total_reward_ma")),
        ma_interval=tuple(_num(metrics.get(f"total_reward_ma_{k}")) for k in ("iqm", "ci_low", "ci_high")),
        final_return=_num(metrics.get("final_return")), wall_s=_wall_time(run_dir, prename, sessions),
        machine=run.get("machine"), run_dir=run_dir, graph=graph if graph.exists() else None,
        ts=ts), ""


def _num(value) -> float:
    return float("nan") if value is None else float(value)


def collect(data_dirs: list[str | Path]) -> list[BenchmarkRow]:
    """The newest full train run of each (spec file, spec name) under the data folders."""
    newest: dict[tuple[str, str], BenchmarkRow] = {}
    skipped: dict[str, int] = {}
    for data_dir in data_dirs:
        data_dir = Path(data_dir)
        if not data_dir.is_dir():
            log.warning(f"benchmark: no folder {data_dir}")
            continue
        for run_dir in sorted(p for p in data_dir.iterdir() if p.is_dir()):
            row, reason = _read_run(run_dir)
            if row is None:
                skipped[reason] = skipped.get(reason, 0) + 1
                log.debug(f"benchmark: skip {run_dir}: {reason}")
                continue
            key = (row.spec_file, row.spec_name)
            if key not in newest or _order(row) > _order(newest[key]):
                newest[key] = row
    if skipped:
        log.info("benchmark: left out " + ", ".join(f"{n} ({reason})" for reason, n in sorted(skipped.items())))
    return sorted(newest.values(), key=lambda r: (FAMILIES.index(r.family), r.spec_file, r.spec_name))


def _order(row: BenchmarkRow) -> tuple[str, int]:
    """Newest last: the run folder's timestamp, then the index two runs of one second get."""
    stamp, index = row.ts[:17], row.ts[18:]
    return stamp, int(index) if index else 0


def format_wall(seconds: float | None) -> str:
    if seconds is None or not math.isfinite(seconds):
        return "?"
    seconds = round(seconds)
    if seconds < 60:
        return f"{seconds} s"
    if seconds < 3600:
        return f"{seconds // 60} min {seconds % 60:02d} s"
    return f"{seconds // 3600} h {seconds % 3600 // 60:02d} min"


def format_machine(machine: dict | None) -> str:
    if not machine:
        return "not recorded"
    text = f"{machine.get('cpu', '?')}, {machine.get('cores', '?')} cores"
    if machine.get("gpus"):
        text += ", " + " + ".join(machine["gpus"])
    return text


def _fmt(x: float) -> str:
    return "?" if not math.isfinite(x) else f"{x:.4g}" if abs(x) < 1000 else f"{x:.0f}"


def _fmt_interval(interval: tuple[float, float, float]) -> str:
    """`480 [455, 500]`; the IQM alone with one session (no spread to resample), `–` without it."""
    value, low, high = interval
    if not math.isfinite(value):
        return "–"
    return _fmt(value) if not math.isfinite(low) else f"{_fmt(value)} [{_fmt(low)}, {_fmt(high)}]"


def _graph_names(rows: list[BenchmarkRow], kept: list[PageRow]) -> dict[int, str]:
    """A distinct file name per row's graph: the spec name, plus a slug of the spec file's path
    where two spec files have a spec of the same name; none a kept row's graph has."""
    counts: dict[str, int] = {}
    for row in [*rows, *kept]:
        counts[row.spec_name] = counts.get(row.spec_name, 0) + 1
    taken = {k.graph for k in kept}
    names: dict[int, str] = {}
    for i, row in enumerate(rows):
        base = row.spec_name
        if counts[row.spec_name] > 1:
            label = row.spec_file.removeprefix("slm_lab/spec/").rpartition(".")[0] or row.spec_file
            base += "__" + re.sub(r"[^A-Za-z0-9_-]+", "-", label).strip("-")
        name, n = base, 1
        while f"{name}_trial_graph.png" in {*names.values(), *taken}:
            n += 1
            name = f"{base}_{n}"
        names[i] = f"{name}_trial_graph.png"
    return names


def write_page(rows: list[BenchmarkRow], out: str | Path, graph_dir: str | Path | None = None,
               kept: list[PageRow] = ()) -> Path:
    """docs/BENCHMARKS.md: one table per env family; trial graphs copied into `graph_dir`.

    `kept` rows (specs with no run in `rows`) are written as they were, with their graphs.
    """
    out = Path(out)
    graph_dir = Path(graph_dir) if graph_dir is not None else out.parent / "benchmarks"
    graph_dir.mkdir(parents=True, exist_ok=True)
    kept = list(kept)
    names = _graph_names(rows, kept)
    written: set[str] = {k.graph for k in kept if k.graph}
    lines = [
        "# Benchmarks",
        "",
        "Generated by `slm-lab benchmark` from the run folders under `data/` (do not edit by hand: rerun "
        "the command). Each row is the newest full `train` run of a spec (dev and search runs, runs "
        "with `--set` overrides of spec keys and unfinished runs are left out): the trial's "
        "`total_reward_ma` (mean over sessions of the moving average of the last 100 checkpoint "
        "returns, the original lab's figure), the interquartile mean of the sessions' "
        "`total_reward_ma` with its 95% stratified bootstrap interval (`–` for rows written before "
        "the lab recorded it; with 4 sessions the interval is wide, see docs/RESULTS.md), "
        "`final_return` (return at the last checkpoint), the frame budget per session, "
        "the number of sessions (seeds), the wall time of the slowest session (sessions run side by "
        "side) and the machine the run recorded. A spec with no run under the data folders keeps "
        "the row this page had.",
        "",
        "To add or refresh a row: `slm-lab run SPEC_FILE SPEC_NAME train`, then `slm-lab benchmark`.",
        "",
        f"Page generated on {datetime.now().strftime('%Y-%m-%d')} on {format_machine(machine_info())}.",
        "",
    ]
    if not rows and not kept:
        lines += ["No full train run was found yet.", ""]
    for family in FAMILIES:
        family_lines = [((r.spec_file, r.spec_name), _row_line(r, names[i], graph_dir, out, written))
                        for i, r in enumerate(rows) if r.family == family]
        family_lines += [((k.spec_file, k.spec_name), k.line) for k in kept if k.family == family]
        if not family_lines:
            continue
        lines += [f"## {family}", "",
                  "| " + " | ".join(_HEADER) + " |",
                  "|---|---|---|---:|---:|---:|---:|---:|---:|---|---|"]
        lines += [line for _, line in sorted(family_lines)]
        lines.append("")
    util.atomic_write_text(out, "\n".join(lines))
    _remove_stale_graphs(graph_dir, written)
    return out


def _row_line(row: BenchmarkRow, graph_name: str, graph_dir: Path, out: Path, written: set[str]) -> str:
    """The table line of a run; copies its trial graph beside the page as `graph_name`."""
    link = "–"
    if row.graph is not None:
        target = graph_dir / graph_name
        util.atomic_copy(row.graph, target)
        written.add(target.name)
        link = f"[curve]({Path(os.path.relpath(target, out.parent)).as_posix()})"
    algo = row.algorithm if row.agent == row.algorithm else f"{row.algorithm} ({row.agent})"
    return (f"| `{row.spec_name}` (`{row.spec_file}`) | {algo} | {row.env} | {row.max_frame:,} | "
            f"{row.sessions} | {_fmt(row.total_reward_ma)} | {_fmt_interval(row.ma_interval)} | "
            f"{_fmt(row.final_return)} | "
            f"{format_wall(row.wall_s)} | {format_machine(row.machine)} | {link} |")


def _remove_stale_graphs(graph_dir: Path, keep: set[str]) -> None:
    """Graphs of rows no longer on the page would linger in the repo: remove them."""
    for path in graph_dir.glob("*_trial_graph.png"):
        if path.name not in keep:
            path.unlink()


def _in_library(row: PageRow) -> bool:
    """False for a kept row of the lab's own library whose spec is gone from its file (renamed or
    removed): the page would list a command that no longer runs."""
    if not row.spec_file.startswith("slm_lab/spec/"):
        return True
    path = SPEC_DIR / row.spec_file.removeprefix("slm_lab/spec/")
    if path.exists() and row.spec_name in read_spec_file(path):
        return True
    log.info(f"benchmark: drop the row of {row.spec_name} ({row.spec_file}): no such spec in the library now")
    return False


def benchmark(data_dirs: list[str | Path], out: str | Path = "docs/BENCHMARKS.md",
              graph_dir: str | Path | None = None) -> list[BenchmarkRow]:
    """Collect the runs and write the page; returns its rows."""
    rows = collect(data_dirs)
    have = {(r.spec_file, r.spec_name) for r in rows}
    kept = [k for k in read_page(Path(out)) if (k.spec_file, k.spec_name) not in have and _in_library(k)]
    write_page(rows, out, graph_dir, kept)
    log.info(f"benchmark: {len(rows)} spec(s) from runs, {len(kept)} row(s) kept from the page → {out}")
    return rows
