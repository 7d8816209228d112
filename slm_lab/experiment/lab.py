"""Lab modes (docs/ARCHITECTURE.md §4): what `slm-lab run SPEC_FILE SPEC_NAME MODE` does.

Everything a spec can be checked for is checked before its run folder is made: the spec itself
(slm_lab/spec), then its env and agent, built once (preflight.check_runnable).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from slm_lab.experiment.analysis import format_summary
from slm_lab.experiment import resume
from slm_lab.experiment.control import Trial
from slm_lab.experiment.loop import Callback, Loop
from slm_lab.experiment.preflight import check_runnable
from slm_lab.experiment.run_data import RunDir
from slm_lab.experiment.trackers import prepare as prepare_trackers
from slm_lab.lib import logger, util
from slm_lab.lib.error import LabError
from slm_lab.spec.validate import Spec, fan_out_sets, load_spec, spec_to_dict

log = logger.get_logger(__name__)
DEV_MAX_FRAME = 10_000
DEV_PROBE_FRAMES = 100_000  # dev mode grows to one update, up to this many frames
DATA_DIR = Path("data")
ALL_MODES = ("dev, train, search, train@{run_dir|latest}, enjoy@{run_dir|latest|session_spec_file}, "
             "eval@{run_dir|latest|session_spec_file}")


@dataclass
class Run:
    """What one run of a spec gave: the spec it ran, its run folder and its result (trial
    metrics; search: the experiment dataframe; enjoy: the episode returns; eval: eval metrics)."""

    spec: Spec
    run_dir: RunDir
    result: Any


def run_lab(spec_file: str | Path | dict, spec_name: str, mode: str, sets: dict[str, Any] | None = None,
            **options):
    """Run one spec in `mode`; returns the trial's metrics (enjoy: the episode returns; search:
    the experiment dataframe). `options`: those of `run_specs`.

    A book spec with `spec_params` runs once per combination of its lists (one per env of
    `${env}`), one after another, unless `--set` fills them; then a list of results is returned.
    """
    runs = run_specs(spec_file, spec_name, mode, sets, **options)
    return [r.result for r in runs] if len(runs) > 1 else runs[0].result


def run_specs(spec_file: str | Path | dict, spec_name: str, mode: str, sets: dict[str, Any] | None = None,
              episodes: int = 5, record: bool = False, ray_address: str | None = None,
              stochastic: bool = False, use_spec_file: bool = False, data_dir: Path | None = None) -> list[Run]:
    """The runs of `mode` (one, or one per `spec_params` combination), each a `Run`.

    `spec_file`: a path, or a dict of spec name → spec built in code. `ray_address`: search on
    that Ray cluster instead of in-process. `stochastic`: enjoy@ / eval@ sample actions instead
    of playing greedily. `use_spec_file`: train@ re-reads `spec_file` instead of the run's own spec.
    `data_dir`: the folder of run folders (default DATA_DIR).
    """
    _check_mode(mode)
    data_dir = data_dir or DATA_DIR
    if mode.startswith("train@"):
        target = mode.removeprefix("train@")
        return [_resume(resume.find_run_dir(spec_name, target, data_dir), spec_name, sets,
                        spec_file if use_spec_file else None)]
    if mode.startswith(("enjoy@", "eval@")):
        return [_play(spec_file, spec_name, mode, sets, episodes, record, stochastic, data_dir)]
    runs = fan_out_sets(spec_file, spec_name, sets)
    if len(runs) > 1:
        fans = [{k: v for k, v in r.items() if k not in (sets or {})} for r in runs]
        log.info(f"{spec_name}: spec_params gives {len(runs)} runs, one after another: {fans}")
    return [_run_new(spec_file, spec_name, mode, r, ray_address, data_dir) for r in runs]


def _run_new(spec_file: str | Path | dict, spec_name: str, mode: str, sets: dict | None,
             ray_address: str | None, data_dir: Path) -> Run:
    spec = load_spec(spec_file, spec_name, sets)
    if mode == "search":
        if not spec.search:  # before the run folder exists: bad input writes nothing
            raise LabError(f"search mode: spec '{spec.name}' has no search section")
        from slm_lab.experiment.search import check_search

        check_search(spec)
        check_runnable(spec)
        spec = prepare_trackers(spec)
        run_dir = _create_run_dir(spec.name, data_dir)
        return Run(spec, run_dir, _search(spec, run_dir, sets, ray_address))
    if mode == "dev":  # checked first: the first-update probe builds the env and agent too
        dev = dev_spec(spec)
        check_runnable(dev)
        spec = fit_first_update(dev, spec.env.max_frame)
    else:
        check_runnable(spec)
    spec = prepare_trackers(spec)  # a bad MLflow store stops the run here, before its folder is made
    run_dir = _create_run_dir(spec.name, data_dir)
    return Run(spec, run_dir, _train(spec, run_dir, mode, sets))


def _resume(run_dir: RunDir, spec_name: str, sets: dict | None, spec_file: str | Path | dict | None) -> Run:
    """train@: continue every session from its checkpoint, up to the spec's max_frame."""
    spec = resume.resumed_spec(run_dir, spec_name, sets, spec_file)
    frames = resume.session_frames(run_dir, spec)
    budget = resume.session_max_frame(spec)
    if min(frames) >= budget:
        metrics_path = run_dir.trial_metrics(RunDir.prename(spec.name, 0), top=True)
        print(f"\n{spec.name}: nothing left to train: every session reached its {budget} frames "
              f"(checkpoints at {frames}); to train on, resume with a larger max_frame, e.g. "
              f"--set env.max_frame={2 * spec.env.max_frame}\n  run folder: {run_dir.root}")
        return Run(spec, run_dir, util.read_json(metrics_path) if metrics_path.exists() else {})
    check_runnable(spec)
    resume.record_resume(run_dir, spec, frames, sets)
    return Run(spec, run_dir, _train(spec, run_dir, f"train@{run_dir.root}", sets, resume=True))


def _play(spec_file: str | Path | dict, spec_name: str, mode: str, sets: dict | None, episodes: int,
          record: bool, stochastic: bool, data_dir: Path) -> Run:
    """enjoy@ / eval@ of a session: a run folder's (or the newest run's) first, or the one named."""
    from slm_lab.experiment import enjoy

    kind, _, target = mode.partition("@")
    if target == "latest" or Path(target).is_dir():
        run_dir = resume.find_run_dir(spec_name, target, data_dir, mode=kind)
        spec_path = run_dir.spec_file(RunDir.prename(spec_name, 0, 0))
    elif isinstance(spec_file, dict):
        raise LabError(f"{mode}: a spec built in code has no session beside it; name a run folder or 'latest'")
    else:
        spec_path = enjoy.session_spec_path(mode, spec_file)
    spec = load_spec(spec_path, spec_name, sets)  # the session's own spec, as it was trained
    play = enjoy.evaluate if kind == "eval" else enjoy.enjoy
    options = {} if kind == "eval" else {"record": record}
    return Run(spec, RunDir(spec_path.parent), play(spec, spec_path, episodes, stochastic=stochastic, **options))


def _train(spec: Spec, run_dir: RunDir, mode: str, sets: dict | None, resume: bool = False) -> dict:
    handler = logger.add_file_handler(str(run_dir.log_file(spec.name)))
    start = time.perf_counter()
    try:  # removed after the run, so that a later run in this process does not log into this one
        if not resume:
            run_dir.write_spec(spec.name, spec_to_dict(spec), spec.name, mode=mode, sets=sets or {})
        log.info(f"{mode} {spec.name} ({spec.agent.algorithm.name} on {spec.env.name}, "
                 f"{spec.meta.max_session} session(s), {spec.env.max_frame} frames) → {run_dir.root}")
        metrics = Trial(spec, run_dir, resume=resume).run()
    finally:
        logger.remove_handler(handler)
    _report(spec, run_dir, metrics, time.perf_counter() - start)
    return metrics


def _search(spec: Spec, run_dir: RunDir, sets: dict | None, ray_address: str | None):
    from slm_lab.experiment.search import Experiment

    handler = logger.add_file_handler(str(run_dir.log_file(spec.name)))
    start = time.perf_counter()
    try:
        run_dir.write_spec(spec.name, spec_to_dict(spec), spec.name, mode="search", sets=sets or {})
        log.info(f"search {spec.name} ({spec.agent.algorithm.name} on {spec.env.name}, {len(spec.search)} "
                 f"searched key(s), max_trial {spec.meta.max_trial}) → {run_dir.root}")
        df = Experiment(spec, run_dir, ray_address).run()
    finally:
        logger.remove_handler(handler)
    cols = ["trial", *df.columns[1:df.columns.get_loc("status")], "status", "strength", "total_reward_ma"]
    print(f"\n{spec.name} search done in {format_wall(time.perf_counter() - start)}, strongest first:\n"
          f"{df[cols].to_string(index=False)}\n"
          f"  experiment dataframe: {run_dir.experiment_df(spec.name)}\n"
          f"  graphs:  {run_dir.root / 'graph'}\n  run folder: {run_dir.root}")
    return df


def _check_mode(mode: str) -> None:
    if mode not in ("dev", "train", "search") and not mode.startswith(("train@", "enjoy@", "eval@")):
        raise LabError(f"unknown mode '{mode}'; expected one of {ALL_MODES}")


def _create_run_dir(spec_name: str, data_dir: Path) -> RunDir:
    try:
        return RunDir.create(spec_name, data_dir)
    except OSError as err:
        raise LabError(f"cannot write the run folder under '{data_dir.resolve()}': {err.strerror or err}") from err


def dev_spec(spec: Spec) -> Spec:
    """Dev mode: one session, a few thousand frames, checkpoints often, debug logging."""
    logger.set_level("DEBUG")
    spec = spec.model_copy(deep=True)
    spec.meta.max_session = 1
    spec.env.max_frame = min(spec.env.max_frame, DEV_MAX_FRAME)
    spec.meta.eval_frequency = min(spec.meta.eval_frequency, spec.env.max_frame // 10 or 1)
    spec.meta.log_frequency = spec.meta.eval_frequency
    return spec


def first_update_frame(spec: Spec, limit: int) -> int | None:
    """The frame at which the agent's memory first holds a batch to train on, found by acting
    (with no training) for up to `limit` frames; None if it holds none by then, or if the
    algorithm trains no net (Random)."""
    from slm_lab.agent.agent import Agent
    from slm_lab.env import make_env

    env = make_env(spec.env.model_copy(update={"max_frame": limit}), seed=0)
    try:
        agent = Agent(spec, env)
        if not agent.algorithm.nets:
            return None
        probe = _FirstBatch(limit)
        Loop(agent, env, [probe], learn=False).run(seed=0)
        return probe.frame
    finally:
        env.close()


class _FirstBatch(Callback):
    """Fills the agent's memory without training; stops at its first batch (`frame`) or at `limit` frames."""

    def __init__(self, limit: int):
        self.limit, self.frame = limit, None

    def on_step(self, loop: Loop) -> bool:
        loop.agent.memory.update(*loop.transition)
        if loop.agent.algorithm.schedule.due(loop.agent.memory):
            self.frame = loop.env.clock.frame
        return self.frame is None and loop.env.clock.frame < self.limit


def fit_first_update(spec: Spec, spec_max_frame: int) -> Spec:
    """Dev mode's frame cap, grown to the first update where that comes later (so that a dev
    run trains at least once), or a warning that says why it cannot."""
    if spec.env.max_frame >= spec_max_frame:
        return spec
    limit = min(spec_max_frame, DEV_PROBE_FRAMES)
    frame = first_update_frame(spec, limit)
    if frame is None:
        log.warning(f"dev: {spec.name}'s first update comes after {limit} frames (its memory holds no batch by "
                    f"then): this dev run of {spec.env.max_frame} frames will not train")
    elif frame > spec.env.max_frame:
        log.info(f"dev: {spec.name}'s first update is at frame {frame}: max_frame {spec.env.max_frame} → {frame}")
        spec = spec.model_copy(deep=True)
        spec.env.max_frame = frame
    return spec


def format_wall(seconds: float) -> str:
    """12.3 s, 4 min 05 s or 2 h 03 min."""
    if seconds < 60:
        return f"{seconds:.1f} s"
    minutes, secs = divmod(round(seconds), 60)
    return f"{minutes} min {secs:02d} s" if minutes < 60 else f"{minutes // 60} h {minutes % 60:02d} min"


def _report(spec: Spec, run_dir: RunDir, metrics: dict, wall: float) -> None:
    headline, *details = format_summary(
        metrics, ("final_return", "total_reward_ma", "strength", "stability", "consistency"))
    print(f"\n{spec.name} done in {format_wall(wall)}: {headline}\n" + "".join(f"  {line}\n" for line in details) +
          f"  metrics: {run_dir.trial_metrics(RunDir.prename(spec.name, 0), top=True)}\n"
          f"  graphs:  {run_dir.root / 'graph'}\n  run folder: {run_dir.root}")
