"""A training session's callbacks (slm_lab/experiment/loop.py): the log line, the checkpoint
files, a search's reports. The eval episodes (evaluate.RigorousEval), the progress line
(progress.ProgressLine) and the trackers (trackers.Trackers: TensorBoard, MLflow, W&B, each
fed every train row at its frame) are callbacks in their own modules.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

import numpy as np
import pandas as pd

from slm_lab.agent.metrics import COLUMNS
from slm_lab.experiment import checkpoint
from slm_lab.experiment.loop import Callback, Loop
from slm_lab.experiment.run_data import RunDir
from slm_lab.lib import logger, util

log = logger.get_logger(__name__)


class LogLine(Callback):
    """One log line per train row; at debug level while a progress line shows the same."""

    def __init__(self, prename: str, quiet: bool):
        self.prename, self.level = prename, logging.DEBUG if quiet else logging.INFO

    def on_log(self, loop: Loop, row: dict) -> None:
        loss = f"loss {row['loss']:.4g}" if row["opt_step"] else "no update yet"  # no loss before one
        log.log(self.level, f"{self.prename} frame {row['frame']:>8} | fps {row['fps']:>7.0f} | return "
                            f"{row['total_reward']:8.2f} | ma {row['total_reward_ma']:8.2f} | {loss}")


class SessionFiles(Callback):
    """A session's files at each eval checkpoint, in this order, each written atomically: the
    dataframes, the model files (and the best-so-far copies when total_reward_ma improves), the
    resume checkpoint. Without a separate eval the train rows are saved once, as the eval rows."""

    def __init__(self, run_dir: RunDir, prename: str, agent, env, with_memory: bool):
        self.run_dir, self.prename, self.agent, self.env = run_dir, prename, agent, env
        self.with_memory = with_memory
        self.best_ma = -np.inf

    def on_checkpoint(self, loop: Loop) -> None:
        rows = self.agent.metrics.rows["eval"]
        self.save_dfs()
        self.agent.save(str(self.run_dir.model_prepath(self.prename)))
        if rows and rows[-1]["total_reward_ma"] > self.best_ma:
            self.best_ma = rows[-1]["total_reward_ma"]
            self.agent.save(str(self.run_dir.model_prepath(self.prename, best=True)))
        self.save_resume()

    def df_files(self) -> dict[str, str]:
        """Rows kind → file kind."""
        return {"train": "train", "eval": "eval"} if self.agent.metrics.separate_eval else {"train": "eval"}

    def dfs(self) -> dict[str, pd.DataFrame]:
        """The dataframes by file kind."""
        return {file: self.agent.metrics.df(kind) for kind, file in self.df_files().items()}

    def save_dfs(self) -> None:
        for file, df in self.dfs().items():
            util.atomic_write_csv(df, self.run_dir.session_df(self.prename, file))

    def save_resume(self) -> None:
        session_state = {"best_ma": float(self.best_ma), "frame": self.env.clock.frame}
        checkpoint.save(self.run_dir.resume_file(self.prename), session_state, self.agent, self.env,
                        with_memory=self.with_memory)

    def resume(self) -> int:
        """Restore the resume checkpoint, then the dataframes up to its frame; that frame."""
        session_state = checkpoint.restore(checkpoint.load(self.run_dir.resume_file(self.prename)),
                                           self.agent, self.env)
        self.best_ma = session_state["best_ma"]
        frame = session_state["frame"]
        for kind, file in self.df_files().items():
            path = self.run_dir.session_df(self.prename, file)
            df = pd.read_csv(path) if path.exists() else pd.DataFrame(columns=COLUMNS)
            self.agent.metrics.load_df(kind, df[df["frame"] <= frame])
        return frame


class Report(Callback):
    """`report(row)` with each eval row once it is saved (e.g. a Ray Tune report): the train
    rows without a separate eval, else the eval rows."""

    def __init__(self, report: Callable[[dict], None], separate_eval: bool):
        self.report, self.separate_eval = report, separate_eval

    def on_log(self, loop: Loop, row: dict) -> None:
        if not self.separate_eval:
            self.report(row)

    def on_checkpoint(self, loop: Loop) -> None:
        if self.separate_eval:
            self.report(loop.agent.metrics.rows["eval"][-1])
