"""Lab modes (DESIGN.md §3): what `slm-lab run SPEC_FILE SPEC_NAME MODE` does."""

from __future__ import annotations

from slm_lab.experiment.control import Trial
from slm_lab.experiment.run_data import RunDir
from slm_lab.lib import logger
from slm_lab.lib.error import LabError
from slm_lab.spec import Spec, load_spec, spec_to_dict

log = logger.get_logger(__name__)
DEV_MAX_FRAME = 10_000
LATER_MODES = {"search": "search (Ray Tune experiments)", "eval": "eval", "train@": "resume (train@)",
               "enjoy@": "enjoy@"}


def run_lab(spec_file: str, spec_name: str, mode: str, sets: dict[str, str] | None = None) -> dict:
    """Run one spec in `mode` and return the trial's metrics."""
    _check_mode(mode)
    spec = load_spec(spec_file, spec_name, sets)
    if mode == "dev":
        spec = dev_spec(spec)
    run_dir = RunDir.create(spec.name)
    run_dir.write_spec(spec.name, spec_to_dict(spec), spec.name, mode=mode, sets=sets or {})
    logger.add_file_handler(str(run_dir.path("log", f"{spec.name}.log")))
    log.info(f"{mode} {spec.name} ({spec.agent.algorithm.name} on {spec.env.name}, "
             f"{spec.meta.max_session} session(s), {spec.env.max_frame} frames) → {run_dir.root}")
    metrics = Trial(spec, run_dir).run()
    _report(spec, run_dir, metrics)
    return metrics


def _check_mode(mode: str) -> None:
    for prefix, name in LATER_MODES.items():
        if mode == prefix or (prefix.endswith("@") and mode.startswith(prefix)):
            raise LabError(f"mode '{mode}': {name} is not available yet; available modes: dev, train")
    if mode not in ("dev", "train"):
        raise LabError(f"unknown mode '{mode}'; expected one of dev, train, search, eval, "
                       f"train@{{run_dir|latest}}, enjoy@{{session_spec_file}}")


def dev_spec(spec: Spec) -> Spec:
    """Dev mode: one session, a few thousand frames, checkpoints often, debug logging."""
    logger.set_level("DEBUG")
    spec = spec.model_copy(deep=True)
    spec.meta.max_session = 1
    spec.env.max_frame = min(spec.env.max_frame, DEV_MAX_FRAME)
    spec.meta.eval_frequency = min(spec.meta.eval_frequency, spec.env.max_frame // 10 or 1)
    spec.meta.log_frequency = spec.meta.eval_frequency
    return spec


def _report(spec: Spec, run_dir: RunDir, metrics: dict) -> None:
    keys = ("final_return", "total_reward_ma", "strength", "stability", "consistency")
    summary = ", ".join(f"{k} {metrics[k]:.3f}" for k in keys if k in metrics)
    print(f"\n{spec.name} done: {summary}\n"
          f"  metrics: {run_dir.root / RunDir.prename(spec.name, 0)}_trial_metrics_scalar.json\n"
          f"  graphs:  {run_dir.root / 'graph'}\n  run folder: {run_dir.root}")
