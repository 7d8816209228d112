"""Graphs across trials and runs: the experiment graph of a search, and performance profiles.

The experiment graph puts each trial's metric against the value it searched, on the axis
that value's search kind calls for: categories for a choice or grid (and any boolean or
non-numeric value), a log axis for a loguniform range, a linear one otherwise.
"""

from __future__ import annotations

import os
import textwrap
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from slm_lab.lib import plot

if TYPE_CHECKING:  # matplotlib loads when a figure is drawn, not with every command (0.9 s)
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

CATEGORICAL_KINDS = ("choice", "grid_search")
LOG_KINDS = ("loguniform", "qloguniform", "lograndint", "qlograndint")


def _categories(values: pd.Series) -> list:
    """The distinct values in order: numbers and booleans by value, the rest by their text."""
    distinct = list(dict.fromkeys(values.tolist()))
    try:
        return sorted(distinct)
    except TypeError:
        return sorted(distinct, key=str)


def _is_categorical(values: pd.Series, kind: str) -> bool:
    if kind in CATEGORICAL_KINDS or values.map(lambda v: isinstance(v, (bool, np.bool_))).any():
        return True
    return pd.to_numeric(values, errors="coerce").isna().any()


def _scatter(ax: Axes, values: pd.Series, y: pd.Series, kind: str) -> None:
    measured = y.notna()
    if not measured.any():  # no trial has a result yet: an empty panel, with no axis to fix
        return
    if _is_categorical(values, kind):
        order = _categories(values)
        position = {str(v): i for i, v in enumerate(order)}
        x = values.map(lambda v: position[str(v)])
        ax.scatter(x[measured], y[measured], s=16, alpha=0.8)
        ax.set_xticks(range(len(order)), [str(v) for v in order])
        ax.set_xlim(-0.5, len(order) - 0.5)
        return
    ax.scatter(pd.to_numeric(values)[measured], y[measured], s=16, alpha=0.8)
    if kind in LOG_KINDS:
        ax.set_xscale("log")


def plot_experiment(df: pd.DataFrame, variables: Mapping[str, str], metrics: Sequence[str],
                    path: str | os.PathLike, title: str) -> Figure:
    """One scatter per (metric, searched variable): each trial's metric against its value.

    `variables` maps each searched spec path (a column of df) to its search kind (`choice`,
    `loguniform`, ...; '' if unknown: booleans and text are categories, numbers linear). Metrics no trial has a value of (e.g. consistency of one-session
    trials) get no row.
    """
    variables = dict(variables) or {"trial": "choice"}
    metrics = [m for m in metrics if m in df and df[m].notna().any()] or list(metrics[:1])
    width = max(6.4, 2.8 * len(variables) + 1)
    wrapped = "\n".join(textwrap.fill(line, width=int(width * 11)) for line in title.splitlines())
    fig, axes = plot.new_figure(len(metrics), wrapped, width=width,
                                ncols=len(variables), sharex="col")
    fig.set_figheight(1.6 + 1.9 * len(metrics))
    for j, (var, kind) in enumerate(variables.items()):
        for i, metric in enumerate(metrics):
            _scatter(axes[i, j], df[var], df[metric], kind)
            if j == 0:
                axes[i, j].set_ylabel(metric, fontsize="small")
        axes[-1, j].set_xlabel(f"{var.rpartition('.')[2]}" + (f" ({kind})" if kind else ""), fontsize="small")
        axes[-1, j].tick_params(axis="x", labelrotation=30, labelsize="x-small")
    return plot.save(fig, path)


def plot_profiles(profiles: Mapping[str, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]],
                  path: str | os.PathLike, title: str, xlabel: str) -> Figure:
    """Performance profiles: per name, (taus, fraction of runs above tau, band low, band high)."""
    fig, axes = plot.new_figure(1, title, width=7.0)
    ax = axes[0, 0]
    for name, (taus, fraction, low, high) in profiles.items():
        (line,) = ax.plot(taus, fraction, lw=1.6, label=name, drawstyle="steps-post")
        if np.isfinite(low).any():
            ax.fill_between(taus, low, high, color=line.get_color(), alpha=0.2, lw=0, step="post")
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("fraction of sessions above")
    ax.legend(loc="best", fontsize="x-small")
    return plot.save(fig, path)
