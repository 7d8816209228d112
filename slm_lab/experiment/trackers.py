"""Experiment trackers beside TensorBoard (docs/ARCHITECTURE.md §5): MLflow and Weights & Biases.

`meta.trackers` (or `slm-lab run ... --tracker NAME`) switches each on; each is an optional
extra (`pip install 'slm-lab[trackers]'`), imported only when asked for. Every session is one
tracker run, named by its prename (`ppo_cartpole_t1_s0`): its params are the trial's spec
flattened to dotted keys (so a search trial's searched values sit at their spec paths), and at
each log checkpoint it gets the scalars TensorBoard gets, with the frame as step; at the end
the session metrics, as `session/strength` and so on.

MLflow: experiment = spec name, in the store of `meta.mlflow_uri` (unset: MLFLOW_TRACKING_URI,
else MLflow's own default, `sqlite:///mlflow.db` in the working directory). W&B: project
`meta.wandb_project`, group = the run folder's name, files under the run folder's `wandb/`;
mode `meta.wandb_mode`, else WANDB_MODE, else offline, which needs no account and no network
(`wandb sync` uploads it later).
"""

from __future__ import annotations

import importlib.util
import json
import os
import time
from collections.abc import Mapping
from typing import Any, Protocol

from slm_lab.experiment.loop import Callback, Loop
from slm_lab.experiment.run_data import RunDir
from slm_lab.lib import logger, util
from slm_lab.lib.error import LabError, SpecError
from slm_lab.spec.validate import Spec, spec_to_dict

log = logger.get_logger(__name__)
# tracker → (module it imports, what to pip install for it)
PACKAGES = {"mlflow": ("mlflow", "mlflow-skinny"), "wandb": ("wandb", "wandb")}
WANDB_PROJECT = "slm-lab"
_MLFLOW_BATCH = 100  # params per log_batch call, MLflow's limit


def check_trackers(spec: Spec) -> None:
    """A SpecError line for a tracker whose package is not installed (before any run folder)."""
    for name in spec.meta.trackers:
        module, package = PACKAGES[name]
        if importlib.util.find_spec(module) is None:
            raise SpecError(f"the {name} tracker needs the {module} package, which is not installed: "
                            f"pip install 'slm-lab[trackers]' (or pip install {package})",
                            file=spec.spec_file, spec_name=spec.name, key_path="meta.trackers")


def prepare(spec: Spec) -> Spec:
    """The spec with its MLflow store resolved, and that store's experiment made, once, here:
    not by several session processes at once, each making the tables of a new store."""
    if "mlflow" not in spec.meta.trackers:
        return spec
    import mlflow

    spec = spec.model_copy(deep=True)
    spec.meta.mlflow_uri = spec.meta.mlflow_uri or mlflow.get_tracking_uri()
    try:
        _mlflow_experiment(mlflow.MlflowClient(spec.meta.mlflow_uri), spec.name)
    except mlflow.exceptions.MlflowException as err:
        raise LabError(f"MLflow store {spec.meta.mlflow_uri} (meta.mlflow_uri): {err.message}") from err
    log.info(f"MLflow: experiment '{spec.name}' in {spec.meta.mlflow_uri}")
    return spec


class Tracker(Protocol):
    """One run of one tracker: a row's scalars at a step (the frame), then the end of the run with
    the session metrics and a status: FINISHED, KILLED (a signal) or FAILED (a crash)."""

    def log(self, scalars: Mapping[str, float], step: int) -> None: ...

    def finish(self, summary: Mapping[str, float], step: int, status: str) -> None: ...


class Trackers(Callback):
    """The session's loggers, one callback of its loop: TensorBoard (always) and a run in each of
    `meta.trackers`, fed each train row at its frame. One that fails (a lost server) is dropped
    with a warning and the session goes on: its run folder keeps every number. The session
    closes them (`close`) with its metrics and how it ended."""

    def __init__(self, spec: Spec, run_dir: RunDir, trial: int, session: int, seed: int):
        self.prename = RunDir.prename(spec.name, trial, session)
        params = spec_params(spec)
        tags = {"run_dir": str(run_dir.root.resolve()), "trial": trial, "session": session, "seed": seed}
        makers = {"mlflow": MLflowTracker, "wandb": WandbTracker}
        self.trackers: dict[str, Tracker] = {"tensorboard": TensorBoardTracker(run_dir.tensorboard_dir(self.prename))}
        self.trackers.update({name: makers[name](spec, run_dir, self.prename, params, tags)
                              for name in spec.meta.trackers})

    def on_log(self, loop: Loop, row: dict) -> None:
        self.log(row, row["frame"])

    def log(self, row: Mapping[str, Any], step: int) -> None:
        scalars = util.finite_scalars(row)
        for name, tracker in list(self.trackers.items()):
            self._call(name, tracker.log, scalars, step)

    def close(self, summary: Mapping[str, Any] | None = None, step: int = 0, status: str = "FINISHED") -> None:
        """End every run (a second call does nothing); `summary`: the session metrics."""
        scalars = {f"session/{k}": v for k, v in util.finite_scalars(summary or {}).items()}
        for name, tracker in list(self.trackers.items()):
            self._call(name, tracker.finish, scalars, step, status)
        self.trackers.clear()

    def _call(self, name: str, method, *args) -> None:
        try:
            method(*args)
        except Exception as err:  # noqa: BLE001 - a tracker is a copy of the run's data, not the run
            log.warning(f"{self.prename}: the {name} tracker failed ({type(err).__name__}: {err}); "
                        f"it is off for the rest of this session")
            self.trackers.pop(name, None)


def spec_params(spec: Spec) -> dict[str, Any]:
    """The spec as dotted keys → values (the search section and the file path left out)."""
    spec_dict = spec_to_dict(spec)
    return _flatten({k: v for k, v in spec_dict.items() if k not in ("search", "spec_file")})


def _flatten(tree: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    flat = {}
    for key, value in tree.items():
        if isinstance(value, Mapping) and value:
            flat.update(_flatten(value, f"{prefix}{key}."))
        else:
            flat[f"{prefix}{key}"] = value
    return flat


def _mlflow_experiment(client, name: str) -> str:
    """The id of experiment `name`, made if new (another process may make it first)."""
    import mlflow

    experiment = client.get_experiment_by_name(name)
    if experiment is None:
        try:
            return client.create_experiment(name)
        except mlflow.exceptions.MlflowException:
            experiment = client.get_experiment_by_name(name)
            if experiment is None:
                raise
    return experiment.experiment_id


class TensorBoardTracker:
    """Event files under log/{prename}/ (`tensorboard --logdir data/RUN/log`)."""

    def __init__(self, log_dir: os.PathLike):
        # imported here: tensorboard takes seconds to import and most callers never need it
        from torch.utils.tensorboard import SummaryWriter
        self.writer = SummaryWriter(log_dir=str(log_dir))

    def log(self, scalars: Mapping[str, float], step: int) -> None:
        for key, val in scalars.items():
            self.writer.add_scalar(key, val, global_step=step)

    def finish(self, summary: Mapping[str, float], step: int, status: str) -> None:
        self.writer.flush()  # the session metrics are not curves: they stay in the run folder's files
        self.writer.close()


class MLflowTracker:
    """One MLflow run through `MlflowClient`, so that no process-wide active run is set."""

    def __init__(self, spec: Spec, run_dir: RunDir, prename: str, params: dict, tags: dict):
        from mlflow import MlflowClient
        from mlflow.entities import Param

        self.client = MlflowClient(spec.meta.mlflow_uri)
        experiment_id = _mlflow_experiment(self.client, spec.name)
        tags = {f"slm_lab.{k}": str(v) for k, v in tags.items()}
        self.run_id = self.client.create_run(experiment_id, run_name=prename, tags=tags).info.run_id
        items = [Param(k, v if isinstance(v, str) else json.dumps(v)) for k, v in params.items()]
        for i in range(0, len(items), _MLFLOW_BATCH):
            self.client.log_batch(self.run_id, params=items[i:i + _MLFLOW_BATCH])

    def log(self, scalars: Mapping[str, float], step: int) -> None:
        from mlflow.entities import Metric

        now = int(time.time() * 1000)
        self.client.log_batch(self.run_id, metrics=[Metric(k, float(v), now, step) for k, v in scalars.items()])

    def finish(self, summary: Mapping[str, float], step: int, status: str) -> None:
        if summary:
            self.log(summary, step)
        self.client.set_terminated(self.run_id, status)


class WandbTracker:
    """One W&B run, its files in the run folder; offline unless told otherwise."""

    def __init__(self, spec: Spec, run_dir: RunDir, prename: str, params: dict, tags: dict):
        import wandb

        meta = spec.meta
        mode = meta.wandb_mode or os.environ.get("WANDB_MODE") or "offline"
        project = meta.wandb_project or os.environ.get("WANDB_PROJECT") or WANDB_PROJECT
        # console off: the lab logs its own lines; silent: no banner per session process
        settings = wandb.Settings(console="off", silent=True, save_code=False)
        self.run = wandb.init(project=project, group=run_dir.root.name, name=prename, dir=str(run_dir.root),
                              config={**params, **tags}, mode=mode, reinit="create_new", settings=settings)
        log.info(f"{prename}: W&B {mode} run in {os.path.dirname(self.run.dir)}")

    def log(self, scalars: Mapping[str, float], step: int) -> None:
        self.run.log(dict(scalars), step=step)

    def finish(self, summary: Mapping[str, float], step: int, status: str) -> None:
        self.run.summary.update(dict(summary))
        self.run.finish(exit_code=0 if status == "FINISHED" else 1)
