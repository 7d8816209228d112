"""Search mode (book ch. 11; docs/ARCHITECTURE.md §1): an Experiment of Trials sampled by Ray Tune.

Each Ray Tune trial runs one full lab `Trial` (its sessions in parallel processes) with the
searched values set along their dotted spec paths; all trials write into one run folder, trial
T's files named `{spec_name}_t{T}_...`. `total_reward_ma` goes to Tune at every eval checkpoint.
With `meta.search_scheduler`, Optuna samples and ASHA stops weak trials early (as in SLM Lab v5).
"""

from __future__ import annotations

import copy
import os
import sys
import traceback
from pathlib import Path
from typing import Any

import pandas as pd

from slm_lab.experiment.control import Trial
from slm_lab.experiment.run_data import RunDir
from slm_lab.lib import logger, util
from slm_lab.lib.error import LabError, SpecError
from slm_lab.spec.validate import Spec, load_spec_dict, spec_to_dict

log = logger.get_logger(__name__)
METRIC, MODE = "total_reward_ma", "max"
RAY_ADDRESS_ENV = "RAY_ADDRESS"
_SCALAR = (bool, int, float, str, type(None))


def search_var(key: str) -> str:
    """The spec path of a search key: `agent.algorithm.gamma__grid_search` → `agent.algorithm.gamma`."""
    return key.rpartition("__")[0]


def _is_scalar_list(values: list) -> bool:
    return all(isinstance(v, _SCALAR) for v in values)


def build_param_space(search: dict[str, Any], optuna: bool = False) -> dict[str, Any]:
    """Ray Tune's param space of a canonical (dotted) search section.

    A choice among non-scalars (e.g. hid_layers lists) samples an index, which `decode_config`
    maps back, since Optuna only samples scalar categories.
    """
    from ray import tune

    space = {}
    for key, v in search.items():
        kind, var = key.rpartition("__")[2], search_var(key)
        if kind == "grid_search":
            if optuna:
                raise SpecError("grid_search is not supported with Optuna (meta.search_scheduler); "
                                "use choice", key_path=f"search.{key}")
            space[var] = tune.grid_search(v)
        elif kind == "choice":
            space[var] = tune.choice(v if _is_scalar_list(v) else list(range(len(v))))
        elif kind in ("normal", "randn"):
            space[var] = tune.randn(*v)
        else:  # uniform, loguniform, quniform, randint, qrandint: same names and args in Tune
            space[var] = getattr(tune, kind)(*v)
    return space


def decode_config(search: dict[str, Any], config: dict[str, Any]) -> dict[str, Any]:
    """A Tune config → {spec path: plain value}, choice indices mapped back to their values."""
    values = {}
    for key, v in search.items():
        var = search_var(key)
        value = util.to_jsonable(config[var])
        if key.endswith("__choice") and not _is_scalar_list(v):
            value = copy.deepcopy(v[value])
        values[var] = value
    return values


def apply_values(spec_dict: dict, values: dict[str, Any]) -> dict:
    """A copy of a canonical spec dict with each value set at its dotted path, and no search."""
    spec_dict = copy.deepcopy(spec_dict)
    spec_dict["search"] = {}
    for path, value in values.items():
        *parents, leaf = path.split(".")
        node = spec_dict
        for part in parents:
            node = node.setdefault(part, {}) if node.get(part) is None else node[part]
        node[leaf] = value
    return spec_dict


def trial_record_path(run_dir: RunDir, spec_name: str, trial: int) -> Path:
    """info/{spec_name}_t{T}_search_trial.json: the trial's searched values, status and error."""
    return run_dir.search_trial(RunDir.prename(spec_name, trial))


def _init_ray(address: str | None) -> bool:
    """Connect to the cluster at `address`, else start Ray in-process; True if started here."""
    import ray

    if ray.is_initialized():
        return False
    if address:
        log.info(f"search on the Ray cluster at {address}")
        ray.init(address=address, include_dashboard=False, log_to_driver=False)
    else:  # embedded: this machine's CPUs, loopback only, nothing to start by hand
        # "local": a new instance even where another Ray already runs on this machine
        ray.init(address="local", num_cpus=os.cpu_count(), include_dashboard=False,
                 _node_ip_address="127.0.0.1", log_to_driver=False)
    return True


def trial_resources(spec: Spec) -> dict[str, float]:
    """Per-trial resources: meta.search_resources, else one CPU per session; capped to the cluster
    so that a trial always fits (e.g. a GPU share asked for on a CPU-only machine)."""
    import ray

    wanted = dict(spec.meta.search_resources) or {"cpu": spec.meta.max_session}
    total = {k.lower(): v for k, v in ray.cluster_resources().items()}
    resources = {k: min(float(v), total.get(k, 0.0)) for k, v in wanted.items()}
    resources["cpu"] = max(resources.get("cpu", 0.0), min(1.0, total.get("cpu", 1.0)))
    if resources != {k: float(v) for k, v in wanted.items()}:
        log.warning(f"trial resources {wanted} capped to the cluster's: {resources}")
    return resources


def _scheduler_and_searcher(spec: Spec) -> tuple[Any, Any]:
    """ASHA + Optuna when meta.search_scheduler is set; else Tune's grid/random variants."""
    sched = spec.meta.search_scheduler
    if not sched:
        return None, None
    from ray.tune.schedulers import ASHAScheduler
    from ray.tune.search.optuna import OptunaSearch

    # ASHA's clock is frames, so grace_period reads as in the spec; max_t past the last frame lets
    # a trial that reaches max_frame finish its own analysis instead of being stopped there
    try:
        scheduler = ASHAScheduler(time_attr="frame", max_t=spec.env.max_frame + 1, **sched)
    except TypeError as err:
        raise SpecError(f"not an ASHA setting: {err}", key_path="meta.search_scheduler") from None
    return scheduler, OptunaSearch(seed=spec.meta.random_seed)


def check_search(spec: Spec) -> None:
    """Raise the SpecError a search of `spec` would meet, before anything is written."""
    _, searcher = _scheduler_and_searcher(spec)
    build_param_space(spec.search, optuna=searcher is not None)


class _Counter:
    """Hands out trial indices T in the order trials start (a Ray actor)."""

    def __init__(self):
        self.next_index = 0

    def next(self) -> int:
        index, self.next_index = self.next_index, self.next_index + 1
        return index


def _report(frame: int, total_reward_ma: float, **metrics) -> None:
    import math

    from ray import tune

    if math.isfinite(total_reward_ma):  # no episode finished yet: nothing to compare
        tune.report({"frame": frame, METRIC: total_reward_ma, **metrics})


def run_tune_trial(config: dict, spec_dict: dict, root: str, cwd: str, counter) -> None:
    """The Ray Tune trainable: one lab Trial; a crash is recorded in its trial record, then raised."""
    import ray

    if os.path.isdir(cwd):  # Tune runs trainables in their own folder; spec paths are the driver's
        os.chdir(cwd)
        if cwd not in sys.path:  # class-path env names import from the driver's folder
            sys.path.insert(0, cwd)
    run_dir, search = RunDir(root), spec_dict["search"]
    t = ray.get(counter.next.remote())
    values = decode_config(search, config)
    record_path = trial_record_path(run_dir, spec_dict["name"], t)
    record = {"trial": t, "values": values, "status": "running", "error": None}
    util.atomic_write_json(record_path, record)
    try:
        spec = load_spec_dict(apply_values(spec_dict, values))
        metrics = Trial(spec, run_dir, trial=t, on_eval=lambda f, ma: _report(f, ma, trial=t)).run()
    except Exception as err:
        record.update(status="failed", error=f"{err.__class__.__name__}: {err}")
        util.atomic_write_json(record_path, record)
        log.error(f"trial {t} failed:\n{traceback.format_exc()}")
        raise
    util.atomic_write_json(record_path, {**record, "status": "done"})
    final = {k: v for k, v in metrics.items() if isinstance(v, (int, float)) and k not in ("frame", METRIC)}
    _report(int(metrics["frame"]), metrics[METRIC], trial=t, **final)


class Experiment:
    """`max_trial` samples of the spec's search space (times its grid), each a lab Trial on Ray Tune."""

    def __init__(self, spec: Spec, run_dir: RunDir, ray_address: str | None = None):
        if not spec.search:
            raise LabError(f"search mode: spec '{spec.name}' has no search section")
        self.spec, self.run_dir = spec, run_dir
        self.ray_address = ray_address or os.environ.get(RAY_ADDRESS_ENV) or None

    def run(self) -> pd.DataFrame:
        """Run every trial, then the experiment analysis; returns the experiment dataframe."""
        import ray
        from ray import tune

        from slm_lab.experiment import retro

        scheduler, searcher = _scheduler_and_searcher(self.spec)
        space = build_param_space(self.spec.search, optuna=searcher is not None)
        started = _init_ray(self.ray_address)
        try:
            counter = ray.remote(num_cpus=0)(_Counter).remote()
            trainable = tune.with_parameters(
                run_tune_trial, spec_dict=spec_to_dict(self.spec), root=str(self.run_dir.root.resolve()),
                cwd=os.getcwd(), counter=counter)
            tuner = tune.Tuner(
                tune.with_resources(trainable, trial_resources(self.spec)), param_space=space,
                # a trial after the first (of the same resources) runs in a finished trial's Ray
                # worker, which has the lab imported and its session forkserver running
                tune_config=tune.TuneConfig(metric=METRIC, mode=MODE, num_samples=self.spec.meta.max_trial,
                                            scheduler=scheduler, search_alg=searcher, reuse_actors=True),
                run_config=tune.RunConfig(name=self.spec.name, verbose=0,
                                          storage_path=str(self.run_dir.tune_dir().resolve())))
            tuner.fit()  # a trial's error is kept in its result; the others go on
        finally:
            if started:
                ray.shutdown()
        return retro.analyse_experiment(self.run_dir, self.spec.name)
