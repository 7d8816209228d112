"""The lab from Python: `train` a spec (a file or a dict built in code), `load` a trained session
as a `Policy` that predicts and exports. See README, "From Python".

Both go through what `slm-lab run` does: a spec dict is read and validated exactly like a file,
every check runs before the run folder is made, and bad input raises `LabError` (its subclass
`SpecError` for spec mistakes) with the one-line message the command line prints.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from slm_lab.experiment import lab
from slm_lab.experiment.run_data import SPEC_SUFFIX, RunDir
from slm_lab.lib.error import LabError
from slm_lab.policy import Policy
from slm_lab.spec.validate import spec_to_dict
from slm_lab.spec.loader import read_spec_file, resolve_spec_path

TRAIN_MODES = ("dev", "train", "search")  # and train@{run_dir|latest}
_DICT_NAME = "spec"  # the name of a single spec dict given without one


@dataclass
class Result:
    """One run: its spec name, run folder, metrics and canonical spec (defaults included).

    `metrics`: the trial's (final_return, total_reward_ma, strength, ... as in
    `{name}_t0_trial_metrics_scalar.json`); a search gives the experiment dataframe as
    `experiment` and its strongest trial's metrics row as `metrics`.
    """

    name: str
    run_dir: Path
    metrics: dict
    spec: dict
    experiment: Any = None

    def load(self, session: int = 0, checkpoint: str = "best", trial: int = 0) -> Policy:
        """The policy of one of this run's sessions (see `load`)."""
        return load(self.run_dir / RunDir.prename(self.name, trial, session), checkpoint)


def _sets(sets: dict[str, Any]) -> dict[str, Any]:
    """Python keywords cannot hold dots: `env__max_frame=500` means `env.max_frame`."""
    return {k.replace("__", "."): v for k, v in sets.items()}


def _source(spec_or_path: str | Path | dict, name: str | None) -> tuple[str | Path | dict, str]:
    """(what load_spec reads, the spec name): a single spec dict becomes a mapping of one name."""
    if isinstance(spec_or_path, dict):
        if "agent" in spec_or_path or "env" in spec_or_path:  # sections: one spec, not a mapping of specs
            name = name or _DICT_NAME
            return {name: spec_or_path}, name
        names = [n for n in spec_or_path if not str(n).startswith("_")]
    else:
        names = list(read_spec_file(resolve_spec_path(spec_or_path)))
    if name is None:
        if len(names) != 1:
            raise LabError(f"give the spec name: the spec file has {len(names)} specs ({', '.join(names)})")
        name = names[0]
    return spec_or_path, name


def train(spec_or_path: str | Path | dict, name: str | None = None, mode: str = "train",
          data_dir: str | Path | None = None, **sets) -> Result | list[Result]:
    """Run a spec as `slm-lab run` does and return its `Result`.

    spec_or_path: a spec file (as `slm-lab run` takes it: a path, or relative to slm_lab/spec/),
        a dict of one spec's sections ({"agent": ..., "env": ..., "meta": ...}) or a dict of
        spec name → spec, as a file holds them.
    name: the spec's name in the file or dict; needed only where it holds several. A dict of
        sections runs under this name, by default "spec".
    mode: "dev", "train", "search", or "train@latest" / "train@RUN_DIR" to resume.
    data_dir: where run folders go (default data/ in the working directory).
    sets: what `--set` gives: `max_frame=...` fills a `${max_frame}`; a dotted key sets that spec
        key, written `env__max_frame=5000` or `**{"env.max_frame": 5000}`.

    A book spec with `spec_params` lists runs once per combination; then a list of Results.
    """
    if mode not in TRAIN_MODES and not mode.startswith("train@"):
        raise LabError(f"mode '{mode}': expected one of {', '.join(TRAIN_MODES)}, train@latest or train@RUN_DIR "
                       f"(to play a trained agent, use slm_lab.load)")
    source, name = _source(spec_or_path, name)
    runs = lab.run_specs(source, name, mode, _sets(sets), data_dir=Path(data_dir) if data_dir else None)
    results = [_result(run) for run in runs]
    return results if len(results) > 1 else results[0]


def _result(run: lab.Run) -> Result:
    if isinstance(run.result, dict):
        return Result(run.spec.name, run.run_dir.root, run.result, spec_to_dict(run.spec))
    df = run.result  # a search's experiment dataframe, strongest trial first
    best = df.iloc[0].to_dict() if len(df) else {}
    return Result(run.spec.name, run.run_dir.root, best, spec_to_dict(run.spec), experiment=df)


def load(run_or_session: str | Path | Result, checkpoint: str = "best") -> Policy:
    """The policy of a trained session, from its checkpoint ("best", or "last": the latest eval).

    run_or_session: a run folder (its trial 0, session 0), a session spec file
        (`data/RUN/NAME_t0_s1_spec.json`), the session's path without the suffix
        (`data/RUN/NAME_t0_s1`), or a `Result`.
    """
    if isinstance(run_or_session, Result):
        return run_or_session.load(checkpoint=checkpoint)
    spec_path = _session_spec(Path(run_or_session))
    from slm_lab.experiment.enjoy import trained_agent
    from slm_lab.spec.validate import load_spec

    (spec_name,) = read_spec_file(spec_path)
    prename = spec_path.name.removesuffix(SPEC_SUFFIX)
    agent, env = trained_agent(load_spec(spec_path, spec_name), RunDir(spec_path.parent), prename,
                               num_envs=1, checkpoint_name=checkpoint)
    env.close()
    return Policy(agent, env, prename)


def _session_spec(path: Path) -> Path:
    """The session spec file that a run folder, a session spec file or a session path names."""
    if path.is_dir():
        split = RunDir.split_name(path.resolve().name)
        candidates = [RunDir(path).spec_file(RunDir.prename(split[0], 0, 0))] if split else []
    else:
        candidates = [path, RunDir(path.parent).spec_file(path.name)]
    for candidate in candidates:
        if candidate.is_file() and candidate.name.endswith(SPEC_SUFFIX):
            return candidate
    raise LabError(f"load: {path} is neither a run folder nor a session of one (a session spec file "
                   f"like data/RUN/NAME_t0_s0_spec.json)")
