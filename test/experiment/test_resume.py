"""Runs you can trust: SIGKILL then train@ resume, SIGINT checkpoints, determinism, enjoy."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

ROOT = Path(__file__).resolve().parents[2]


def write_spec(tmp_path, max_frame, seed=7, **meta):
    spec = {
        "agent": {"name": "Reinforce", "algorithm": {"name": "Reinforce", "center_return": True},
                  "memory": {"name": "OnPolicyReplay"},
                  "net": {"type": "MLPNet", "hid_layers": [32], "optim_spec": {"name": "Adam", "lr": 0.01}}},
        "env": {"name": "CartPole-v1", "max_frame": max_frame},
        "meta": {"eval_frequency": 1000, "log_frequency": 500, "max_session": 1, "random_seed": seed, **meta},
    }
    path = tmp_path / "s.json"
    path.write_text(json.dumps({"s": spec}))
    return str(path)


def start(tmp_path, *args):
    return subprocess.Popen([sys.executable, str(ROOT / "run_lab.py"), *args], cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)


def wait_for_rows(tmp_path, rows, proc, timeout=120):
    deadline = time.time() + timeout
    while time.time() < deadline:
        csvs = list(tmp_path.glob("data/s_*/info/s_t0_s0_session_df_eval.csv"))
        if csvs and len(pd.read_csv(csvs[0])) >= rows and list(tmp_path.glob("data/s_*/model/*_resume.pt")):
            return
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.05)
    raise TimeoutError


def run(tmp_path, *args):
    return subprocess.run([sys.executable, str(ROOT / "run_lab.py"), *args], cwd=tmp_path,
                          capture_output=True, text=True, timeout=600)


def eval_frames(tmp_path):
    return pd.read_csv(next(tmp_path.glob("data/s_*/info/s_t0_s0_session_df_eval.csv")))["frame"].tolist()


def test_sigkill_then_resume_to_another_max_frame(tmp_path):
    proc = start(tmp_path, write_spec(tmp_path, 200_000), "s", "train")
    wait_for_rows(tmp_path, 3, proc)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert eval_frames(tmp_path)[:3] == [500, 1000, 1500]  # readable after the kill
    result = run(tmp_path, write_spec(tmp_path, 200_000), "s", "train@latest", "--set", "env.max_frame=12000")
    assert result.returncode == 0, result.stderr
    assert "resumes at frame" in result.stderr
    # no rigorous_eval: the eval rows are the train rows (every log_frequency), as the original's
    assert eval_frames(tmp_path) == list(range(500, 12_001, 500))
    assert not list(tmp_path.glob("data/s_*/info/s_t0_s0_session_df_train.csv"))  # the eval file holds them
    metrics = json.loads(next(tmp_path.glob("data/s_*/s_t0_trial_metrics_scalar.json")).read_text())
    assert metrics["frame"] == 12_000


def test_sigint_saves_a_checkpoint_and_exits_cleanly(tmp_path):
    proc = start(tmp_path, write_spec(tmp_path, 200_000), "s", "train")
    wait_for_rows(tmp_path, 1, proc)
    os.killpg(proc.pid, signal.SIGINT)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr and "train@" in stderr
    run_dir = next(tmp_path.glob("data/s_*"))
    assert (run_dir / "model" / "s_t0_s0_resume.pt").exists()


def test_same_spec_and_seed_give_identical_metrics(tmp_path):
    cwds = [tmp_path / str(i) for i in range(2)]
    procs = []
    for cwd in cwds:  # both at once: the same numbers whatever else runs beside
        cwd.mkdir()
        procs.append(start(cwd, write_spec(cwd, 4000, max_session=2), "s", "train"))
    for proc in procs:
        _, err = proc.communicate(timeout=600)
        assert proc.returncode == 0, err
    outputs = [[p.read_text() for p in sorted(cwd.glob("data/s_*/**/*metrics_scalar.json"))] for cwd in cwds]
    assert len(outputs[0]) == 4 and outputs[0] == outputs[1]


@pytest.fixture(scope="module")
def trained(tmp_path_factory) -> tuple[Path, Path]:
    """(working folder, run folder) of one 2000-frame run, which enjoy and eval only read."""
    cwd = tmp_path_factory.mktemp("trained")
    assert run(cwd, write_spec(cwd, 2000), "s", "train").returncode == 0
    return cwd, next(cwd.glob("data/s_*"))


def test_enjoy_writes_a_video(trained):
    cwd, run_dir = trained
    result = run(cwd, str(run_dir / "s_t0_spec.json"), "s", "enjoy@s_t0_s0", "--episodes", "2", "--record")
    assert result.returncode == 0, result.stderr
    assert result.stdout.count("return") == 3
    video = run_dir / "s_t0_s0_enjoy.mp4"
    assert video.stat().st_size > 1000


def test_eval_scores_the_best_checkpoint(trained):
    cwd, run_dir = trained
    result = run(cwd, str(run_dir / "s_t0_spec.json"), "s", "eval@s_t0_s0", "--episodes", "4")
    assert result.returncode == 0, result.stderr
    metrics = json.loads((run_dir / "info" / "s_t0_s0_eval_metrics.json").read_text())
    assert metrics["episodes"] == 4 and metrics["min_return"] <= metrics["mean_return"] <= metrics["max_return"]
