"""The run folder layout (DESIGN.md §4): data/{spec_name}_{ts}/ with info/, graph/, log/, model/."""

from __future__ import annotations

import itertools
import os
from pathlib import Path

from slm_lab.lib import util

SUBDIRS = ("info", "graph", "log", "model")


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
    def prename(spec_name: str, trial: int | None = None, session: int | None = None) -> str:
        parts = [spec_name] + ([f"t{trial}"] if trial is not None else []) \
            + ([f"s{session}"] if session is not None else [])
        return "_".join(parts)

    def path(self, sub: str, name: str) -> Path:
        """A file under a subfolder ('' for the top level)."""
        return self.root / sub / name if sub else self.root / name

    def write_spec(self, spec_name: str, spec_dict: dict, prename: str, **record) -> Path:
        """`{prename}_spec.json`: a spec file that runs as it is (`slm-lab run FILE NAME`).

        The `_run` entry records the git SHA, package versions and what `record` adds (seeds);
        spec files skip top-level names that start with '_'.
        """
        run = {"git_sha": util.get_git_sha(), "versions": util.package_versions(),
               "pid": os.getpid(), **record}
        path = self.path("", f"{prename}_spec.json")
        util.atomic_write_json(path, {"_run": run, spec_name: spec_dict})
        return path
