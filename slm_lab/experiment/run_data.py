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

    def write_spec(self, spec_name: str, spec_dict: dict, prename: str, **record) -> Path:
        """`{prename}_spec.json`: a spec file that runs as it is (`slm-lab run FILE NAME`).

        The `_run` entry records the git SHA, package versions, the machine (`machine_info`) and
        what `record` adds (the lab mode, `--set` pairs, seeds); spec files skip top-level names
        that start with '_'.
        """
        run = {"git_sha": util.get_git_sha(), "versions": util.package_versions(),
               "machine": machine_info(), "pid": os.getpid(), **record}
        path = self.path("", f"{prename}_spec.json")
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
