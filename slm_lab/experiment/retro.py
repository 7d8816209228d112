"""Analysis from a run folder's files alone: retro-analysis, the experiment analysis, overlays.

Everything here reads what runs wrote (spec JSONs, session dataframes, search trial records),
so a finished or interrupted run folder's metrics and graphs can be regenerated at any time.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

from slm_lab.experiment import analysis
from slm_lab.experiment.run_data import SPEC_SUFFIX, RunDir
from slm_lab.lib import logger, plot, plot_search, util
from slm_lab.lib.error import LabError, did_you_mean
from slm_lab.lib.plot import GraphInfo
from slm_lab.spec.validate import load_spec_dict

log = logger.get_logger(__name__)
KEEP_MODELS = 3  # the best trials of an experiment keep their model files
EXPERIMENT_METRICS = ["strength", "max_strength", "final_return", "total_reward_ma",
                      "sample_efficiency", "stability", "consistency"]
# beside the trial means, the IQM over sessions and its 95% interval of the ranking metric and
# the headline return: how far apart two trials of a search really are
INTERVAL_COLUMNS = [f"{m}_{part}" for m in ("strength", "total_reward_ma") for part in ("iqm", "ci_low", "ci_high")]


def find_spec_name(run_dir: RunDir) -> str:
    """The spec name of a run folder, from its top-level `{spec_name}_spec.json`."""
    for path in sorted(run_dir.root.glob(f"*{SPEC_SUFFIX}")):
        # trial and session spec files hold the same spec name, so they fail the filename check
        names = [k for k in util.read_json(path) if not k.startswith("_")]
        if len(names) == 1 and path == run_dir.spec_file(names[0]):
            return names[0]
    raise LabError(f"{run_dir.root} is not a run folder: no {{spec_name}}_spec.json in it")


def _trial_spec(run_dir: RunDir, spec_name: str, trial: int) -> tuple[dict, dict]:
    """(the trial's spec dict, its `_run` record) from `{prename}_spec.json`."""
    saved = util.read_json(run_dir.spec_file(RunDir.prename(spec_name, trial)))
    return saved[spec_name], saved.get("_run", {})


def session_dfs(run_dir: RunDir, prename: str) -> dict[int, pd.DataFrame]:
    """The eval dataframes a trial's sessions wrote, by session (empty files left out)."""
    return {s: pd.read_csv(p) for s, p in run_dir.session_dfs(prename).items() if p.stat().st_size}


def analyse_trial(run_dir: RunDir, spec_name: str, trial: int) -> dict | None:
    """Recompute trial T's session and trial metrics and graphs; None if no session has data."""
    prename = RunDir.prename(spec_name, trial)
    spec = load_spec_dict(_trial_spec(run_dir, spec_name, trial)[0])
    dfs = session_dfs(run_dir, prename)
    if not dfs:
        return None
    session_metrics = {}
    for s, eval_df in dfs.items():
        session = f"{prename}_s{s}"
        train = run_dir.session_df(session, "train")
        files = {"train": pd.read_csv(train)} if train.exists() else {}
        session_metrics[s] = analysis.save_session_analysis(spec, run_dir, session, {**files, "eval": eval_df})
    return analysis.save_trial_analysis(spec, run_dir, trial, session_metrics)


def missing_data(run_dir: RunDir, spec_name: str, trial: int, record: dict | None) -> list[str]:
    """What a trial's files lack: sessions with no dataframe, or whose data stops before the
    frame budget. A search trial its scheduler stopped early is complete as it is, and one that
    failed is an outcome of the search, in the experiment dataframe with its error."""
    prename = RunDir.prename(spec_name, trial)
    if record is not None and record["status"] == "failed":
        return []
    spec, run = _trial_spec(run_dir, spec_name, trial)
    dfs = session_dfs(run_dir, prename)
    max_frame = spec["env"]["max_frame"]
    num_sessions = len(run.get("seeds") or range(spec["meta"]["max_session"]))
    if spec["meta"].get("distributed"):
        max_frame //= num_sessions  # each Hogwild worker runs its share
    missing = [f"{prename}_s{s}: no session dataframe in info/" for s in range(num_sessions) if s not in dfs]
    if record is None or record["status"] == "done":
        resume = f" (resume with train@{run_dir.root})" if run_dir.resume_files(prename) else ""
        missing += [f"{prename}_s{s}: data stops at frame {int(df['frame'].iloc[-1])} of {max_frame}{resume}"
                    for s, df in dfs.items() if len(df) and df["frame"].iloc[-1] < max_frame]
    return missing


def trial_mean_curve(run_dir: RunDir, prename: str, col: str = "total_reward_ma",
                     band: str = "std") -> pd.DataFrame | None:
    """The mean `col` curve over a trial's sessions with its band (None without data); the
    checkpoint returns (total_reward) are smoothed first, as the graphs draw them."""
    dfs = list(session_dfs(run_dir, prename).values())
    if col == "total_reward":
        dfs = [plot.smoothed_returns(df) for df in dfs]
    return plot.trial_curve(dfs, col, band) if dfs else None


def _records(run_dir: RunDir, spec_name: str) -> list[dict]:
    return sorted((util.read_json(p) for p in run_dir.search_trials(spec_name)), key=lambda r: r["trial"])


def _trial_metrics(run_dir: RunDir, spec_name: str, record: dict) -> dict:
    """A trial's metrics; a trial stopped early (ASHA) is analysed from the data it has."""
    t = record["trial"]
    path = run_dir.trial_metrics(RunDir.prename(spec_name, t))
    if record["status"] != "done" and run_dir.spec_file(RunDir.prename(spec_name, t)).exists():
        return analyse_trial(run_dir, spec_name, t) or {}
    return util.read_json(path) if path.exists() else {}


def experiment_df(run_dir: RunDir, spec_name: str) -> pd.DataFrame:
    """One row per trial: its searched values, status, error and metrics; strongest first."""
    rows, numeric = [], [*analysis.TRIAL_METRICS, *INTERVAL_COLUMNS]
    for record in _records(run_dir, spec_name):
        if record["status"] == "running":  # the search is over: Tune stopped it before the end
            record["status"] = "stopped"
            util.atomic_write_json(run_dir.search_trial(RunDir.prename(spec_name, record["trial"])), record)
        metrics = _trial_metrics(run_dir, spec_name, record)
        values = {k: json.dumps(v) if isinstance(v, (list, dict)) else v for k, v in record["values"].items()}
        rows.append({"trial": record["trial"], **values, "status": record["status"], "error": record["error"],
                     **{k: metrics.get(k, np.nan) for k in numeric}})
    df = pd.DataFrame(rows)
    if df.empty:
        raise LabError(f"{run_dir.root}: no search trial records in info/; is it a search run?")
    df[numeric] = df[numeric].astype(float)
    return df.sort_values("strength", ascending=False, na_position="last", kind="stable").reset_index(drop=True)


def _run_spec(run_dir: RunDir, spec_name: str) -> dict:
    """The run's spec dict: the top-level spec file's, else (a search started without the lab's
    search mode, which writes it) the first trial's, which keeps the search section."""
    path = run_dir.spec_file(spec_name)
    if not path.exists():
        trials = run_dir.trial_indices(spec_name)
        if not trials:
            raise LabError(f"{run_dir.root}: no {path.name} and no trial spec file")
        path = run_dir.spec_file(RunDir.prename(spec_name, trials[0]))
    return util.read_json(path)[spec_name]


def _search_kinds(spec: dict, variables: Sequence[str]) -> dict[str, str]:
    """Each searched spec path → its search kind (choice, loguniform, ...), from the run's spec
    ('' where the spec at hand has no search section: a trial's spec)."""
    search = spec.get("search") or {}
    kinds = {key.rpartition("__")[0]: key.rpartition("__")[2] for key in search}
    return {var: kinds.get(var, "") for var in variables}  # "": unknown, the values decide


def values_label(values: dict) -> str:
    """`gamma=0.99, lr=0.001`: searched values by the last part of their spec path (the whole
    path where two variables share a last part)."""
    short = [var.rpartition(".")[2] for var in values]
    names = [s if short.count(s) == 1 else var for s, var in zip(short, values)]
    return ", ".join(f"{name}={_value_text(v)}" for name, v in zip(names, values.values()))


def _value_text(value) -> str:
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def analyse_experiment(run_dir: RunDir, spec_name: str) -> pd.DataFrame:
    """The experiment dataframe (CSV in info/), the experiment and multi-trial graphs; the
    `KEEP_MODELS` strongest trials keep their models, the others' model files are removed."""
    df = experiment_df(run_dir, spec_name)
    util.atomic_write_csv(df, run_dir.experiment_df(spec_name))
    variables = list(df.columns[1:df.columns.get_loc("status")])  # between trial and status
    spec_dict = _run_spec(run_dir, spec_name)
    info = analysis.graph_info(load_spec_dict(spec_dict), spec_name)
    measured = df[df["strength"].notna()]
    plot_search.plot_experiment(measured, _search_kinds(spec_dict, variables), EXPERIMENT_METRICS,
                                run_dir.experiment_graph(spec_name),
                                info.title(f"search, {len(measured)} of {len(df)} trials with results"))
    util.atomic_copy(run_dir.experiment_graph(spec_name), run_dir.experiment_graph(spec_name, top=True))
    curves = {f"t{row['trial']}: {values_label(row[variables].to_dict())}": c for _, row in df.iterrows()
              if (c := trial_mean_curve(run_dir, RunDir.prename(spec_name, row["trial"]))) is not None}
    plot.plot_multi_trial(curves, run_dir.multi_trial_graph(spec_name),
                          info.title("each trial's total_reward_ma, mean ± std over sessions"),
                          references=info, ylabel="total_reward_ma (last 100)")
    _prune_models(run_dir, spec_name, df)
    failed = df[df["status"] == "failed"]
    for _, row in failed.iterrows():
        log.warning(f"{spec_name} trial {row['trial']} failed: {row['error']}")
    return df


def _prune_models(run_dir: RunDir, spec_name: str, df: pd.DataFrame) -> None:
    for t in df["trial"].iloc[KEEP_MODELS:]:
        for path in run_dir.model_files(RunDir.prename(spec_name, t)):
            path.unlink()


class IncompleteRun(LabError):
    """A run folder whose files lack data its spec promised (a crashed or stopped session)."""


def retro_analyse(root: str | Path) -> dict:
    """Regenerate a run folder's session, trial (and experiment) metrics and graphs from its files.

    Everything the files hold is analysed and written first; then, if a session's data is
    missing or stops short of the frame budget, IncompleteRun says which (exit code 2).
    """
    run_dir = RunDir(root)
    if not run_dir.root.joinpath("info").is_dir():
        raise LabError(f"{root} is not a run folder (no info/ in it)")
    spec_name = find_spec_name(run_dir)
    trials = {t: analyse_trial(run_dir, spec_name, t) for t in run_dir.trial_indices(spec_name)}
    summary = {"spec_name": spec_name, "trials": {t: m for t, m in trials.items() if m is not None}}
    records = {r["trial"]: r for r in _records(run_dir, spec_name)}
    if records:
        summary["experiment_df"] = analyse_experiment(run_dir, spec_name)
    missing = [m for t in trials for m in missing_data(run_dir, spec_name, t, records.get(t))]
    if not trials:
        missing.append(f"no {spec_name}_t{{T}}_spec.json: no trial started")
    if missing:
        raise IncompleteRun(f"{run_dir.root}: {len(summary['trials'])} trial(s) analysed, but the run is "
                            f"incomplete: " + "; ".join(missing) + f" (see {run_dir.root / 'log'})")
    return summary


def _run_curves(root: str | Path, metric: str, band: str) -> dict[str, tuple[pd.DataFrame, GraphInfo]]:
    """Default label → (the mean `metric` curve, the GraphInfo) of each trial with data in a run folder."""
    run_dir = RunDir(root)
    if not run_dir.root.joinpath("info").is_dir():
        raise LabError(f"{root} is not a run folder (no info/ in it)")
    spec_name = find_spec_name(run_dir)
    records = {r["trial"]: r for r in _records(run_dir, spec_name)}
    curves = {}
    for t in run_dir.trial_indices(spec_name):
        curve = trial_mean_curve(run_dir, RunDir.prename(spec_name, t), metric, band)
        if curve is not None:
            label = f"{spec_name} t{t}: {values_label(records[t]['values'])}" if t in records else spec_name
            spec = load_spec_dict(_trial_spec(run_dir, spec_name, t)[0])
            curves[label] = curve, analysis.graph_info(spec, spec_name)
    return curves


def plot_runs(roots: Sequence[str | Path], path: str | Path, title: str | None = None,
              metric: str = "total_reward_ma", labels: Sequence[str] = (), band: str = "std") -> int:
    """Overlay the mean `metric` curve (a session dataframe column) of every trial of every run
    folder in one PNG, with a band over sessions; returns how many curves were drawn.

    Curves are named by spec name (and searched values), or by `labels`, one per curve in order;
    the folder name is added where two runs would share a name.
    """
    if metric not in analysis.COLUMNS:
        raise LabError(f"--metric {metric!r} is not a session dataframe column; expected one of "
                       f"{', '.join(analysis.COLUMNS)}{did_you_mean(metric, analysis.COLUMNS)}")
    if band not in plot.BANDS:
        raise LabError(f"--band {band!r}: expected one of {', '.join(plot.BANDS)}")
    found = [(label, root, curve, info) for root in roots
             for label, (curve, info) in _run_curves(root, metric, band).items()]
    if not found:
        raise LabError("no trial curves in the run folders given")
    names = [label for label, *_ in found]
    names = [f"{n} ({Path(root).name})" if names.count(n) > 1 else n for n, (_, root, *_) in zip(names, found)]
    if labels:
        if len(labels) != len(found):
            raise LabError(f"{len(labels)} --label given for {len(found)} curves: {', '.join(names)}")
        names = list(labels)
    info = _common_info([info for *_, info in found], f"{len(found)} curves")
    if not metric.startswith("total_reward"):  # the reference lines are returns
        info = replace(info, random_return=None, reward_threshold=None)
    plot.plot_multi_trial(dict(zip(names, (curve for _, _, curve, _ in found))), path,
                          title or info.title(f"{metric}, {plot.BAND_LABELS[band]} over sessions"), metric,
                          references=info)
    return len(found)


def _common_info(infos: list[GraphInfo], name: str) -> GraphInfo:
    """What all the runs share (algorithm, env, frames, sessions); the references need one env."""
    def shared(field: str):
        values = {getattr(i, field) for i in infos}
        return values.pop() if len(values) == 1 else None

    same_env = shared("env") is not None
    return GraphInfo(name=name, algorithm=shared("algorithm") or "", env=shared("env") or "several envs",
                     max_frame=shared("max_frame"), sessions=shared("sessions"),
                     random_return=infos[0].random_return if same_env else None,
                     reward_threshold=infos[0].reward_threshold if same_env else None)
