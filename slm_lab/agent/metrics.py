"""MetricsTracker: the rows of a session's dataframes, one per checkpoint (docs/ARCHITECTURE.md §5)."""

from __future__ import annotations

import numpy as np
import pandas as pd

MA_WINDOW = 100  # total_reward_ma averages the last 100 checkpoint returns
# columns of the session dataframes (info/*_session_df_{train|eval}.csv); one row per checkpoint
COLUMNS = [
    "epi", "t", "wall_t", "opt_step", "frame", "fps", "total_reward", "total_reward_ma",
    "loss", "lr", "explore_var", "entropy_coef", "entropy", "grad_norm",
]


class MetricsTracker:
    """Collects `train` rows (every log_frequency frames) and `eval` rows (every eval_frequency).

    Without a separate eval (`meta.rigorous_eval`), the eval rows ARE the train rows, as the
    original lab's eval_df is its train_df then: the metrics average returns logged every
    log_frequency frames. Rows are made only at checkpoints, so reading values that may sync a
    device is fine here.
    """

    def __init__(self, env, algorithm, separate_eval: bool = False):
        self.env, self.algorithm = env, algorithm
        train: list[dict] = []
        self.rows: dict[str, list[dict]] = {"train": train, "eval": [] if separate_eval else train}
        self.separate_eval = separate_eval
        self._last = {"train": (0, 0.0), "eval": (0, 0.0)}  # (frame, wall_t) at the last row

    def add_row(self, kind: str, total_reward: float | None = None) -> dict:
        """Append a row of `kind` ('train' or 'eval'); `total_reward` overrides the env's."""
        assert kind == "train" or self.separate_eval, "eval rows are the train rows without a separate eval"
        clock = self.env.clock
        frame, wall_t = clock.frame, clock.wall_t
        last_frame, last_wall = self._last[kind]
        ret = self.env.total_reward if total_reward is None else total_reward
        returns = [r["total_reward"] for r in self.rows[kind][-(MA_WINDOW - 1):]] + [ret]
        row = {
            "epi": clock.epi, "t": clock.t, "wall_t": wall_t, "opt_step": clock.opt_step,
            "frame": frame, "fps": (frame - last_frame) / max(wall_t - last_wall, 1e-9),
            "total_reward": ret, "total_reward_ma": _nanmean(returns),
            "entropy_coef": np.nan, "explore_var": np.nan, "entropy": np.nan,
            **self.algorithm.metrics(),
        }
        self.rows[kind].append(row)
        self._last[kind] = (frame, wall_t)
        return row

    def df(self, kind: str) -> pd.DataFrame:
        return pd.DataFrame(self.rows[kind], columns=COLUMNS)

    def load_df(self, kind: str, df: pd.DataFrame) -> None:
        """Continue from a saved dataframe (resume)."""
        if kind == "eval" and not self.separate_eval:
            return  # the train rows
        self.rows[kind][:] = df.to_dict("records")
        if len(df):
            self._last[kind] = (int(df["frame"].iloc[-1]), float(df["wall_t"].iloc[-1]))


def _nanmean(values: list[float]) -> float:
    finite = [v for v in values if v == v]
    return float(np.mean(finite)) if finite else float("nan")
