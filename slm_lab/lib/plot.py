"""Session, trial and multi-trial graphs as PNG files, with no display, browser or network.

Figures are built with matplotlib's object API (`Figure`, rendered by the Agg canvas) rather
than pyplot: no global backend switch for the host process, no figure registry to leak from
in long runs, and safe in Ray worker threads. Files are written atomically (util.atomic_open).
Each plot function returns its Figure, so tests can read titles and axes from it.

A graph is read at a glance: its title says what ran (algorithm, env, frame budget, sessions),
returns are drawn against the random-policy baseline and the env's "solved" threshold (where
gymnasium defines one), and the return curve is a centred moving average of the checkpoint
returns, which does not lag (the book's `total_reward_ma`, the mean of the last 100 checkpoint
returns, trails a short run by most of its length; it stays drawn, dashed, as the metric).
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from slm_lab.lib import stats, util

if TYPE_CHECKING:  # matplotlib loads when a figure is drawn, not with every command (0.9 s)
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

X_COL = "frame"
BANDS = ("std", "ci", "minmax", "none")
BAND_LABELS = {"std": "mean ± std", "ci": "mean, 95% bootstrap CI", "minmax": "mean, min to max", "none": "mean"}
# session graph panels after the return panel: (y label, columns drawn on it, y scale)
SESSION_PANELS = [
    ("loss", ["loss"], "symlog"),  # one spike would flatten a linear axis
    ("exploration", ["explore_var", "entropy_coef"], "linear"),
    ("entropy", ["entropy"], "linear"),
]
REF_STYLE = {"random": {"color": "0.45", "ls": ":"}, "solved": {"color": "tab:green", "ls": "--"}}


@dataclass(frozen=True)
class GraphInfo:
    """What a graph's title and reference lines say about the run it shows."""
    name: str  # the run's file prefix, e.g. ppo_cartpole_t0
    algorithm: str = ""
    env: str = ""
    max_frame: int | None = None
    sessions: int | None = None
    random_return: float | None = None
    reward_threshold: float | None = None

    def title(self, what: str = "") -> str:
        """`PPO on CartPole-v1, 100k frames, 4 sessions` over `ppo_cartpole_t0: what`."""
        run = [f"{self.algorithm} on {self.env}" if self.algorithm else self.env]
        if self.max_frame:
            run.append(f"{format_frames(self.max_frame)} frames")
        if self.sessions:
            run.append(f"{self.sessions} session{'s' if self.sessions > 1 else ''}")
        head = ", ".join(p for p in run if p)
        tail = f"{self.name}: {what}" if what else self.name
        return f"{head}\n{tail}" if head else tail


def format_frames(frames: int) -> str:
    """100000 → 100k, 1500000 → 1.5M, 2000 → 2k, 750 → 750."""
    for size, unit in ((1_000_000, "M"), (1_000, "k")):
        if frames >= size:
            return f"{frames / size:.3g}{unit}"
    return str(frames)


def new_figure(nrows: int, title: str, width: float = 8.0, ncols: int = 1,
               sharex: bool | str = True) -> tuple[Figure, np.ndarray]:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, 1.4 + 2.4 * nrows), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, sharex=sharex, squeeze=False)
    fig.suptitle(title, fontsize="medium")
    for ax in axes.flat:
        ax.grid(True, alpha=0.3)
        ax.spines[["top", "right"]].set_visible(False)
    return fig, axes


def save(fig: Figure, path: str | os.PathLike) -> Figure:
    with util.atomic_open(path, "wb") as f:
        # explicit format: the temp file's suffix is not .png
        fig.savefig(f, format="png", dpi=100)
    return fig


def _has_data(df: pd.DataFrame, col: str) -> bool:
    return col in df and bool(df[col].notna().any())


def is_constant(df: pd.DataFrame, col: str) -> bool:
    """A column whose values never change (e.g. entropy_coef 0) carries no curve worth a panel."""
    values = df[col].dropna()
    return values.nunique() <= 1


def smooth_window(n: int) -> int:
    """An odd window of about a tenth of the n checkpoints (1, no smoothing, below 20)."""
    return 2 * (n // 20) + 1


def smooth(values: pd.Series | np.ndarray, window: int | None = None) -> np.ndarray:
    """Centred moving average: each point is the mean of the `window` checkpoints around it
    (fewer at the ends), so the curve follows the returns without lag; nan entries are skipped."""
    series = pd.Series(np.asarray(values, dtype=float))
    window = smooth_window(series.notna().sum()) if window is None else window
    return series.rolling(window, center=True, min_periods=1).mean().to_numpy()


def smoothed_returns(df: pd.DataFrame) -> pd.DataFrame:
    """The checkpoints with a return, total_reward replaced by its centred moving average."""
    rows = df[df["total_reward"].notna()]
    return rows.assign(total_reward=smooth(rows["total_reward"]))


def add_references(ax: Axes, info: GraphInfo) -> None:
    """Horizontal lines at the random-policy return and at the env's solved threshold."""
    if info.random_return is not None and np.isfinite(info.random_return):
        ax.axhline(info.random_return, lw=1, label=f"random policy {info.random_return:.4g}", **REF_STYLE["random"])
    if info.reward_threshold is not None:
        ax.axhline(info.reward_threshold, lw=1, label=f"solved {info.reward_threshold:g}", **REF_STYLE["solved"])


def _symlog(ax: Axes, values: pd.Series) -> None:
    """Symmetric log: linear within ±linthresh (a tenth-quantile of |value|), logarithmic beyond."""
    magnitude = values.abs()
    magnitude = magnitude[magnitude > 0]
    ax.set_yscale("symlog", linthresh=float(magnitude.quantile(0.1)) if len(magnitude) else 1.0)


def _plot_returns(ax: Axes, df: pd.DataFrame, info: GraphInfo) -> None:
    rows = df[df["total_reward"].notna()]  # nan rows would break the line into dots
    if len(rows):
        ax.plot(rows[X_COL], rows["total_reward"], lw=0.6, alpha=0.35, color="tab:blue", label="checkpoint return")
        ax.plot(rows[X_COL], smooth(rows["total_reward"]), lw=1.6, color="tab:blue",
                label=f"centred mean of {smooth_window(len(rows))} checkpoints")
    if _has_data(df, "total_reward_ma"):
        ma = df[df["total_reward_ma"].notna()]
        ax.plot(ma[X_COL], ma["total_reward_ma"], lw=1.0, ls="--", color="tab:orange", label="total_reward_ma (last 100)")
    add_references(ax, info)
    ax.set_ylabel("return")


def plot_session(df: pd.DataFrame, path: str | os.PathLike, info: GraphInfo, what: str = "session") -> Figure:
    """Returns (with the references), loss on a symlog axis, explore_var/entropy_coef and entropy.

    Columns that are missing, all nan or constant are left out, and so are panels left empty;
    the return panel is always drawn so the graph exists (empty) before the first episode ends.
    """
    panels = [(label, [c for c in cols if _has_data(df, c) and not is_constant(df, c)], scale)
              for label, cols, scale in SESSION_PANELS]
    panels = [p for p in panels if p[1]]
    fig, axes = new_figure(1 + len(panels), info.title(what))
    axes = axes[:, 0]
    _plot_returns(axes[0], df, info)
    for ax, (label, cols, scale) in zip(axes[1:], panels):
        for col in cols:
            rows = df[df[col].notna()]
            ax.plot(rows[X_COL], rows[col], label=col, lw=0.8)
        if scale == "symlog":
            _symlog(ax, pd.concat([df[c].dropna() for c in cols]))
        ax.set_ylabel(label)
    for ax in axes:
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="best", fontsize="x-small")
    axes[-1].set_xlabel(X_COL)
    return save(fig, path)


def _on_grid(df: pd.DataFrame, col: str, grid: np.ndarray) -> np.ndarray:
    rows = df[df[col].notna()] if col in df else df.iloc[:0]
    x, y = rows[X_COL].to_numpy(dtype=float), rows[col].to_numpy(dtype=float)
    if x.size == 0:
        return np.full(grid.shape, np.nan)
    return np.interp(grid, x, y, left=np.nan, right=np.nan)


def _mean_of(samples: list[np.ndarray]) -> np.ndarray:
    return samples[0].mean(axis=-1)


def _band(table: pd.DataFrame, band: str) -> tuple[pd.Series, pd.Series]:
    """Low and high edges of the band at each row of a (checkpoints × sessions) table."""
    if band == "std":
        mean, std = table.mean(axis=1), table.std(axis=1)
        return mean - std, mean + std
    if band == "minmax":
        return table.min(axis=1), table.max(axis=1)
    if band == "ci":  # of the mean over sessions at each checkpoint
        edges = [stats.bootstrap_interval([row], _mean_of, reps=1000) for row in table.to_numpy()]
        return pd.Series([e[0] for e in edges]), pd.Series([e[1] for e in edges])
    nothing = pd.Series(np.nan, index=table.index)
    return nothing, nothing


def trial_curve(session_dfs: Sequence[pd.DataFrame], col: str = "total_reward_ma", band: str = "std") -> pd.DataFrame:
    """Mean of `col` over sessions at each frame, with the band's edges: columns frame, `col`,
    `{col}_low`, `{col}_high` (nan where the band is undefined, e.g. std of one session).

    Sessions normally share checkpoint frames; where they do not, each is interpolated onto the
    frames of the session that ended first (the shortest common grid). A frame outside a
    session's non-nan range counts as missing for that session.
    """
    if band not in BANDS:
        raise ValueError(f"band must be one of {BANDS}, got {band!r}")
    frames = [df[X_COL].to_numpy(dtype=float) for df in session_dfs]
    grid = min(frames, key=lambda f: f[-1] if f.size else -np.inf)
    table = pd.DataFrame({j: _on_grid(df, col, grid) for j, df in enumerate(session_dfs)})
    low, high = _band(table, band)
    return pd.DataFrame({X_COL: grid, col: table.mean(axis=1).to_numpy(),
                         f"{col}_low": low.to_numpy(), f"{col}_high": high.to_numpy()})


def plot_band(ax: Axes, curve: pd.DataFrame, col: str, label: str | None, **line) -> None:
    curve = curve[curve[col].notna()]
    (handle,) = ax.plot(curve[X_COL], curve[col], lw=1.4, label=label, **line)
    low, high = f"{col}_low", f"{col}_high"
    if low in curve and curve[low].notna().any():
        ax.fill_between(curve[X_COL], curve[low], curve[high], color=handle.get_color(), alpha=0.2, lw=0)


def plot_trial(session_dfs: Sequence[pd.DataFrame], path: str | os.PathLike, info: GraphInfo,
               band: str = "std", what: str | None = None) -> Figure:
    """Over sessions: the centred mean of checkpoint returns, and total_reward_ma, with a band."""
    if not session_dfs:
        raise ValueError("plot_trial needs at least one session dataframe")
    many = len(session_dfs) > 1
    label = BAND_LABELS[band] if many else "return"
    fig, axes = new_figure(2, info.title(what or (f"{label} over {len(session_dfs)} sessions" if many else "trial")))
    returns = trial_curve([smoothed_returns(df) for df in session_dfs], "total_reward", band)
    panels = [(returns, "total_reward", "return (centred mean)"),
              (trial_curve(session_dfs, band=band), "total_reward_ma", "total_reward_ma (last 100)")]
    for ax, (curve, col, ylabel) in zip(axes[:, 0], panels):
        plot_band(ax, curve, col, label=label)
        add_references(ax, info)
        ax.set_ylabel(ylabel)
        ax.legend(loc="best", fontsize="x-small")
    axes[-1, 0].set_xlabel(X_COL)
    return save(fig, path)


def plot_multi_trial(named_series: Mapping[str, pd.DataFrame], path: str | os.PathLike, title: str,
                     y: str = "total_reward_ma", references: GraphInfo | None = None,
                     ylabel: str | None = None) -> Figure:
    """Overlay one curve of `y` vs frame per name (the legend), e.g. each trial of an experiment.

    A dataframe with `{y}_low` / `{y}_high` columns (as from `trial_curve`) also gets its band.
    """
    fig, axes = new_figure(1, title)
    ax = axes[0, 0]
    for name, df in named_series.items():
        plot_band(ax, df, y, label=name)
    if references is not None:
        add_references(ax, references)
    ax.set_ylabel(ylabel or y)
    ax.set_xlabel(X_COL)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="best", fontsize="x-small")
    return save(fig, path)
