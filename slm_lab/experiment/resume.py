"""`train@{run_dir|latest}`: resume a run from the spec it recorded, and record each resume there.

The run's `{spec_name}_spec.json` holds the spec it was started with, `--set` values applied;
a resume takes it (with the command's dotted `--set` keys on top, e.g. a larger
`env.max_frame`), or with `use_spec_file` the spec file as it is now plus the recorded `--set`
values. Each resume appends {time, frame, session_frames, max_frame, sets} to `_run.resumes`
and writes the resumed spec into that file, so the next `train@` continues from it.
"""

from __future__ import annotations

from datetime import datetime
from pathlib import Path
from typing import Any

from slm_lab.experiment import checkpoint
from slm_lab.experiment.control import recorded_seeds
from slm_lab.experiment.run_data import RunDir
from slm_lab.lib import util
from slm_lab.lib.error import LabError, SpecError
from slm_lab.spec.validate import Spec, load_spec, load_spec_dict, spec_to_dict
from slm_lab.spec.env_ids import map_spec_env_ids
from slm_lab.spec.template import apply_overrides, split_sets


def find_run_dir(spec_name: str, target: str, data_dir: Path, mode: str = "train") -> RunDir:
    """`latest`: the newest {data_dir}/{spec_name}_* run folder; else the folder `target` names,
    which must hold the `{spec_name}_spec.json` a run writes first."""
    if target == "latest":
        runs = sorted(p for p in data_dir.glob(f"{spec_name}_*")
                      if p.is_dir() and (RunDir.split_name(p.name) or ("",))[0] == spec_name)
        if not runs:
            raise LabError(f"{mode}@latest: no run of '{spec_name}' under {data_dir.resolve()}")
        return RunDir(runs[-1])
    path = Path(target)
    if not path.is_dir():
        raise LabError(f"{mode}@{target}: no such run folder")
    run_dir = RunDir(path)
    if not run_dir.spec_file(spec_name).is_file():
        split = RunDir.split_name(path.resolve().name)
        owner = split[0] if split and run_dir.spec_file(split[0]).is_file() else None
        what = f"a run folder of '{owner}'" if owner else "not a run folder"
        raise LabError(f"{mode}@{target}: {path} is {what}: it has no {spec_name}_spec.json, the file a run "
                       f"of '{spec_name}' writes first")
    return run_dir


def recorded(run_dir: RunDir, spec_name: str) -> tuple[Path, dict]:
    """(path, contents) of the run's `{spec_name}_spec.json`."""
    path = run_dir.spec_file(spec_name)
    return path, util.read_json(path)


def resumed_spec(run_dir: RunDir, spec_name: str, sets: dict[str, Any] | None,
                 spec_file: str | Path | dict | None = None) -> Spec:
    """The spec a resume runs: the recorded one with `sets` on top, or `spec_file` re-read with the
    recorded `--set` values, then `sets`."""
    path, data = recorded(run_dir, spec_name)
    run = data.get("_run", {})
    if run.get("mode") == "search":
        raise LabError(f"train@{run_dir.root}: a search run cannot be resumed (train@ resumes dev and train runs)")
    if spec_file is not None:
        return load_spec(spec_file, spec_name, {**run.get("sets", {}), **(sets or {})})
    variables, overrides = split_sets(sets)
    filled = run.get("sets", {})
    changed = [k for k, v in variables.items() if str(filled.get(k)) != str(v)]
    if changed:
        raise SpecError(f"--set {changed[0]}: the recorded spec has its ${{...}} filled already "
                        f"({filled or 'none'}); set spec keys by their dotted path, or re-read the spec "
                        f"file with --use-spec-file", file=str(path), spec_name=spec_name)
    try:
        return load_spec_dict(map_spec_env_ids(apply_overrides(data[spec_name], overrides)))
    except SpecError as err:
        raise SpecError(err.detail, file=str(path), spec_name=spec_name, key_path=err.key_path) from None


def session_frames(run_dir: RunDir, spec: Spec) -> list[int]:
    """The frame each session's resume checkpoint reached; the run must have as many sessions as
    the spec asks for, each with a readable checkpoint."""
    prename = RunDir.prename(spec.name, 0)
    seeds = recorded_seeds(run_dir, prename, spec.meta.max_session)
    paths = [run_dir.resume_file(f"{prename}_s{s}") for s in range(len(seeds))]
    return [int(checkpoint.load(p, mmap=True)["session"]["frame"]) for p in paths]


def session_max_frame(spec: Spec) -> int:
    """Frames each session trains: Hogwild workers share the budget (see control.Trial)."""
    return spec.env.max_frame // spec.meta.max_session if spec.meta.distributed else spec.env.max_frame


def record_resume(run_dir: RunDir, spec: Spec, frames: list[int], sets: dict[str, Any] | None) -> None:
    """Write the resumed spec and this resume's record into the run's `{spec_name}_spec.json`."""
    path, data = recorded(run_dir, spec.name)
    run = data.setdefault("_run", {})
    run.setdefault("resumes", []).append({
        "time": datetime.now().isoformat(timespec="seconds"), "frame": min(frames),
        "session_frames": frames, "max_frame": spec.env.max_frame, "sets": sets or {}})
    data[spec.name] = spec_to_dict(spec)
    util.atomic_write_json(path, data)
