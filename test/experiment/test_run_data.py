"""The run folder layout of slm_lab/experiment/run_data.py (docs/ARCHITECTURE.md §5): names, prenames, spec files."""

import json
import os
import re
from datetime import datetime

import pytest

from slm_lab.experiment import run_data
from slm_lab.experiment.run_data import RunDir
from slm_lab.lib import util
from slm_lab.spec.validate import load_spec, load_spec_dict, spec_to_dict
from test.test_cli import GOOD


def test_create_makes_the_design_layout(tmp_path):
    before = datetime.now().replace(microsecond=0)
    run = RunDir.create("a", tmp_path / "data")
    after = datetime.now()
    assert run.root.parent == tmp_path / "data"  # missing parents are created
    match = re.fullmatch(r"a_(\d{4}_\d\d_\d\d_\d{6})", run.root.name)
    assert match, run.root.name
    assert before <= datetime.strptime(match.group(1), "%Y_%m_%d_%H%M%S") <= after
    assert sorted(p.name for p in run.root.iterdir()) == ["graph", "info", "log", "model"]
    assert all(p.is_dir() for p in run.root.iterdir())


def test_runs_started_in_the_same_second_get_their_own_folders(tmp_path, monkeypatch):
    monkeypatch.setattr(util, "get_ts", lambda: "2026_01_02_030405")
    names = [RunDir.create("a", tmp_path).root.name for _ in range(3)]
    assert names == ["a_2026_01_02_030405", "a_2026_01_02_030405_1", "a_2026_01_02_030405_2"]
    assert [RunDir.split_name(n) for n in names] == [
        ("a", "2026_01_02_030405"), ("a", "2026_01_02_030405_1"), ("a", "2026_01_02_030405_2")]


@pytest.mark.parametrize("folder, expected", [
    ("a_2026_01_02_030405", ("a", "2026_01_02_030405")),
    ("ppo_v2_cartpole_2026_01_02_030405", ("ppo_v2_cartpole", "2026_01_02_030405")),
    ("a_2026_01_02_030405_12", ("a", "2026_01_02_030405_12")),
    ("a_2026_01_02", None),  # no HHMMSS
    ("a_2026_01_02_0304", None),
    ("a", None),
    ("a_2026_01_02_030405_x", None),
])
def test_split_name(folder, expected):
    assert RunDir.split_name(folder) == expected


def test_prename_follows_spec_trial_session():
    assert RunDir.prename("a") == "a"
    assert RunDir.prename("a", 0) == "a_t0"  # trial 0 is a trial, not a missing one
    assert RunDir.prename("a", 0, 0) == "a_t0_s0"
    assert RunDir.prename("a_b", 12, 3) == "a_b_t12_s3"


def test_path_is_under_the_root_or_a_subfolder(tmp_path):
    run = RunDir(tmp_path / "a_2026_01_02_030405")
    assert run.path("", "a_spec.json") == tmp_path / "a_2026_01_02_030405" / "a_spec.json"
    assert run.path("model", "a_t0_s0_net_model.pt") == tmp_path / "a_2026_01_02_030405" / "model" / \
        "a_t0_s0_net_model.pt"


def test_the_file_names_of_a_run(tmp_path):
    """The layout docs/ARCHITECTURE.md §5 lists and the original lab's tools read: spelt here once."""
    run = RunDir(tmp_path)
    names = {
        run.spec_file("a_t0"): "a_t0_spec.json",
        run.log_file("a_t0_s1"): "log/a_t0_s1.log",
        run.tensorboard_dir("a_t0_s1"): "log/a_t0_s1",
        run.tune_dir(): "log/tune",
        run.session_df("a_t0_s1", "train"): "info/a_t0_s1_session_df_train.csv",
        run.session_metrics("a_t0_s1"): "info/a_t0_s1_session_metrics_scalar.json",
        run.session_graph("a_t0_s1", "eval"): "graph/a_t0_s1_session_graph_eval.png",
        run.trial_metrics("a_t0"): "info/a_t0_trial_metrics_scalar.json",
        run.trial_metrics("a_t0", top=True): "a_t0_trial_metrics_scalar.json",
        run.trial_graph("a_t0"): "graph/a_t0_trial_graph_mean_returns.png",
        run.trial_graph("a_t0", top=True): "a_t0_trial_graph_mean_returns.png",
        run.global_df("a_t0"): "info/a_t0_global_df_eval.csv",
        run.model_prepath("a_t0_s1"): "model/a_t0_s1",
        run.model_prepath("a_t0_s1", best=True): "model/a_t0_s1_ckpt-best",
        run.resume_file("a_t0_s1"): "model/a_t0_s1_resume.pt",
        run.search_trial("a_t2"): "info/a_t2_search_trial.json",
        run.experiment_df("a"): "info/a_experiment_df.csv",
        run.experiment_graph("a"): "graph/a_experiment_graph.png",
        run.experiment_graph("a", top=True): "a_experiment_graph.png",
        run.multi_trial_graph("a"): "graph/a_multi_trial_graph_mean_returns_ma.png",
        run.eval_metrics("a_t0_s1"): "info/a_t0_s1_eval_metrics.json",
        run.enjoy_video("a_t0_s1"): "a_t0_s1_enjoy.mp4",
    }
    assert {path.relative_to(tmp_path).as_posix(): name for path, name in names.items()} == \
        {name: name for name in names.values()}


def test_the_files_of_a_trial_are_found_by_index(tmp_path):
    run = RunDir.create("a", tmp_path)
    for name in ("a_t0_s1", "a_t0_s10", "a_t0_s0", "a_t1_s0", "a_b_t0_s2"):  # a_b is another spec
        run.session_df(name, "eval").write_text("")
        run.resume_file(name).write_text("")
        run.session_metrics(name).write_text("")
        run.spec_file(name.rpartition("_")[0]).write_text("")
    run.session_df("a_t0_s3", "train").write_text("")  # no eval rows: not an eval dataframe
    assert run.session_dfs("a_t0") == {s: run.session_df(f"a_t0_s{s}", "eval") for s in (0, 1, 10)}
    assert run.resume_files("a_t0") == sorted(run.resume_file(f"a_t0_s{s}") for s in (0, 1, 10))
    assert run.session_metrics_files("a_t0") == sorted(run.session_metrics(f"a_t0_s{s}") for s in (0, 1, 10))
    assert run.trial_indices("a") == [0, 1]


def test_write_spec_is_a_runnable_spec_file_with_its_run_record(tmp_path):
    run = RunDir.create("s", tmp_path)
    spec_dict = spec_to_dict(load_spec_dict({"name": "s", **GOOD}))
    path = run.write_spec("s", spec_dict, "s_t0", seeds=[3, 4], trial=0)
    assert path == run.root / "s_t0_spec.json"
    saved = json.loads(path.read_text())
    assert list(saved) == ["_run", "s"] and saved["s"] == spec_dict
    record = saved["_run"]
    assert record["pid"] == os.getpid() and record["seeds"] == [3, 4] and record["trial"] == 0
    assert record["versions"]["torch"] and "git_sha" in record
    reloaded = spec_to_dict(load_spec(str(path), "s"))  # `slm-lab run FILE s` runs it as it is
    assert reloaded == {**spec_dict, "spec_file": str(path)}
    # written atomically: no temp file is left beside it
    assert sorted(p.name for p in run.root.iterdir()) == ["graph", "info", "log", "model", "s_t0_spec.json"]


def test_machine_info_lists_gpus_only_when_there_are_some(monkeypatch):
    run_data.machine_info.cache_clear()
    try:
        monkeypatch.setattr(run_data, "_nvidia_gpus", lambda: [])
        info = run_data.machine_info()
        assert set(info) == {"cpu", "cores", "os", "arch"} and info["cores"] == os.cpu_count()
        run_data.machine_info.cache_clear()
        monkeypatch.setattr(run_data, "_nvidia_gpus", lambda: ["NVIDIA H100 80GB HBM3"])
        assert run_data.machine_info()["gpus"] == ["NVIDIA H100 80GB HBM3"]
    finally:
        run_data.machine_info.cache_clear()  # later callers see the real machine
