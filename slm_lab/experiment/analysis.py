"""The lab's metrics (book ch. 11; docs/ARCHITECTURE.md §6) as pure functions of checkpoint series.

Per session, over eval checkpoints i with return R_i and a random-policy baseline R_rand:
    strength_i = R_i - R_rand
    strength = mean_i strength_i, max_strength, final_strength
    sample_efficiency = Σ_i (strength_i / frame_i) / Σ_i strength_i   (opt_step_i for training)
    stability = 1 - |Σ_{i<N} min(strength_{i+1} - strength_i, 0) / Σ_{i<N} strength_i|
Per trial, over sessions j: the session means, plus
    consistency = 1 - 2 Σ_i std_j(strength_ij) / Σ_i mean_j(strength_ij)
A Hogwild trial (meta.distributed) has one global agent: its metrics are those of the
workers' merged curve (global_agent_df); consistency is still over the workers.

Beside each mean over sessions, a trial carries the interquartile mean over its sessions
(`{metric}_iqm`) and a 95% bootstrap interval of that IQM (`{metric}_ci_low`, `_ci_high`;
slm_lab/lib/stats.py). The means stay the original's figures, so tables built from them
stay comparable; the interval says how far four seeds can be trusted.

Formulas follow the original SLM Lab (kengz/SLM-Lab, slm_lab/experiment/analysis.py).
Undefined values (a zero denominator, too few checkpoints) are nan, never an exception or inf.
Graphs live in slm_lab/lib/plot.py and are re-exported here. `save_session_analysis` and
`save_trial_analysis` write a session's and a trial's metrics files and graphs into the run
folder: a live run (control.py) and retro-analysis (retro.py) both call them.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from slm_lab.agent.metrics import COLUMNS, MA_WINDOW
from slm_lab.experiment.random_baseline import get_random_baseline
from slm_lab.experiment.run_data import RunDir
from slm_lab.lib import stats, util
from slm_lab.lib.plot import GraphInfo, plot_multi_trial, plot_session, plot_trial

__all__ = [
    "COLUMNS", "SESSION_METRICS", "TRIAL_METRICS", "INTERVAL_METRICS",
    "calc_strength", "calc_efficiency", "calc_stability", "calc_consistency",
    "calc_session_metrics", "calc_trial_metrics", "calc_intervals", "global_agent_df",
    "calc_global_trial_metrics", "metric_notes", "format_summary", "graph_info", "reward_threshold",
    "session_graph_what", "save_session_analysis", "save_trial_analysis",
    "plot_session", "plot_trial", "plot_multi_trial",
]

SESSION_METRICS = [
    "frame", "total_reward_ma", "final_return", "strength", "max_strength", "final_strength",
    "sample_efficiency", "training_efficiency", "stability",
]
TRIAL_METRICS = [*SESSION_METRICS, "consistency", "num_sessions"]
INTERVAL_METRICS = SESSION_METRICS[1:]  # all but frame, which every finished session shares


def _ratio(num: float, den: float) -> float:
    """num / den, or nan where the denominator makes the metric undefined."""
    if den == 0 or not np.isfinite(den):
        return float("nan")
    return float(num / den)


def calc_strength(returns: Sequence[float] | np.ndarray, random_return: float) -> np.ndarray:
    """Strength at each checkpoint: strength_i = R_i - R_rand (0 for a random agent)."""
    return np.asarray(returns, dtype=float) - float(random_return)


def calc_efficiency(strengths: Sequence[float] | np.ndarray, ts: Sequence[float] | np.ndarray) -> float:
    """Σ(strength_i / t_i) / Σ strength_i: high when strength comes early in t (frame or opt_step).

    Checkpoints at t = 0 (e.g. before the first optimisation step) are left out of the
    numerator, as in the original, since strength / 0 carries no information.
    """
    strengths, ts = np.asarray(strengths, dtype=float), np.asarray(ts, dtype=float)
    if strengths.size == 0:
        return float("nan")
    at_t = ts != 0
    return _ratio(np.sum(strengths[at_t] / ts[at_t]), np.sum(strengths))


def calc_stability(strengths: Sequence[float] | np.ndarray) -> float:
    """1 - |Σ min(strength_{i+1} - strength_i, 0) / Σ strength_i|: 1 when strength never drops.

    Both sums run over i = 0..N-2 (each checkpoint that has a successor), as in the original.
    """
    strengths = np.asarray(strengths, dtype=float)
    if strengths.size < 2:
        return float("nan")
    drops = np.minimum(np.diff(strengths), 0.0)
    ratio = _ratio(np.sum(drops), np.sum(strengths[:-1]))
    return 1.0 - abs(ratio)


def calc_consistency(strength_series_list: Sequence[Sequence[float] | np.ndarray]) -> float:
    """1 - 2 Σ_i std_j(strength_ij) / Σ_i mean_j(strength_ij) over sessions j at checkpoints i.

    std and mean are taken across sessions at each checkpoint (sample std, ddof=1, as pandas in
    the original); series are truncated to the shortest. nan for fewer than two sessions, where
    a spread across sessions is undefined.
    """
    series = [np.asarray(s, dtype=float) for s in strength_series_list]
    if len(series) < 2:
        return float("nan")
    length = min(s.size for s in series)
    if length == 0:
        return float("nan")
    table = np.stack([s[:length] for s in series])  # (sessions, checkpoints)
    ratio = _ratio(np.sum(table.std(axis=0, ddof=1)), np.sum(table.mean(axis=0)))
    return 1.0 - 2.0 * ratio


def _last(series: pd.Series) -> float:
    return float(series.iloc[-1]) if len(series) else float("nan")


def _returns_rows(df: pd.DataFrame) -> pd.DataFrame:
    """Checkpoints with a return: before any episode finishes total_reward is nan."""
    return df[df["total_reward"].notna()]


def calc_session_metrics(eval_df: pd.DataFrame, random_return: float) -> dict[str, float]:
    """A session's scalar metrics (SESSION_METRICS) from its eval checkpoint dataframe.

    `frame` and `total_reward_ma` are the last row's; the strength metrics use only the rows
    that have a return. All values are Python floats, nan where undefined.
    """
    rows = _returns_rows(eval_df)
    strengths = calc_strength(rows["total_reward"], random_return)
    has_data = strengths.size > 0
    return {
        "frame": _last(eval_df["frame"]),
        "total_reward_ma": _last(eval_df["total_reward_ma"]),
        "final_return": _last(rows["total_reward"]),
        "strength": float(strengths.mean()) if has_data else float("nan"),
        "max_strength": float(strengths.max()) if has_data else float("nan"),
        "final_strength": float(strengths[-1]) if has_data else float("nan"),
        "sample_efficiency": calc_efficiency(strengths, rows["frame"]),
        "training_efficiency": calc_efficiency(strengths, rows["opt_step"]),
        "stability": calc_stability(strengths),
    }


def _strength_series(df: pd.DataFrame, strength: float) -> np.ndarray:
    """A session's strength_i recovered from its returns and mean strength.

    strength_i = R_i - R_rand and strength = mean(R) - R_rand, so strength_i = R_i - mean(R) +
    strength: the trial needs no random baseline of its own.
    """
    returns = _returns_rows(df)["total_reward"].to_numpy(dtype=float)
    if returns.size == 0:
        return returns
    return returns - returns.mean() + strength


def calc_trial_metrics(session_metrics: list[dict], session_dfs: list[pd.DataFrame]) -> dict[str, float]:
    """A trial's metrics (TRIAL_METRICS): each session metric's mean over sessions, consistency.

    Means skip sessions where a metric is nan (nan only if it is nan in every session).
    `session_dfs` are the sessions' eval dataframes, in the order of `session_metrics`.
    """
    if not session_metrics or len(session_metrics) != len(session_dfs):
        raise ValueError(f"need one eval dataframe per session metrics dict, got "
                         f"{len(session_metrics)} metrics and {len(session_dfs)} dataframes")
    means = pd.DataFrame(session_metrics, columns=SESSION_METRICS).astype(float).mean()
    strength_series = [_strength_series(df, m["strength"]) for m, df in zip(session_metrics, session_dfs)]
    return {
        **{key: float(means[key]) for key in SESSION_METRICS},
        "consistency": calc_consistency(strength_series),
        "num_sessions": len(session_metrics),
        **calc_intervals(session_metrics),
    }


def calc_intervals(session_metrics: list[dict]) -> dict[str, float]:
    """`{m}_iqm`, `{m}_ci_low`, `{m}_ci_high` for each of INTERVAL_METRICS over the sessions:
    the interquartile mean and its 95% bootstrap interval (nan bounds with one session)."""
    out = {}
    for key in INTERVAL_METRICS:
        value, low, high = stats.iqm_interval([m[key] for m in session_metrics])
        out.update({f"{key}_iqm": value, f"{key}_ci_low": low, f"{key}_ci_high": high})
    return out


# columns that add up over Hogwild workers: each counts what one worker did for the global agent
_SUMMED = ["epi", "t", "opt_step", "frame", "fps"]


def global_agent_df(worker_dfs: Sequence[pd.DataFrame]) -> pd.DataFrame:
    """The global agent's eval curve from its Hogwild workers' eval dataframes.

    Checkpoint k of the global agent is the workers' k-th rows together (as many as the
    shortest worker has): counts (frame, opt_step, epi, t, fps) add up, wall_t is the latest,
    the rest (total_reward, loss, ...) are means over workers; total_reward_ma is recomputed
    over the merged returns.
    """
    if not worker_dfs:
        raise ValueError("global_agent_df needs at least one worker dataframe")
    n = min(len(df) for df in worker_dfs)
    rows = [df.iloc[:n].reset_index(drop=True) for df in worker_dfs]
    merged = {}
    for col in COLUMNS:
        values = pd.concat([df[col] for df in rows], axis=1).astype(float)
        merged[col] = (values.sum(axis=1) if col in _SUMMED else
                       values.max(axis=1) if col == "wall_t" else values.mean(axis=1))
    out = pd.DataFrame(merged, columns=COLUMNS)
    out["total_reward_ma"] = out["total_reward"].rolling(MA_WINDOW, min_periods=1).mean()
    return out


def calc_global_trial_metrics(global_df: pd.DataFrame, worker_dfs: Sequence[pd.DataFrame],
                              random_return: float) -> dict[str, float]:
    """A Hogwild trial's metrics: the global agent's, with consistency over its workers."""
    worker_strengths = [calc_strength(_returns_rows(df)["total_reward"], random_return) for df in worker_dfs]
    return {**calc_session_metrics(global_df, random_return),
            "consistency": calc_consistency(worker_strengths), "num_sessions": len(worker_dfs)}


def metric_notes(metrics: dict) -> dict[str, str]:
    """Why a trial metric says less than its number suggests, by metric name.

    consistency is undefined with one session (it measures the spread across sessions); a
    stability of 1 from a run that never beat the random baseline, or whose return never moved,
    only says that there was no drop, not that anything learned was kept.
    """
    notes = {}
    if metrics.get("num_sessions", 0) < 2:
        notes["consistency"] = "undefined with one session: it is the spread of strength across sessions"
    strength, max_strength = metrics.get("strength", np.nan), metrics.get("max_strength", np.nan)
    if strength <= 0:
        notes["stability"] = "the return stayed at or below the random baseline: no gain to keep"
    elif np.isclose(max_strength, strength):
        notes["stability"] = "the return never changed: a flat curve has no drop to measure"
    return notes


def _finite(x: float | None) -> bool:
    """Whether a metric is a number; JSON keeps a nan bound (one session) as null."""
    return x is not None and bool(np.isfinite(x))


def _num(x: float | None) -> str:
    return "nan" if not _finite(x) else f"{x:.4g}" if abs(x) < 1e4 else f"{x:.0f}"


def format_summary(metrics: dict, keys: Sequence[str]) -> list[str]:
    """A trial's summary: the means over sessions on the first line (a metric with a note in
    `metric_notes` is marked `*`, consistency `–` where undefined), then the IQM and 95%
    interval of each key where the trial has them, then the notes."""
    notes = metric_notes(metrics)
    keys = [k for k in keys if k in metrics]

    def point(key: str) -> str:
        value = "–" if key == "consistency" and key in notes else _num(metrics[key])
        return f"{key} {value}{'*' if key in notes else ''}"

    lines = [", ".join(point(k) for k in keys)]
    ranged = [k for k in keys if _finite(metrics.get(f"{k}_ci_low"))]
    if ranged:
        lines.append(f"IQM over {metrics['num_sessions']} sessions [95% bootstrap CI]: " + ", ".join(
            f"{k} {_num(metrics[f'{k}_iqm'])} [{_num(metrics[f'{k}_ci_low'])}, {_num(metrics[f'{k}_ci_high'])}]"
            for k in ranged))
    lines += [f"* {key}: {notes[key]}" for key in keys if key in notes]
    return lines


def reward_threshold(env_id: str) -> float | None:
    """gymnasium's `reward_threshold` of a registered env (the return at which it counts as
    solved, e.g. 475 for CartPole-v1), else None."""
    import gymnasium as gym

    spec = gym.registry.get(env_id)
    return None if spec is None or spec.reward_threshold is None else float(spec.reward_threshold)


def graph_info(spec, name: str, sessions: int | None = None) -> GraphInfo:
    """A graph's title parts and reference lines for a run of `spec` (a validated Spec)."""
    return GraphInfo(name=name, algorithm=spec.agent.algorithm.name, env=spec.env.name,
                     max_frame=spec.env.max_frame, sessions=sessions or spec.meta.max_session,
                     random_return=get_random_baseline(spec.env.name),
                     reward_threshold=reward_threshold(spec.env.name))


def session_graph_what(file_kind: str, separate_eval: bool) -> str:
    """The second title line of a session graph of the `file_kind` (train or eval) rows."""
    return f"{file_kind} checkpoints" if separate_eval else "checkpoints (no rigorous_eval: the eval rows are the train rows)"


def save_session_analysis(spec, run_dir: RunDir, prename: str, dfs: dict[str, pd.DataFrame]) -> dict:
    """A session's metrics file (from its eval rows) and a graph of each of its dataframes, by
    file kind (train, eval: a train dataframe exists only beside a separate eval)."""
    metrics = calc_session_metrics(dfs["eval"], get_random_baseline(spec.env.name))
    util.atomic_write_json(run_dir.session_metrics(prename), metrics)
    info, separate = graph_info(spec, prename), "train" in dfs
    for kind, df in dfs.items():
        plot_session(df, run_dir.session_graph(prename, kind), info, session_graph_what(kind, separate))
    return metrics


def save_trial_analysis(spec, run_dir: RunDir, trial: int, session_metrics: dict[int, dict]) -> dict:
    """A trial's metrics and graph (in info/ and graph/, copied to the top level) from the
    sessions that finished, by session index, and their eval dataframes on disk."""
    prename = RunDir.prename(spec.name, trial)
    dfs = [pd.read_csv(run_dir.session_df(f"{prename}_s{s}", "eval")) for s in session_metrics]
    info, what = graph_info(spec, prename, sessions=len(session_metrics)), None
    if spec.meta.distributed:
        global_df = global_agent_df(dfs)
        util.atomic_write_csv(global_df, run_dir.global_df(prename))
        metrics = calc_global_trial_metrics(global_df, dfs, get_random_baseline(spec.env.name))
        dfs, what = [global_df], f"global agent of {len(session_metrics)} Hogwild workers"
    else:
        metrics = calc_trial_metrics(list(session_metrics.values()), dfs)
    metrics["sessions"] = sorted(session_metrics)
    util.atomic_write_json(run_dir.trial_metrics(prename), metrics)
    util.atomic_write_json(run_dir.trial_metrics(prename, top=True), metrics)
    plot_trial(dfs, run_dir.trial_graph(prename), info, what=what)
    util.atomic_copy(run_dir.trial_graph(prename), run_dir.trial_graph(prename, top=True))
    return metrics
