"""Analysis from a run folder's files alone: retro-analysis, the experiment analysis, overlays.

Everything here reads what runs wrote (spec JSONs, session dataframes, search trial records),
so a finished or interrupted run folder's metrics and graphs can be regenerated at any time.
"""

from __future__ import annotations

import json
import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from slm_lab.experiment import analysis
from slm_lab.experiment.control import Trial
from slm_lab.experiment.random_baseline import get_random_baseline
from slm_lab.experiment.run_data import RunDir
from slm_lab.lib import logger, plot, util
from slm_lab.lib.error import LabError
from slm_lab.spec import load_spec_dict

log = logger.get_logger(__name__)
KEEP_MODELS = 3  # the best trials of an experiment keep their model files
EXPERIMENT_METRICS = ["strength", "max_strength", "final_return", "total_reward_ma",
                      "sample_efficiency", "stability", "consistency"]


def find_spec_name(run_dir: RunDir) -> str:
    """The spec name of a run folder, from its top-level `{spec_name}_spec.json`."""
    for path in sorted(run_dir.root.glob("*_spec.json")):
        # trial and session spec files hold the same spec name, so they fail the filename check
        names = [k for k in util.read_json(path) if not k.startswith("_")]
        if len(names) == 1 and path.name == f"{names[0]}_spec.json":
            return names[0]
    raise LabError(f"{run_dir.root} is not a run folder: no {{spec_name}}_spec.json in it")


def trial_indices(run_dir: RunDir, spec_name: str) -> list[int]:
    pattern = re.compile(rf"{re.escape(spec_name)}_t(\d+)_spec\.json")
    return sorted(int(m.group(1)) for p in run_dir.root.iterdir() if (m := pattern.fullmatch(p.name)))


def _session_eval_paths(run_dir: RunDir, prename: str) -> dict[int, Path]:
    pattern = re.compile(rf"{re.escape(prename)}_s(\d+)_session_df_eval\.csv")
    return {int(m.group(1)): p for p in sorted(run_dir.root.joinpath("info").iterdir())
            if (m := pattern.fullmatch(p.name))}


def analyse_trial(run_dir: RunDir, spec_name: str, trial: int) -> dict | None:
    """Recompute trial T's session and trial metrics and graphs; None if no session has data."""
    prename = RunDir.prename(spec_name, trial)
    spec = load_spec_dict(util.read_json(run_dir.path("", f"{prename}_spec.json"))[spec_name])
    eval_paths = {s: p for s, p in _session_eval_paths(run_dir, prename).items() if p.stat().st_size}
    if not eval_paths:
        return None
    random_return = get_random_baseline(spec.env.name)
    session_metrics = {}
    for s, path in eval_paths.items():
        session = f"{prename}_s{s}"
        metrics = analysis.calc_session_metrics(pd.read_csv(path), random_return)
        util.atomic_write_json(run_dir.path("info", f"{session}_session_metrics_scalar.json"), metrics)
        for kind in ("train", "eval"):
            df_path = run_dir.path("info", f"{session}_session_df_{kind}.csv")
            if df_path.exists():
                plot.plot_session(pd.read_csv(df_path), run_dir.path("graph", f"{session}_session_graph_{kind}.png"),
                                  f"{session} ({kind})")
        session_metrics[s] = metrics
    return Trial(spec, run_dir, trial=trial)._analyse(session_metrics)


def trial_mean_curve(run_dir: RunDir, prename: str) -> pd.DataFrame | None:
    """The mean ± std total_reward_ma curve over a trial's sessions (None without data)."""
    dfs = [pd.read_csv(p) for p in _session_eval_paths(run_dir, prename).values() if p.stat().st_size]
    return plot.trial_curve(dfs) if dfs else None


def _records(run_dir: RunDir, spec_name: str) -> list[dict]:
    pattern = f"{spec_name}_t*_search_trial.json"
    return sorted((util.read_json(p) for p in run_dir.root.joinpath("info").glob(pattern)),
                  key=lambda r: r["trial"])


def _trial_metrics(run_dir: RunDir, spec_name: str, record: dict) -> dict:
    """A trial's metrics; a trial stopped early (ASHA) is analysed from the data it has."""
    t = record["trial"]
    path = run_dir.path("info", f"{RunDir.prename(spec_name, t)}_trial_metrics_scalar.json")
    if record["status"] != "done" and run_dir.path("", f"{RunDir.prename(spec_name, t)}_spec.json").exists():
        return analyse_trial(run_dir, spec_name, t) or {}
    return util.read_json(path) if path.exists() else {}


def experiment_df(run_dir: RunDir, spec_name: str) -> pd.DataFrame:
    """One row per trial: its searched values, status, error and metrics; strongest first."""
    rows = []
    for record in _records(run_dir, spec_name):
        if record["status"] == "running":  # the search is over: Tune stopped it before the end
            record["status"] = "stopped"
            util.atomic_write_json(run_dir.path("info", f"{RunDir.prename(spec_name, record['trial'])}"
                                                "_search_trial.json"), record)
        metrics = _trial_metrics(run_dir, spec_name, record)
        values = {k: json.dumps(v) if isinstance(v, (list, dict)) else v for k, v in record["values"].items()}
        rows.append({"trial": record["trial"], **values, "status": record["status"], "error": record["error"],
                     **{k: metrics.get(k, np.nan) for k in analysis.TRIAL_METRICS}})
    df = pd.DataFrame(rows)
    if df.empty:
        raise LabError(f"{run_dir.root}: no search trial records in info/; is it a search run?")
    df[analysis.TRIAL_METRICS] = df[analysis.TRIAL_METRICS].astype(float)
    return df.sort_values("strength", ascending=False, na_position="last", kind="stable").reset_index(drop=True)


def analyse_experiment(run_dir: RunDir, spec_name: str) -> pd.DataFrame:
    """The experiment dataframe (CSV in info/), the experiment and multi-trial graphs; the
    `KEEP_MODELS` strongest trials keep their models, the others' model files are removed."""
    df = experiment_df(run_dir, spec_name)
    util.atomic_write_csv(df, run_dir.path("info", f"{spec_name}_experiment_df.csv"))
    variables = list(df.columns[1:df.columns.get_loc("status")])  # between trial and status
    measured = df[df["strength"].notna()]
    graph = f"{spec_name}_experiment_graph.png"
    plot.plot_experiment(measured, variables, EXPERIMENT_METRICS, run_dir.path("graph", graph),
                         f"{spec_name}: {len(measured)} of {len(df)} trials with results")
    util.atomic_copy(run_dir.path("graph", graph), run_dir.path("", graph))
    curves = {f"t{t}": c for t in df["trial"]
              if (c := trial_mean_curve(run_dir, RunDir.prename(spec_name, t))) is not None}
    plot.plot_multi_trial(curves, run_dir.path("graph", f"{spec_name}_multi_trial_graph_mean_returns_ma.png"),
                          f"{spec_name}: all trials")
    _prune_models(run_dir, spec_name, df)
    failed = df[df["status"] == "failed"]
    for _, row in failed.iterrows():
        log.warning(f"{spec_name} trial {row['trial']} failed: {row['error']}")
    return df


def _prune_models(run_dir: RunDir, spec_name: str, df: pd.DataFrame) -> None:
    for t in df["trial"].iloc[KEEP_MODELS:]:
        for path in run_dir.root.joinpath("model").glob(f"{RunDir.prename(spec_name, t)}_*"):
            path.unlink()


def retro_analyse(root: str | Path) -> dict:
    """Regenerate a run folder's session, trial (and experiment) metrics and graphs from its files."""
    run_dir = RunDir(root)
    if not run_dir.root.joinpath("info").is_dir():
        raise LabError(f"{root} is not a run folder (no info/ in it)")
    spec_name = find_spec_name(run_dir)
    trials = {t: analyse_trial(run_dir, spec_name, t) for t in trial_indices(run_dir, spec_name)}
    summary = {"spec_name": spec_name, "trials": {t: m for t, m in trials.items() if m is not None}}
    if _records(run_dir, spec_name):
        summary["experiment_df"] = analyse_experiment(run_dir, spec_name)
    return summary


def plot_runs(roots: Sequence[str | Path], path: str | Path, title: str | None = None) -> int:
    """Overlay the mean total_reward_ma curve of every trial of every run folder in one PNG;
    returns how many curves were drawn."""
    curves = {}
    for root in roots:
        run_dir = RunDir(root)
        if not run_dir.root.joinpath("info").is_dir():
            raise LabError(f"{root} is not a run folder (no info/ in it)")
        spec_name = find_spec_name(run_dir)
        for t in trial_indices(run_dir, spec_name):
            curve = trial_mean_curve(run_dir, RunDir.prename(spec_name, t))
            if curve is not None:
                curves[f"{run_dir.root.name} t{t}"] = curve
    if not curves:
        raise LabError("no trial curves in the run folders given")
    plot.plot_multi_trial(curves, path, title or f"{len(curves)} trials")
    return len(curves)
