"""Lab modes (docs/ARCHITECTURE.md §4): what `slm-lab run SPEC_FILE SPEC_NAME MODE` does."""

from __future__ import annotations

from pathlib import Path

from slm_lab.experiment.analysis import format_summary
from slm_lab.experiment.control import Trial
from slm_lab.experiment.run_data import RunDir
from slm_lab.lib import logger
from slm_lab.lib.error import LabError
from slm_lab.spec import Spec, fan_out_sets, load_spec, spec_to_dict

log = logger.get_logger(__name__)
DEV_MAX_FRAME = 10_000
DEV_PROBE_FRAMES = 100_000  # dev mode grows to one update, up to this many frames
DATA_DIR = Path("data")
ALL_MODES = "dev, train, search, train@{run_dir|latest}, enjoy@{session_spec_file}, eval@{session_spec_file}"


def run_lab(spec_file: str, spec_name: str, mode: str, sets: dict[str, str] | None = None,
            episodes: int = 5, record: bool = False, ray_address: str | None = None):
    """Run one spec in `mode`; returns the trial's metrics (enjoy: the episode returns; search:
    the experiment dataframe). `ray_address`: search on that Ray cluster instead of in-process.

    A book spec with `spec_params` runs once per combination of its lists (one per env of
    `${env}`), one after another, unless `--set` fills them; then a list of results is returned.
    """
    _check_mode(mode)
    if mode in ("dev", "train", "search"):
        runs = fan_out_sets(spec_file, spec_name, sets)
        if len(runs) > 1:
            fans = [{k: v for k, v in r.items() if k not in (sets or {})} for r in runs]
            log.info(f"{spec_name}: spec_params gives {len(runs)} runs, one after another: {fans}")
            return [_run_one(spec_file, spec_name, mode, r, episodes, record, ray_address) for r in runs]
    return _run_one(spec_file, spec_name, mode, sets, episodes, record, ray_address)


def _run_one(spec_file: str, spec_name: str, mode: str, sets: dict[str, str] | None, episodes: int,
             record: bool, ray_address: str | None):
    spec = load_spec(spec_file, spec_name, sets)
    if mode == "search":
        if not spec.search:  # before the run folder exists: bad input writes nothing
            raise LabError(f"search mode: spec '{spec.name}' has no search section")
        from slm_lab.experiment.search import check_search

        check_search(spec)
        return _search(spec, _create_run_dir(spec.name), sets, ray_address)
    if mode.startswith(("enjoy@", "eval@")):
        from slm_lab.experiment import enjoy

        spec_path = enjoy.session_spec_path(mode, spec_file)
        if mode.startswith("eval@"):
            return enjoy.evaluate(spec, spec_path, episodes)
        return enjoy.enjoy(spec, spec_path, episodes, record)
    if mode.startswith("train@"):
        return _train(spec, find_run_dir(spec.name, mode.removeprefix("train@")), mode, sets, resume=True)
    if mode == "dev":
        spec = fit_first_update(dev_spec(spec), spec.env.max_frame)
    return _train(spec, _create_run_dir(spec.name), mode, sets)


def _train(spec: Spec, run_dir: RunDir, mode: str, sets: dict | None, resume: bool = False) -> dict:
    handler = logger.add_file_handler(str(run_dir.path("log", f"{spec.name}.log")))
    try:  # removed after the run, so that a later run in this process does not log into this one
        if not resume:
            run_dir.write_spec(spec.name, spec_to_dict(spec), spec.name, mode=mode, sets=sets or {})
        log.info(f"{mode} {spec.name} ({spec.agent.algorithm.name} on {spec.env.name}, "
                 f"{spec.meta.max_session} session(s), {spec.env.max_frame} frames) → {run_dir.root}")
        metrics = Trial(spec, run_dir, resume=resume).run()
    finally:
        logger.remove_handler(handler)
    _report(spec, run_dir, metrics)
    return metrics


def _search(spec: Spec, run_dir: RunDir, sets: dict | None, ray_address: str | None):
    from slm_lab.experiment.search import Experiment

    handler = logger.add_file_handler(str(run_dir.path("log", f"{spec.name}.log")))
    try:
        run_dir.write_spec(spec.name, spec_to_dict(spec), spec.name, mode="search", sets=sets or {})
        log.info(f"search {spec.name} ({spec.agent.algorithm.name} on {spec.env.name}, {len(spec.search)} "
                 f"searched key(s), max_trial {spec.meta.max_trial}) → {run_dir.root}")
        df = Experiment(spec, run_dir, ray_address).run()
    finally:
        logger.remove_handler(handler)
    cols = ["trial", *df.columns[1:df.columns.get_loc("status")], "status", "strength", "total_reward_ma"]
    print(f"\n{spec.name} search done, strongest first:\n{df[cols].to_string(index=False)}\n"
          f"  experiment dataframe: {run_dir.path('info', spec.name + '_experiment_df.csv')}\n"
          f"  graphs:  {run_dir.root / 'graph'}\n  run folder: {run_dir.root}")
    return df


def _check_mode(mode: str) -> None:
    if mode not in ("dev", "train", "search") and not mode.startswith(("train@", "enjoy@", "eval@")):
        raise LabError(f"unknown mode '{mode}'; expected one of {ALL_MODES}")


def _create_run_dir(spec_name: str) -> RunDir:
    try:
        return RunDir.create(spec_name, DATA_DIR)
    except OSError as err:
        raise LabError(f"cannot write the run folder under '{DATA_DIR.resolve()}': {err.strerror or err}") from err


def find_run_dir(spec_name: str, target: str) -> RunDir:
    """`train@latest`: the newest data/{spec_name}_* folder; else the folder given."""
    if target == "latest":
        runs = sorted(p for p in DATA_DIR.glob(f"{spec_name}_*")
                      if p.is_dir() and (RunDir.split_name(p.name) or ("",))[0] == spec_name)
        if not runs:
            raise LabError(f"train@latest: no run of '{spec_name}' under {DATA_DIR.resolve()}")
        return RunDir(runs[-1])
    path = Path(target)
    if not path.is_dir():
        raise LabError(f"train@{target}: no such run folder")
    return RunDir(path)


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
        state = env.reset(seed=0)
        while env.clock.frame < limit:
            action = agent.act(state)
            next_state, reward, terminated, truncated, info = env.step(action)
            agent.memory.update(state, action, reward, info["final_obs"], terminated, truncated)
            if agent.memory.ready:
                return env.clock.frame
            state = next_state
        return None
    finally:
        env.close()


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


def _report(spec: Spec, run_dir: RunDir, metrics: dict) -> None:
    headline, *details = format_summary(
        metrics, ("final_return", "total_reward_ma", "strength", "stability", "consistency"))
    print(f"\n{spec.name} done: {headline}\n" + "".join(f"  {line}\n" for line in details) +
          f"  metrics: {run_dir.root / RunDir.prename(spec.name, 0)}_trial_metrics_scalar.json\n"
          f"  graphs:  {run_dir.root / 'graph'}\n  run folder: {run_dir.root}")
