"""Pure helpers: atomic file writes, seeding, provenance (git SHA, package versions), timestamps.

Writes are atomic (docs/ARCHITECTURE.md §5): data goes to a temp file in the target's folder, is
fsync'ed, then `os.replace`d over the target, so a killed run leaves either the old file
or the new one, never half of one.
"""

from __future__ import annotations

import contextlib
import importlib.metadata
import json
import math
import os
import platform
import random
import shutil
import subprocess
import tempfile
from collections.abc import Iterator, Mapping
from datetime import datetime
from pathlib import Path
from typing import IO, Any

import numpy as np
import pandas as pd
import torch

from slm_lab.lib import logger

log = logger.get_logger(__name__)

FILE_TS_FORMAT = "%Y_%m_%d_%H%M%S"
# distribution name -> key in the versions dict (keys are import names, as users know them)
VERSIONED_PACKAGES = {
    "torch": "torch", "numpy": "numpy", "gymnasium": "gymnasium", "ale-py": "ale_py",
    "pandas": "pandas", "ray": "ray", "slm-lab": "slm_lab",
}


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike, mode: str = "w") -> Iterator[IO]:
    """Open a temp file beside `path` for writing; on success fsync and rename it onto `path`.

    On an exception the temp file is removed and `path` is left untouched.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    # same folder as the target: os.replace is only atomic within one filesystem
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.chmod(tmp, 0o644)  # mkstemp's 0600 would make run data unreadable to co-workers
        with os.fdopen(fd, mode) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.remove(tmp)
        raise
    _fsync_dir(path.parent)


def _fsync_dir(folder: Path) -> None:
    """Persist the rename itself; best effort, as some platforms cannot open folders."""
    with contextlib.suppress(OSError):
        fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    with atomic_open(path, "w") as f:
        f.write(text)


def to_jsonable(obj: Any) -> Any:
    """Plain Python values for json: numpy/pandas values unwrapped, nan and ±inf as None.

    JSON has no nan, and `json.dumps` would otherwise write the invalid token `NaN`.
    """
    if isinstance(obj, Mapping):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple, np.ndarray, pd.Series)):
        return [to_jsonable(v) for v in list(obj)]
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    return obj


def atomic_write_json(path: str | os.PathLike, obj: Any) -> None:
    """Write `obj` as indented, valid JSON (nan → null)."""
    atomic_write_text(path, json.dumps(to_jsonable(obj), indent=2, allow_nan=False) + "\n")


def atomic_write_csv(df: pd.DataFrame, path: str | os.PathLike) -> None:
    """Write `df` without its index: the lab's dataframes carry their keys as columns."""
    with atomic_open(path, "w") as f:
        df.to_csv(f, index=False)


def atomic_copy(src: str | os.PathLike, dst: str | os.PathLike) -> None:
    """Copy a file so that `dst` is either its old content or the whole copy (graph copies)."""
    with open(src, "rb") as f_src, atomic_open(dst, "wb") as f_dst:
        shutil.copyfileobj(f_src, f_dst)


def atomic_torch_save(obj: Any, path: str | os.PathLike) -> None:
    with atomic_open(path, "wb") as f:
        torch.save(obj, f)


def read_json(path: str | os.PathLike) -> Any:
    with open(path) as f:
        return json.load(f)


def set_random_seed(seed: int) -> None:
    """Seed python, numpy and torch (CPU and every CUDA device) for reproducible runs."""
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


def init_torch(threads: int) -> None:
    """Torch's per-process settings for training: its thread count, and subnormal floats flushed.

    Adam's second moments of rarely active units decay into subnormal floats, which x86 CPUs
    handle ~10x slower: flushing them to zero took the Adam step of rl-zoo3's CartPole DQN net
    from 685 to 63 µs (cProfile); values below 1.2e-38 carry no training signal.
    """
    torch.set_num_threads(threads)
    torch.set_flush_denormal(True)


def threads_per_process(side_by_side: int) -> int:
    """Torch threads for one of `side_by_side` processes sharing this process's CPUs.

    The CPUs are those the process may run on, bounded by OMP_NUM_THREADS when set (Ray sets
    it to a search trial's CPUs), so side-by-side sessions never oversubscribe the cores.
    """
    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    omp = os.environ.get("OMP_NUM_THREADS", "")
    if omp.isdigit() and int(omp) > 0:
        cpus = min(cpus, int(omp))
    return max(1, cpus // max(side_by_side, 1))


def get_git_sha() -> str | None:
    """The commit SHA of the lab's own source checkout, or None when it is not one (e.g. a wheel)."""
    pkg_dir = Path(__file__).resolve().parents[1]
    try:
        out = subprocess.run(
            ["git", "-C", str(pkg_dir), "rev-parse", "--show-toplevel", "HEAD"],
            capture_output=True, text=True, timeout=10, check=True).stdout.split()
    except (OSError, subprocess.SubprocessError):
        return None
    # an installed package may sit inside some other repository (a user's project)
    if len(out) != 2 or Path(out[0]).resolve() != pkg_dir.parent:
        return None
    return out[1]


def package_versions() -> dict[str, str]:
    """Versions of python and the lab's key packages that are installed, for run provenance."""
    versions = {"python": platform.python_version()}
    for dist, key in VERSIONED_PACKAGES.items():
        with contextlib.suppress(importlib.metadata.PackageNotFoundError):
            versions[key] = importlib.metadata.version(dist)
    return versions


def get_ts() -> str:
    """Now as YYYY_MM_DD_HHMMSS, the timestamp in run folder names."""
    return datetime.now().strftime(FILE_TS_FORMAT)


def finite_scalars(row: Mapping[str, Any]) -> dict[str, float | int]:
    """The finite numbers of a metrics row, as plain Python numbers: what the loggers plot.

    nan marks "not measured yet" (e.g. no finished episode), so it is left out, not plotted.
    """
    scalars = {}
    for key, val in row.items():
        if isinstance(val, np.generic) or (isinstance(val, torch.Tensor) and val.numel() == 1):
            val = val.item()
        if isinstance(val, (int, float)) and not isinstance(val, bool) and math.isfinite(val):
            scalars[key] = val
    return scalars

