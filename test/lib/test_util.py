"""Atomic writes, seeding and provenance helpers of slm_lab/lib/util.py."""

import json
import random
import re

import numpy as np
import pandas as pd
import pytest
import torch

from slm_lab.lib import util


def test_atomic_write_text_leaves_no_temp_file(tmp_path):
    path = tmp_path / "sub" / "a.txt"  # missing folders are created
    util.atomic_write_text(path, "hello")
    util.atomic_write_text(path, "world")
    assert path.read_text() == "world"
    assert [p.name for p in path.parent.iterdir()] == ["a.txt"]


def test_failed_write_keeps_old_file(tmp_path):
    path = tmp_path / "a.txt"
    util.atomic_write_text(path, "old")
    with pytest.raises(RuntimeError), util.atomic_open(path) as f:
        f.write("half")
        raise RuntimeError("killed mid-write")
    assert path.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["a.txt"]


def test_atomic_write_json_valid_with_nan_and_numpy(tmp_path):
    path = tmp_path / "m.json"
    obj = {"nan": float("nan"), "inf": np.inf, "np_float": np.float32(0.5), "np_int": np.int64(3),
           "arr": np.array([1.0, np.nan]), "nested": [{"x": np.float64("nan")}], "s": "ok"}
    util.atomic_write_json(path, obj)
    text = path.read_text()
    assert "NaN" not in text and "Infinity" not in text
    assert json.loads(text) == {"nan": None, "inf": None, "np_float": 0.5, "np_int": 3,
                                "arr": [1.0, None], "nested": [{"x": None}], "s": "ok"}
    assert util.read_json(path) == json.loads(text)
    assert text.startswith('{\n  "nan"')  # indent 2


def test_atomic_write_csv_roundtrip(tmp_path):
    df = pd.DataFrame({"frame": [0, 100], "total_reward": [np.nan, 1.5]})
    path = tmp_path / "df.csv"
    util.atomic_write_csv(df, path)
    pd.testing.assert_frame_equal(pd.read_csv(path), df, check_dtype=False)
    assert path.read_text().splitlines()[0] == "frame,total_reward"  # no index column


def test_atomic_torch_save_loads_weights_only(tmp_path):
    path = tmp_path / "model.pt"
    state = {"w": torch.arange(3.0)}
    util.atomic_torch_save(state, path)
    assert torch.equal(torch.load(path, weights_only=True)["w"], state["w"])
    assert [p.name for p in tmp_path.iterdir()] == ["model.pt"]


def test_set_random_seed_reproducible():
    def draw():
        return random.random(), np.random.rand(), torch.rand(1).item()

    util.set_random_seed(7)
    first = draw()
    util.set_random_seed(7)
    assert draw() == first
    util.set_random_seed(8)
    assert draw() != first


@pytest.mark.parametrize("cpus, omp, side_by_side, threads", [
    (8, "", 1, 8), (8, "", 4, 2), (2, "", 4, 1), (8, "4", 1, 4), (8, "4", 2, 2), (8, "x", 2, 4),
])
def test_threads_per_process_shares_the_cpus(monkeypatch, cpus, omp, side_by_side, threads):
    monkeypatch.setattr(util.os, "sched_getaffinity", lambda pid: set(range(cpus)), raising=False)
    monkeypatch.setenv("OMP_NUM_THREADS", omp)
    assert util.threads_per_process(side_by_side) == threads


def test_git_sha():
    sha = util.get_git_sha()
    assert sha is None or re.fullmatch(r"[0-9a-f]{40}", sha)


def test_package_versions():
    versions = util.package_versions()
    assert versions["torch"].split("+")[0] == torch.__version__.split("+")[0]
    assert {"python", "numpy", "pandas"} <= set(versions)
    assert all(isinstance(v, str) for v in versions.values())


def test_get_ts_format():
    assert re.fullmatch(r"\d{4}_\d{2}_\d{2}_\d{6}", util.get_ts())
