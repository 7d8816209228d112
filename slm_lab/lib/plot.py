"""Session, trial and multi-trial graphs as PNG files, with no display, browser or network.

Figures are built with matplotlib's object API (`Figure`, rendered by the Agg canvas) rather
than pyplot: no global backend switch for the host process, no figure registry to leak from
in long runs, and safe in Ray worker threads. Files are written atomically (util.atomic_open).
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from slm_lab.lib import util

X_COL = "frame"
# session graph panels: (y label, columns drawn on it)
SESSION_PANELS = [
    ("return", ["total_reward", "total_reward_ma"]),
    ("loss", ["loss"]),
    ("exploration", ["explore_var", "entropy_coef"]),
    ("entropy", ["entropy"]),
]


def _new_figure(nrows: int, title: str) -> tuple[Figure, list[Axes]]:
    fig = Figure(figsize=(8, 1.2 + 2.4 * nrows), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, 1, sharex=True, squeeze=False)[:, 0]
    fig.suptitle(title)
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.spines[["top", "right"]].set_visible(False)
    axes[-1].set_xlabel(X_COL)
    return fig, list(axes)


def _save(fig: Figure, path: str | os.PathLike) -> None:
    with util.atomic_open(path, "wb") as f:
        # explicit format: the temp file's suffix is not .png
        fig.savefig(f, format="png", dpi=100)


def _has_data(df: pd.DataFrame, col: str) -> bool:
    return col in df and bool(df[col].notna().any())


def plot_session(df: pd.DataFrame, path: str | os.PathLike, title: str) -> None:
    """Returns and their moving average, loss, explore_var/entropy_coef and entropy vs frame.

    Columns that are missing or all nan are left out, and so are panels left empty; the return
    panel is always drawn so the graph exists (empty) before the first finished episode.
    """
    panels = [(label, [c for c in cols if _has_data(df, c)]) for label, cols in SESSION_PANELS]
    panels = [p for i, p in enumerate(panels) if i == 0 or p[1]]
    fig, axes = _new_figure(len(panels), title)
    for ax, (label, cols) in zip(axes, panels):
        for col in cols:
            rows = df[df[col].notna()]  # nan rows would break the line into dots
            ax.plot(rows[X_COL], rows[col], label=col, lw=1.2 if col.endswith("_ma") else 0.8)
        ax.set_ylabel(label)
        if cols:
            ax.legend(loc="best", fontsize="small")
    _save(fig, path)


def trial_curve(session_dfs: Sequence[pd.DataFrame], col: str = "total_reward_ma") -> pd.DataFrame:
    """Mean and std of `col` over sessions at each frame: columns frame, `col`, `{col}_std`.

    Sessions normally share checkpoint frames; where they do not, each is interpolated onto the
    frames of the session that ended first (the shortest common grid). A frame outside a
    session's non-nan range counts as missing for that session.
    """
    frames = [df[X_COL].to_numpy(dtype=float) for df in session_dfs]
    grid = min(frames, key=lambda f: f[-1] if f.size else -np.inf)
    values = pd.DataFrame({j: _on_grid(df, col, grid) for j, df in enumerate(session_dfs)})
    return pd.DataFrame({X_COL: grid, col: values.mean(axis=1).to_numpy(),
                         f"{col}_std": values.std(axis=1).to_numpy()})


def _on_grid(df: pd.DataFrame, col: str, grid: np.ndarray) -> np.ndarray:
    rows = df[df[col].notna()] if col in df else df.iloc[:0]
    x, y = rows[X_COL].to_numpy(dtype=float), rows[col].to_numpy(dtype=float)
    if x.size == 0:
        return np.full(grid.shape, np.nan)
    return np.interp(grid, x, y, left=np.nan, right=np.nan)


def _plot_band(ax: Axes, curve: pd.DataFrame, col: str, label: str | None) -> None:
    x, mean = curve[X_COL], curve[col]
    (line,) = ax.plot(x, mean, lw=1.2, label=label)
    std_col = f"{col}_std"
    if std_col in curve:
        std = curve[std_col]
        ax.fill_between(x, mean - std, mean + std, color=line.get_color(), alpha=0.2, lw=0)


def plot_trial(session_dfs: Sequence[pd.DataFrame], path: str | os.PathLike, title: str) -> None:
    """Mean ± 1 std over sessions of total_reward and total_reward_ma vs frame."""
    if not session_dfs:
        raise ValueError("plot_trial needs at least one session dataframe")
    cols = ["total_reward", "total_reward_ma"]
    fig, axes = _new_figure(len(cols), f"{title} ({len(session_dfs)} sessions)" if len(session_dfs) > 1 else title)
    for ax, col in zip(axes, cols):
        _plot_band(ax, trial_curve(session_dfs, col), col, label="mean ± std")
        ax.set_ylabel(col)
        ax.legend(loc="best", fontsize="small")
    _save(fig, path)


def plot_multi_trial(named_series: Mapping[str, pd.DataFrame], path: str | os.PathLike, title: str,
                     y: str = "total_reward_ma") -> None:
    """Overlay one curve of `y` vs frame per name, e.g. each trial of an experiment.

    A dataframe with a `{y}_std` column (as from `trial_curve`) also gets its ± std band.
    """
    fig, (ax,) = _new_figure(1, title)
    for name, df in named_series.items():
        _plot_band(ax, df[df[y].notna()], y, label=name)
    ax.set_ylabel(y)
    if named_series:
        ax.legend(loc="best", fontsize="small")
    _save(fig, path)


def plot_experiment(df: pd.DataFrame, variables: Sequence[str], metrics: Sequence[str],
                    path: str | os.PathLike, title: str) -> None:
    """One scatter per (metric, searched variable): each trial's metric against its value.

    Non-numeric values (e.g. hid_layers lists) are drawn as categories, by their text.
    """
    variables = list(variables) or ["trial"]
    fig = Figure(figsize=(2.8 * len(variables) + 1, 1.2 + 1.9 * len(metrics)), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(len(metrics), len(variables), squeeze=False, sharex="col")
    fig.suptitle(title)
    for j, var in enumerate(variables):
        numeric = pd.to_numeric(df[var], errors="coerce")
        x = numeric if numeric.notna().all() else df[var].astype(str)
        for i, metric in enumerate(metrics):
            ax, measured = axes[i, j], df[metric].notna()
            if measured.any():  # matplotlib cannot place all-nan values on a categorical axis
                ax.scatter(x[measured], df[metric][measured], s=14, alpha=0.8)
            ax.grid(True, alpha=0.3)
            ax.spines[["top", "right"]].set_visible(False)
            if j == 0:
                ax.set_ylabel(metric, fontsize="small")
        axes[-1, j].set_xlabel(var.rpartition(".")[2], fontsize="small")
        axes[-1, j].tick_params(axis="x", labelrotation=30, labelsize="x-small")
    _save(fig, path)
