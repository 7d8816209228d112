"""The run folder layout (docs/ARCHITECTURE.md §5): data/{spec_name}_{ts}/ with info/, graph/, log/, model/."""

from __future__ import annotations

import functools
import itertools
import os
import platform
import re
from pathlib import Path

from slm_lab.lib import util

SUBDIRS = ("info", "graph", "log", "model")
BEST_SUFFIX = "_ckpt-best"  # model files of the best eval checkpoint: {prename}_ckpt-best_{net}_model.pt
SPEC_SUFFIX = "_spec.json"


# what RunDir.create appends to the spec name: _YYYY_MM_DD_HHMMSS, then _N for a same-second run
_RUN_SUFFIX = re.compile(r"_(\d{4}_\d\d_\d\d_\d{6}(?:_\d+)?)$")


class RunDir:
    """Paths of one run folder; every file name starts with a `prename` like `a_t0_s1`."""

    def __init__(self, root: str | Path):
        self.root = Path(root)

    @classmethod
    def create(cls, spec_name: str, data_dir: str | Path = "data") -> RunDir:
        root = Path(data_dir) / f"{spec_name}_{util.get_ts()}"
        for i in itertools.count(1):  # two runs started in the same second get their own folders
            try:
                root.mkdir(parents=True)
                break
            except FileExistsError:
                root = root.with_name(f"{spec_name}_{util.get_ts()}_{i}")
        run = cls(root)
        for sub in SUBDIRS:
            (run.root / sub).mkdir(parents=True, exist_ok=True)
        return run

    @staticmethod
    def split_name(folder_name: str) -> tuple[str, str] | None:
        """(spec_name, timestamp[_N]) of a folder name `create` makes, else None."""
        match = _RUN_SUFFIX.search(folder_name)
        return (folder_name[:match.start()], match.group(1)) if match else None

    @staticmethod
    def prename(spec_name: str, trial: int | None = None, session: int | None = None) -> str:
        parts = [spec_name] + ([f"t{trial}"] if trial is not None else []) \
            + ([f"s{session}"] if session is not None else [])
        return "_".join(parts)

    def path(self, sub: str, name: str) -> Path:
        """A file under a subfolder ('' for the top level)."""
        return self.root / sub / name if sub else self.root / name

    # The files of a run, by what they hold: the one place their names are spelt.
    # `top`: the copy at the folder's top level, beside the one in its subfolder.

    def spec_file(self, prename: str) -> Path:
        return self.path("", f"{prename}_spec.json")

    def log_file(self, prename: str) -> Path:
        return self.path("log", f"{prename}.log")

    def tensorboard_dir(self, prename: str) -> Path:
        return self.path("log", prename)

    def tune_dir(self) -> Path:
        """Ray Tune's own files of a search."""
        return self.path("log", "tune")

    def session_df(self, prename: str, kind: str) -> Path:
        """A session's checkpoint rows, `kind` train or eval."""
        return self.path("info", f"{prename}_session_df_{kind}.csv")

    def session_metrics(self, prename: str) -> Path:
        return self.path("info", f"{prename}_session_metrics_scalar.json")

    def session_graph(self, prename: str, kind: str) -> Path:
        return self.path("graph", f"{prename}_session_graph_{kind}.png")

    def session_dfs(self, prename: str, kind: str = "eval") -> dict[int, Path]:
        """Session index → the `kind` dataframe file of each session of trial `prename` on disk."""
        pattern = re.compile(rf"{re.escape(prename)}_s(\d+)_session_df_{kind}\.csv")
        return {int(m.group(1)): p for p in sorted(self.root.joinpath("info").glob(f"{prename}_s*"))
                if (m := pattern.fullmatch(p.name))}

    def session_metrics_files(self, prename: str) -> list[Path]:
        """The session metrics files of trial `prename`, by name."""
        return sorted(self.root.joinpath("info").glob(f"{prename}_s*_session_metrics_scalar.json"))

    def trial_metrics(self, prename: str, top: bool = False) -> Path:
        return self.path("" if top else "info", f"{prename}_trial_metrics_scalar.json")

    def trial_graph(self, prename: str, top: bool = False) -> Path:
        return self.path("" if top else "graph", f"{prename}_trial_graph_mean_returns.png")

    def global_df(self, prename: str) -> Path:
        """A Hogwild trial's global-agent eval rows."""
        return self.path("info", f"{prename}_global_df_eval.csv")

    def trial_indices(self, spec_name: str) -> list[int]:
        """The trials that wrote a `{spec_name}_t{T}_spec.json`, in order."""
        pattern = re.compile(rf"{re.escape(spec_name)}_t(\d+)_spec\.json")
        return sorted(int(m.group(1)) for p in self.root.iterdir() if (m := pattern.fullmatch(p.name)))

    def model_prepath(self, prename: str, best: bool = False) -> Path:
        """What the model files' names start with (`{prepath}_{net}_model.pt`); `best`: the
        best eval checkpoint's copies."""
        return self.path("model", f"{prename}{BEST_SUFFIX if best else ''}")

    def model_files(self, prename: str) -> list[Path]:
        """Every model-folder file of `prename` (its sessions' too)."""
        return sorted(self.root.joinpath("model").glob(f"{prename}_*"))

    def resume_file(self, prename: str) -> Path:
        return self.path("model", f"{prename}_resume.pt")

    def resume_files(self, prename: str) -> list[Path]:
        """The resume checkpoints of the sessions of trial `prename`."""
        return sorted(self.root.joinpath("model").glob(f"{prename}_s*_resume.pt"))

    def search_trial(self, prename: str) -> Path:
        """A search trial's record: its searched values, status and error."""
        return self.path("info", f"{prename}_search_trial.json")

    def search_trials(self, spec_name: str) -> list[Path]:
        return sorted(self.root.joinpath("info").glob(f"{spec_name}_t*_search_trial.json"))

    def experiment_df(self, spec_name: str) -> Path:
        return self.path("info", f"{spec_name}_experiment_df.csv")

    def experiment_graph(self, spec_name: str, top: bool = False) -> Path:
        return self.path("" if top else "graph", f"{spec_name}_experiment_graph.png")

    def multi_trial_graph(self, spec_name: str) -> Path:
        return self.path("graph", f"{spec_name}_multi_trial_graph_mean_returns_ma.png")

    def eval_metrics(self, prename: str) -> Path:
        """What `eval@` measured of a session's best checkpoint."""
        return self.path("info", f"{prename}_eval_metrics.json")

    def enjoy_video(self, prename: str) -> Path:
        return self.path("", f"{prename}_enjoy.mp4")

    def write_spec(self, spec_name: str, spec_dict: dict, prename: str, **record) -> Path:
        """`{prename}_spec.json`: a spec file that runs as it is (`slm-lab run FILE NAME`).

        The `_run` entry records the git SHA, package versions, the machine (`machine_info`) and
        what `record` adds (the lab mode, `--set` pairs, seeds); spec files skip top-level names
        that start with '_'.
        """
        run = {"git_sha": util.get_git_sha(), "versions": util.package_versions(),
               "machine": machine_info(), "pid": os.getpid(), **record}
        path = self.spec_file(prename)
        util.atomic_write_json(path, {"_run": run, spec_name: spec_dict})
        return path


@functools.cache
def machine_info() -> dict:
    """The machine a run ran on, for the benchmark almanac: CPU model, logical cores, OS, GPUs.

    GPUs are read from the NVIDIA driver's /proc files, not through torch.cuda, so that recording
    them creates no CUDA context in the lab's main process.
    """
    info = {"cpu": _cpu_model(), "cores": os.cpu_count(), "os": f"{platform.system()} {platform.release()}",
            "arch": platform.machine()}
    gpus = _nvidia_gpus()
    if gpus:
        info["gpus"] = gpus
    return info


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.partition(":")[2].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"


def _nvidia_gpus() -> list[str]:
    models = []
    for info in sorted(Path("/proc/driver/nvidia/gpus").glob("*/information")):
        try:
            for line in info.read_text(encoding="utf-8").splitlines():
                if line.startswith("Model:"):
                    models.append(line.partition(":")[2].strip())
        except OSError:
            continue
    return models
