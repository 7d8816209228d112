"""Session → Trial (DESIGN.md §1): one agent in one env with one seed; sessions over seeds."""

from __future__ import annotations

import multiprocessing as mp
import shutil
import traceback

import numpy as np
import pandas as pd
import torch

from slm_lab.agent.agent import Agent
from slm_lab.env import make_env
from slm_lab.experiment import analysis
from slm_lab.experiment.random_baseline import get_random_baseline
from slm_lab.experiment.run_data import RunDir
from slm_lab.lib import logger, plot, util
from slm_lab.lib.error import LabError
from slm_lab.spec import Spec, load_spec_dict, spec_to_dict

log = logger.get_logger(__name__)


class Session:
    """The book's control loop (Algorithm 1.1), batched over `num_envs`, with checkpoints."""

    def __init__(self, spec: Spec, run_dir: RunDir, trial: int, session: int, seed: int):
        self.spec, self.run_dir, self.seed = spec, run_dir, seed
        self.prename = RunDir.prename(spec.name, trial, session)
        util.set_random_seed(seed)
        torch.set_num_threads(1)  # sessions run side by side; small nets gain nothing from threads
        self.env = make_env(spec.env, seed)
        self.agent = Agent(spec, self.env)
        meta = spec.meta
        self.log_frequency = meta.log_frequency or meta.eval_frequency
        self.eval_frequency = meta.eval_frequency
        self.best_ma = -np.inf
        self.tb = util.TensorBoardLogger(str(run_dir.path("log", self.prename)))

    def run(self) -> dict:
        """Train to max_frame; return the session metrics."""
        clock, env, agent = self.env.clock, self.env, self.agent
        next_log, next_eval = self.log_frequency, self.eval_frequency
        state = env.reset()
        while not env.done:
            action = agent.act(state)
            next_state, reward, terminated, truncated, info = env.step(action)
            agent.update(state, action, reward, info["final_obs"], terminated, truncated)
            state = next_state
            if clock.frame >= next_log:
                next_log += self.log_frequency
                self._log_checkpoint()
            if clock.frame >= next_eval:
                next_eval += self.eval_frequency
                self._eval_checkpoint()
        if not agent.metrics.rows["eval"] or agent.metrics.rows["eval"][-1]["frame"] != clock.frame:
            self._eval_checkpoint()
        return self._finish()

    def _log_checkpoint(self) -> None:
        row = self.agent.metrics.add_row("train")
        self.tb.log_row(row, row["frame"])
        log.info(f"{self.prename} frame {row['frame']:>8} | fps {row['fps']:>7.0f} | return "
                 f"{row['total_reward']:8.2f} | ma {row['total_reward_ma']:8.2f} | loss {row['loss']:.4g}")

    def _eval_checkpoint(self) -> None:
        row = self.agent.metrics.add_row("eval")
        self._check_finite(row)
        self._save_dfs()
        prepath = str(self.run_dir.path("model", self.prename))
        self.agent.save(prepath)
        if row["total_reward_ma"] > self.best_ma:
            self.best_ma = row["total_reward_ma"]
            self.agent.save(f"{prepath}_ckpt-best")

    def _check_finite(self, row: dict) -> None:
        """Stop before a diverged net overwrites the last good checkpoint."""
        if row["opt_step"] > 0 and not np.isfinite(row["loss"]):
            raise LabError(f"{self.prename}: loss is {row['loss']} at frame {row['frame']}; the last "
                           f"good checkpoint is in {self.run_dir.path('model', '')}")

    def _save_dfs(self) -> None:
        for kind in ("train", "eval"):
            df = self.agent.metrics.df(kind)
            util.atomic_write_csv(df, self.run_dir.path("info", f"{self.prename}_session_df_{kind}.csv"))

    def _finish(self) -> dict:
        self._save_dfs()
        eval_df = self.agent.metrics.df("eval")
        metrics = analysis.calc_session_metrics(eval_df, get_random_baseline(self.env.name))
        util.atomic_write_json(self.run_dir.path("info", f"{self.prename}_session_metrics_scalar.json"), metrics)
        for kind in ("train", "eval"):
            plot.plot_session(self.agent.metrics.df(kind),
                              self.run_dir.path("graph", f"{self.prename}_session_graph_{kind}.png"),
                              f"{self.prename} ({kind})")
        self.tb.close()
        self.env.close()
        return metrics


def run_session(spec_dict: dict, root: str, trial: int, session: int, seed: int) -> dict | Exception:
    """Process entry point: rebuild the spec, run one session, return its metrics.

    A crash is logged with its traceback in the session's log and returned, not raised, so that
    one crashed session does not take the trial's other sessions down.
    """
    spec = load_spec_dict(spec_dict)
    run_dir = RunDir(root)
    prename = RunDir.prename(spec.name, trial, session)
    run_dir.write_spec(spec.name, spec_dict, prename, seed=seed, trial=trial, session=session)
    handler = logger.add_file_handler(str(run_dir.path("log", f"{prename}.log")))
    try:
        return Session(spec, run_dir, trial, session, seed).run()
    except Exception as err:  # noqa: BLE001
        log.error(f"{prename} crashed:\n{traceback.format_exc()}")
        return err
    finally:
        logger.remove_handler(handler)


class Trial:
    """`max_session` sessions of one spec over different seeds, in parallel processes."""

    def __init__(self, spec: Spec, run_dir: RunDir, trial: int = 0):
        self.spec, self.run_dir, self.trial = spec, run_dir, trial
        self.prename = RunDir.prename(spec.name, trial)
        self.seed = spec.meta.random_seed if spec.meta.random_seed is not None else _fresh_seed()

    def run(self) -> dict:
        spec_dict = spec_to_dict(self.spec)
        n = self.spec.meta.max_session
        seeds = [self.seed + s for s in range(n)]
        self.run_dir.write_spec(self.spec.name, spec_dict, self.prename, seeds=seeds, trial=self.trial)
        results = self._run_sessions(spec_dict, seeds)
        done = {s: m for s, m in results.items() if not isinstance(m, Exception)}
        errors = {s: e for s, e in results.items() if isinstance(e, Exception)}
        for s, err in errors.items():
            log.error(f"{self.prename}_s{s} crashed ({err.__class__.__name__}: {err}); "
                      f"the other sessions' data is kept")
        if not done:
            first = next(iter(errors.values()))
            raise first if isinstance(first, LabError) else LabError(
                f"{self.prename}: every session crashed, first with {first.__class__.__name__}: "
                f"{first}; see {self.run_dir.root / 'log'}")
        return self._analyse(done)

    def _run_sessions(self, spec_dict: dict, seeds: list[int]) -> dict[int, dict | Exception]:
        args = [(spec_dict, str(self.run_dir.root), self.trial, s, seed) for s, seed in enumerate(seeds)]
        if len(args) == 1:
            return {0: run_session(*args[0])}
        # one process per session, so a session killed outright cannot break the others
        ctx = mp.get_context("spawn")
        pipes = [ctx.Pipe(duplex=False) for _ in args]
        procs = [ctx.Process(target=_session_worker, args=(send, *a), daemon=True)
                 for (_, send), a in zip(pipes, args)]
        for proc, (_, send) in zip(procs, pipes):
            proc.start()
            send.close()  # the child holds the only writer now, so its death ends recv()
        results = {s: _receive(recv, proc) for s, ((recv, _), proc) in enumerate(zip(pipes, procs))}
        for proc in procs:
            proc.join()
        return results

    def _analyse(self, session_metrics: dict[int, dict]) -> dict:
        dfs = [pd.read_csv(self.run_dir.path("info", f"{self.prename}_s{s}_session_df_eval.csv"))
               for s in session_metrics]
        metrics = analysis.calc_trial_metrics(list(session_metrics.values()), dfs)
        metrics["sessions"] = sorted(session_metrics)
        name = f"{self.prename}_trial_metrics_scalar.json"
        util.atomic_write_json(self.run_dir.path("info", name), metrics)
        util.atomic_write_json(self.run_dir.path("", name), metrics)
        graph = f"{self.prename}_trial_graph_mean_returns.png"
        plot.plot_trial(dfs, self.run_dir.path("graph", graph), self.prename)
        shutil.copyfile(self.run_dir.path("graph", graph), self.run_dir.path("", graph))
        return metrics


def _session_worker(send, *args) -> None:
    send.send(run_session(*args))
    send.close()


def _receive(recv, proc) -> dict | Exception:
    """A session's result, or why its process ended without one."""
    try:
        return recv.recv()
    except EOFError:
        proc.join()
        return RuntimeError(f"session process exited with code {proc.exitcode} before reporting")


def _fresh_seed() -> int:
    return int(np.random.SeedSequence().entropy % 2**31)
