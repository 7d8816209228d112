"""Session → Trial (docs/ARCHITECTURE.md §1, §2): one agent in one env with one seed; sessions over seeds."""

from __future__ import annotations

import functools
import multiprocessing as mp
import os
import threading
import traceback
from collections.abc import Callable

import numpy as np

from slm_lab.agent.agent import Agent
from slm_lab.agent.hogwild import GlobalNets
from slm_lab.agent.net.base import NonFiniteError
from slm_lab.env import make_env
from slm_lab.experiment import analysis, checkpoint
from slm_lab.experiment.callbacks import LogLine, Report, SessionFiles
from slm_lab.experiment.evaluate import RigorousEval
from slm_lab.experiment.loop import Callback, Loop
from slm_lab.experiment.progress import ProgressLine
from slm_lab.experiment.run_data import RunDir
from slm_lab.experiment.trackers import Trackers
from slm_lab.lib import logger, util
from slm_lab.lib.error import LabError
from slm_lab.lib.signals import StopRequest
from slm_lab.spec.validate import Spec, load_spec_dict, spec_to_dict

log = logger.get_logger(__name__)


class Session:
    """One agent in one env with one seed, trained to max_frame by the loop (loop.py) with the
    session's callbacks, in this order: the rigorous eval (with `meta.rigorous_eval`), the
    trackers (TensorBoard and `meta.trackers`), the log line, the checkpoint files, the `on_eval`
    report, the progress line.

    Log checkpoints (every log_frequency frames) add a train row; eval checkpoints (every
    eval_frequency) add an eval row when `rigorous_eval` is set (else the train rows are the
    eval rows, as in the original lab) and write the dataframes, the model files and the
    resume checkpoint (callbacks.SessionFiles).
    """

    def __init__(self, spec: Spec, run_dir: RunDir, trial: int, session: int, seed: int,
                 resume: bool = False, progress: bool = False, on_eval: Callable[[dict], None] | None = None,
                 global_nets: GlobalNets | None = None):
        self.spec, self.run_dir, self.seed = spec, run_dir, seed
        self.prename = RunDir.prename(spec.name, trial, session)
        util.set_random_seed(seed)
        util.init_torch(util.threads_per_process(spec.meta.max_session))
        self.env = make_env(spec.env, seed)
        self.agent = Agent(spec, self.env, global_nets)
        meta = spec.meta
        self.stop = StopRequest()  # entered while the loop runs
        evals = [RigorousEval(spec, seed, self.env)] if meta.rigorous_eval else []
        self.files = SessionFiles(run_dir, self.prename, self.agent, self.env, meta.checkpoint_memory)
        checkpoint_frame = self._resume() if resume else -1
        self.progress = ProgressLine(self.prename, self.env.max_frame, active=None if progress else False)
        self.trackers = Trackers(spec, run_dir, trial, session, seed)
        callbacks = [*evals, self.trackers, LogLine(self.prename, quiet=self.progress.active), self.files]
        if on_eval is not None:  # e.g. a Ray Tune report
            callbacks.append(Report(on_eval, separate_eval=bool(meta.rigorous_eval)))
        self.loop = Loop(self.agent, self.env, [_StopOn(self.stop), *callbacks, self.progress],
                         log_frequency=meta.log_frequency or meta.eval_frequency,
                         eval_frequency=meta.eval_frequency, checkpoint_frame=checkpoint_frame)

    def run(self) -> dict:
        """Train to max_frame; return the session metrics. SIGINT/SIGTERM checkpoint and stop."""
        try:
            return self._run()
        except BaseException:
            self.trackers.close(status="FAILED")  # after an interruption's close it does nothing
            raise

    def _run(self) -> dict:
        frame = self.env.clock.frame
        with self.stop:
            try:
                self.loop.run(seed=self.seed + frame if frame else None)
            except NonFiniteError as err:
                raise LabError(f"{self.prename}: {err} (frame {self.env.clock.frame}); the last good checkpoint "
                               f"is in {self.run_dir.path('model', '')}: resume with train@{self.run_dir.root}") from err
        if self.stop:
            self._interrupted(self.stop.signum)
        return self._finish()

    def _resume(self) -> int:
        """Continue from the resume checkpoint; the frame of its eval checkpoint."""
        frame = self.files.resume()
        log.info(f"{self.prename} resumes at frame {frame} from {self.run_dir.resume_file(self.prename)}")
        return frame

    def _interrupted(self, signum: int) -> None:
        self.files.save_dfs()
        self.files.save_resume()
        self.trackers.close(step=self.env.clock.frame, status="KILLED")
        self.env.close()
        raise Interrupted(f"{self.prename} stopped by signal {signum} at frame {self.env.clock.frame}; "
                          f"checkpoint saved, resume with train@{self.run_dir.root}", signum)

    def _finish(self) -> dict:
        self.files.save_dfs()
        metrics = analysis.save_session_analysis(self.spec, self.run_dir, self.prename, self.files.dfs())
        if not self.env.clock.opt_step and self.agent.algorithm.nets:
            log.warning(f"{self.prename} ended at frame {self.env.clock.frame} without a single update (no first "
                        f"batch): its metrics are an untrained agent's; raise env.max_frame or lower what the "
                        f"first batch waits for (training_frequency, training_start_step, time_horizon, batch_size)")
        self.trackers.close(metrics, self.env.clock.frame)
        self.env.close()
        return metrics


class _StopOn(Callback):
    """Stops the loop once a signal came (the loop then ends without its last checkpoints)."""

    def __init__(self, stop: StopRequest):
        self.stop = stop

    def on_step(self, loop: Loop) -> bool:
        return not self.stop


class Interrupted(LabError):
    """A run stopped by SIGINT or SIGTERM after saving its checkpoint."""

    def __init__(self, message: str, signum: int = 2):
        super().__init__(message)
        self.signum = signum
        self.exit_code = 128 + signum

    def __reduce__(self):
        return Interrupted, (str(self), self.signum)


def run_session(spec_dict: dict, root: str, trial: int, session: int, seed: int, resume: bool = False,
                on_eval: Callable[[dict], None] | None = None,
                global_nets: GlobalNets | None = None) -> dict | Exception:
    """Process entry point: rebuild the spec, run one session, return its metrics.

    A crash is logged with its traceback in the session's log and returned, not raised, so that
    one crashed session does not take the trial's other sessions down.
    """
    spec = load_spec_dict(spec_dict)
    run_dir = RunDir(root)
    prename = RunDir.prename(spec.name, trial, session)
    run_dir.write_spec(spec.name, spec_dict, prename, seed=seed, trial=trial, session=session)
    handler = logger.add_file_handler(str(run_dir.log_file(prename)))
    try:
        return Session(spec, run_dir, trial, session, seed, resume=resume, progress=session == 0,
                       on_eval=on_eval, global_nets=global_nets).run()
    except Interrupted as err:
        log.warning(str(err))
        return err
    except LabError as err:  # the user's to fix: the message says what, no traceback needed
        log.error(f"{prename}: {err}")
        return err
    except Exception as err:  # noqa: BLE001
        log.error(f"{prename} crashed:\n{traceback.format_exc()}")
        return err
    finally:
        logger.remove_handler(handler)


class Trial:
    """`max_session` sessions of one spec over different seeds, in parallel processes.

    With `meta.distributed` the sessions are Hogwild workers of one global agent (book ch. 8):
    each trains the trial's global nets (slm_lab/agent/hogwild.py) for max_frame / max_session
    frames, and the trial's metrics and graph describe the global agent.

    With `resume`, each session continues from its checkpoint in `run_dir`, with the seeds
    the trial recorded there. `on_eval(frame, total_reward_ma)` (optional, e.g. a Ray Tune
    report) gets the sessions' mean total_reward_ma each time all sessions pass an eval checkpoint.
    """

    def __init__(self, spec: Spec, run_dir: RunDir, trial: int = 0, resume: bool = False,
                 on_eval: Callable[[int, float], None] | None = None):
        self.spec, self.run_dir, self.trial, self.resume = spec, run_dir, trial, resume
        self.on_eval = on_eval
        self.prename = RunDir.prename(spec.name, trial)
        self.seed = spec.meta.random_seed if spec.meta.random_seed is not None else _fresh_seed()

    def run(self) -> dict:
        spec_dict = spec_to_dict(self.spec)
        seeds = recorded_seeds(self.run_dir, self.prename, self.spec.meta.max_session) if self.resume else \
            session_seeds(self.seed, self.spec.meta.max_session, self.spec.env.num_envs)
        self.run_dir.write_spec(self.spec.name, spec_dict, self.prename, seeds=seeds, trial=self.trial)
        if self.spec.meta.distributed:  # the original lab's split: the workers share the frame budget
            spec_dict["env"]["max_frame"] = self.spec.env.max_frame // self.spec.meta.max_session
        results = self._run_sessions(spec_dict, seeds)
        done = {s: m for s, m in results.items() if not isinstance(m, Exception)}
        errors = {s: e for s, e in results.items() if isinstance(e, Exception)}
        interrupted = [e for e in errors.values() if isinstance(e, Interrupted)]
        if interrupted:
            raise Interrupted(f"{self.prename} stopped by signal; every session saved a checkpoint: "
                              f"resume with train@{self.run_dir.root}", interrupted[0].signum)
        for s, err in errors.items():
            log.error(f"{self.prename}_s{s} crashed ({err.__class__.__name__}: {err}); "
                      f"the other sessions' data is kept")
        if not done:
            first = next(iter(errors.values()))
            raise first if isinstance(first, LabError) else LabError(
                f"{self.prename}: every session crashed, first with {first.__class__.__name__}: "
                f"{first}; see {self.run_dir.root / 'log'}")
        return analysis.save_trial_analysis(self.spec, self.run_dir, self.trial, done)

    def _run_sessions(self, spec_dict: dict, seeds: list[int]) -> dict[int, dict | Exception]:
        args = [(spec_dict, str(self.run_dir.root), self.trial, s, seed, self.resume)
                for s, seed in enumerate(seeds)]
        evals = _EvalMean(len(args), self.on_eval) if self.on_eval else None
        global_nets = self._global_nets(spec_dict) if self.spec.meta.distributed else None
        if len(args) == 1:
            return {0: run_session(*args[0], on_eval=evals and functools.partial(evals.update, 0),
                                   global_nets=global_nets)}
        # one process per session, so a session killed outright cannot break the others
        ctx = session_context()
        pipes = [ctx.Pipe(duplex=False) for _ in args]
        queue = ctx.Queue() if evals else None
        environ = dict(os.environ)
        procs = [ctx.Process(target=_session_worker, args=(send, environ, *a), daemon=True,
                             kwargs={"on_eval": queue and functools.partial(_put_eval, queue, s),
                                     "global_nets": global_nets})
                 for s, ((_, send), a) in enumerate(zip(pipes, args))]
        drain = threading.Thread(target=_drain_evals, args=(queue, evals), daemon=True) if queue else None
        if drain:
            drain.start()
        for proc, (_, send) in zip(procs, pipes):
            proc.start()
            send.close()  # the child holds the only writer now, so its death ends recv()
        # a signal to this process is passed on, so that every session checkpoints and stops
        with StopRequest(on_signal=lambda signum: _signal_all(procs, signum)):
            results = {s: _receive(recv, proc) for s, ((recv, _), proc) in enumerate(zip(pipes, procs))}
        for proc in procs:
            proc.join()
        if drain:
            queue.put(None)
            drain.join()
        return results

    def _global_nets(self, spec_dict: dict) -> GlobalNets:
        """The global agent's nets, built here once; on resume, restored from session 0's checkpoint."""
        spec = load_spec_dict(spec_dict)
        util.set_random_seed(self.seed)
        env = make_env(spec.env, self.seed)
        try:
            agent = Agent(spec, env)
            if self.resume:
                path = self.run_dir.resume_file(RunDir.prename(spec.name, self.trial, 0))
                agent.algorithm.load_state_dict(checkpoint.load(path)["algorithm"])
            return GlobalNets.from_algorithm(agent.algorithm, spec.meta.distributed)
        finally:
            env.close()


def session_seeds(seed: int, max_session: int, num_envs: int) -> list[int]:
    """Session s's seed: seed + s · num_envs. Sub-env i of a session resets with its seed + i
    (make_env), so each session's env copies take a block of seeds of their own and no two
    sessions replay one env stream (with seed + s, sessions 0 and 1 of a 4-env trial shared 3 of
    their 4 copies' episodes); with one env per session it is seed + s, as before."""
    return [seed + s * num_envs for s in range(max_session)]


def recorded_seeds(run_dir: RunDir, prename: str, max_session: int) -> list[int]:
    """The session seeds a trial recorded in its spec file, one per session `max_session` asks for."""
    path = run_dir.spec_file(prename)
    if not path.exists():
        raise LabError(f"cannot resume: {path} is missing, so {run_dir.root} is not a run folder")
    seeds = util.read_json(path)["_run"]["seeds"]
    if len(seeds) != max_session:
        raise LabError(f"cannot resume {run_dir.root}: it ran {len(seeds)} session(s) and the spec asks for "
                       f"meta.max_session {max_session}; resume with --set meta.max_session={len(seeds)}")
    return seeds


def session_context() -> mp.context.BaseContext:
    """How session processes start: forked from a server that imported the lab once (on 2 cores a
    spawned session spends about 4 s importing torch and the lab before its first step), or
    spawned where a platform has no forkserver; never forked from this process, whose threads
    (torch's, Ray's) a fork would copy mid-state."""
    if "forkserver" not in mp.get_all_start_methods():
        return mp.get_context("spawn")
    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload([__name__])
    return ctx


def _session_worker(send, environ: dict[str, str], *args, on_eval=None, global_nets=None) -> None:
    # the environment at the session's start, as a spawned process gets it (the server's is
    # the environment of the server's start)
    os.environ.clear()
    os.environ.update(environ)
    send.send(run_session(*args, on_eval=on_eval, global_nets=global_nets))
    send.close()


class _EvalMean:
    """Sessions' latest eval rows → `callback(frame, mean total_reward_ma)` whenever the
    slowest session passes a new checkpoint, so every reported value covers all sessions."""

    def __init__(self, num_sessions: int, callback: Callable[[int, float], None]):
        self.num_sessions, self.callback = num_sessions, callback
        self.latest: dict[int, tuple[int, float]] = {}
        self.reported_frame = -1

    def update(self, session: int, row: dict) -> None:
        self.latest[session] = (int(row["frame"]), float(row["total_reward_ma"]))
        if len(self.latest) < self.num_sessions:
            return
        frame = min(f for f, _ in self.latest.values())
        if frame > self.reported_frame:
            self.reported_frame = frame
            mas = [ma for _, ma in self.latest.values() if np.isfinite(ma)]
            self.callback(frame, float(np.mean(mas)) if mas else float("nan"))


def _put_eval(queue, session: int, row: dict) -> None:
    queue.put((session, {"frame": row["frame"], "total_reward_ma": row["total_reward_ma"]}))


def _drain_evals(queue, evals: _EvalMean) -> None:
    """Parent side of the sessions' eval queue; None ends it."""
    while (item := queue.get()) is not None:
        evals.update(*item)


def _receive(recv, proc) -> dict | Exception:
    """A session's result, or why its process ended without one."""
    try:
        return recv.recv()
    except EOFError:
        proc.join()
        return RuntimeError(f"session process exited with code {proc.exitcode} before reporting")


def _signal_all(procs, signum: int) -> None:
    for proc in procs:
        if proc.is_alive():
            os.kill(proc.pid, signum)


def _fresh_seed() -> int:
    return int(np.random.SeedSequence().entropy % 2**31)
