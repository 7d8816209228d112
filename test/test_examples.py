"""examples/: the custom env of book Part IV learns, in train mode (2 sessions) and search mode
(2 trials, then `retro` and `plot` of the search), run by the `slm-lab` console script from a
folder holding `examples/` (as the repo root does), so that `examples.grid_target:GridTarget-v0`
is imported from the working directory in the spawned session processes and in the Ray workers."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from slm_lab.cli import main
from slm_lab.experiment import lab

ROOT = Path(__file__).resolve().parents[1]
SLM_LAB = Path(sys.executable).with_name("slm-lab")
SPEC = "examples/grid_target_spec.json"
NAME = "grid_target_ppo"
OPTIMAL, RANDOM = 0.91, -0.41  # mean returns of the shortest path and of a random policy (measured)


@pytest.fixture
def workdir(tmp_path):
    shutil.copytree(ROOT / "examples", tmp_path / "examples", ignore=shutil.ignore_patterns("__pycache__"))
    return tmp_path


def lab_command(*args, cwd) -> subprocess.CompletedProcess:
    """`slm-lab ARGS` in `cwd`, on embedded Ray and with no PYTHONPATH (examples/ comes from cwd)."""
    if not SLM_LAB.exists():
        pytest.skip("the slm-lab console script is not installed beside this python")
    env = {k: v for k, v in os.environ.items() if k not in ("RAY_ADDRESS", "PYTHONPATH")}
    return subprocess.run([str(SLM_LAB), *args], cwd=cwd, capture_output=True, text=True, timeout=400, env=env)


def slm_lab(*args, cwd):
    """`slm-lab run` of the examples spec; its run folder."""
    result = lab_command("run", SPEC, NAME, *args, cwd=cwd)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-4000:]
    return next((cwd / "data").iterdir())


def test_examples_spec_learns_in_train_mode_with_2_sessions(workdir):
    run = slm_lab("train", cwd=workdir)
    metrics = json.loads((run / f"{NAME}_t0_trial_metrics_scalar.json").read_text())
    assert metrics["sessions"] == [0, 1] and metrics["frame"] == 10_000
    assert metrics["final_return"] > 0.75 and metrics["total_reward_ma"] > 0.7, metrics
    spec = json.loads((run / f"{NAME}_t0_s1_spec.json").read_text())
    assert spec[NAME]["env"]["name"] == "examples.grid_target:GridTarget-v0"


def test_examples_spec_searches_2_trials_then_retro_and_plot(workdir):
    run = slm_lab("search", "--set", "meta.max_session=1", cwd=workdir)
    df = pd.read_csv(run / "info" / f"{NAME}_experiment_df.csv")
    assert sorted(df["agent.net.optim_spec.lr"]) == [0.001, 0.002] and set(df["status"]) == {"done"}
    for name in (f"{NAME}_t0_trial_metrics_scalar.json", f"{NAME}_t1_trial_metrics_scalar.json",
                 f"{NAME}_experiment_graph.png", f"graph/{NAME}_multi_trial_graph_mean_returns_ma.png"):
        assert (run / name).exists(), name
    # retro rebuilds a trial's metrics; plot overlays two runs' trial curves
    (run / f"{NAME}_t1_trial_metrics_scalar.json").unlink()
    assert lab_command("retro", str(run), cwd=workdir).returncode == 0
    assert (run / f"{NAME}_t1_trial_metrics_scalar.json").exists()
    shutil.copytree(run, workdir / "other_run")
    result = lab_command("plot", str(run), str(workdir / "other_run"), "--out", "both.png", cwd=workdir)
    assert result.returncode == 0 and "4 trial curve(s)" in result.stdout
    assert (workdir / "both.png").stat().st_size > 0
    assert (df["total_reward_ma"] > 0.7).all(), df.to_string()  # both trials learned


def test_class_path_form_in_process(tmp_path, monkeypatch):
    monkeypatch.chdir(ROOT)
    monkeypatch.setattr(lab, "DATA_DIR", tmp_path / "data")
    main(["run", SPEC, NAME, "train", "--set", "env.name=examples.grid_target:GridTarget",
          "--set", "meta.max_session=1", "--set", "env.max_frame=4000", "--set", "env.max_t=30"])
    run = next((tmp_path / "data").iterdir())
    metrics = json.loads((run / f"{NAME}_t0_trial_metrics_scalar.json").read_text())
    assert metrics["final_return"] > 0.5, metrics  # well above random (RANDOM) after 4000 frames
