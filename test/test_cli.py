"""The command line: bad input ends with one clear line and exit code 2, never a traceback."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
GOOD = {
    "agent": {"name": "Reinforce", "algorithm": {"name": "Reinforce", "gamma": 0.99},
              "memory": {"name": "OnPolicyReplay"},
              "net": {"type": "MLPNet", "hid_layers": [8], "optim_spec": {"name": "Adam", "lr": 0.01}}},
    "env": {"name": "CartPole-v1", "max_frame": 300},
    "meta": {"eval_frequency": 100, "max_session": 1},
}


def run_cli(*args, cwd, cli=False):
    """run_lab.py ARGS, or with `cli` the `slm-lab` command (ARGS start with its subcommand)."""
    entry = ["-m", "slm_lab.cli"] if cli else [str(ROOT / "run_lab.py")]
    return subprocess.run([sys.executable, *entry, *args], cwd=cwd, capture_output=True, text=True, timeout=300)


def write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def with_change(section, key, value):
    spec = json.loads(json.dumps(GOOD))
    target = spec
    for part in section:
        target = target[part]
    target[key] = value
    return json.dumps({"s": spec})


BAD = {
    "malformed": ("s.json", '{"s": {\n  "agent": {,\n}}', ["line 2"]),
    "unknown_key": ("s.json", with_change(["agent", "algorithm"], "gamme", 0.9), ["gamme", "did you mean 'gamma'"]),
    "wrong_type": ("s.json", with_change(["agent", "net"], "hid_layers", "big"), ["agent.net.hid_layers"]),
    "unknown_algorithm": ("s.json", with_change(["agent", "algorithm"], "name", "Reinforcee"), ["Reinforcee"]),
    "unknown_env": ("s.json", with_change(["env"], "name", "CartPoel-v1"), ["CartPoel-v1", "CartPole-v1"]),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_spec_gives_clear_error_and_exit_2(case, tmp_path):
    name, text, expected = BAD[case]
    path = write(tmp_path, name, text)
    result = run_cli(path, "s", "train", cwd=tmp_path)
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr
    assert path in result.stderr or "s.json" in result.stderr
    for part in expected:
        assert part in result.stderr, result.stderr


def test_missing_spec_name(tmp_path):
    path = write(tmp_path, "s.json", json.dumps({"s": GOOD}))
    result = run_cli(path, "t", "train", cwd=tmp_path)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "'t'" in result.stderr and "s" in result.stderr


def test_train_writes_run_folder(tmp_path):
    path = write(tmp_path, "s.json", json.dumps({"s": GOOD}))
    result = run_cli(path, "s", "train", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    run = next((tmp_path / "data").iterdir())
    metrics = json.loads((run / "s_t0_trial_metrics_scalar.json").read_text())
    assert metrics["frame"] == 300
    for name in ("s_spec.json", "s_t0_spec.json", "s_t0_s0_spec.json", "s_t0_trial_graph_mean_returns.png",
                 "info/s_t0_s0_session_df_eval.csv", "graph/s_t0_s0_session_graph_eval.png",
                 "model/s_t0_s0_net_model.pt", "model/s_t0_s0_ckpt-best_net_model.pt"):
        assert (run / name).exists(), name
    saved = json.loads((run / "s_t0_s0_spec.json").read_text())
    assert saved["_run"]["versions"]["torch"] and "seed" in saved["_run"]


def test_malformed_yaml_names_the_line(tmp_path):
    path = write(tmp_path, "s.yaml", "s:\n  agent:\n    name: [unclosed\n  env: {}\n")
    result = run_cli(path, "s", "train", cwd=tmp_path)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "s.yaml" in result.stderr and "line" in result.stderr


def test_unwritable_data_folder(tmp_path):
    (tmp_path / "data").write_text("a file where the data folder should be")
    path = write(tmp_path, "s.json", json.dumps({"s": GOOD}))
    result = run_cli(path, "s", "train", cwd=tmp_path)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "cannot write the run folder" in result.stderr


def test_missing_and_corrupt_checkpoints(tmp_path):
    path = write(tmp_path, "s.json", json.dumps({"s": GOOD}))
    result = run_cli(path, "s", "train@latest", cwd=tmp_path)
    assert result.returncode == 2 and "no run of 's'" in result.stderr
    assert run_cli(path, "s", "train", cwd=tmp_path).returncode == 0
    run = next((tmp_path / "data").iterdir())
    before = (run / "info" / "s_t0_s0_session_df_eval.csv").read_text()
    (run / "model" / "s_t0_s0_resume.pt").write_bytes(b"not a checkpoint")
    result = run_cli(path, "s", f"train@{run}", cwd=tmp_path)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "corrupt" in result.stderr and "s_t0_s0_resume.pt" in result.stderr
    assert (run / "info" / "s_t0_s0_session_df_eval.csv").read_text() == before  # nothing lost
    (run / "model" / "s_t0_s0_ckpt-best_net_model.pt").write_bytes(b"garbage")
    result = run_cli(str(run / "s_t0_spec.json"), "s", "enjoy@s_t0_s0", cwd=tmp_path)
    assert result.returncode == 2 and "corrupt" in result.stderr
    (run / "model" / "s_t0_s0_ckpt-best_net_model.pt").unlink()
    result = run_cli(str(run / "s_t0_spec.json"), "s", "enjoy@s_t0_s0", cwd=tmp_path)
    assert result.returncode == 2 and "no checkpoint to play" in result.stderr


def test_nan_loss_stops_with_the_checkpoint_to_resume_from(tmp_path):
    spec = json.loads(json.dumps(GOOD))
    spec["env"] = {"name": "test.experiment.crash_env:NanReward", "max_frame": 1000}
    path = write(tmp_path, "s.json", json.dumps({"s": spec}))
    result = subprocess.run([sys.executable, str(ROOT / "run_lab.py"), path, "s", "train"], cwd=tmp_path,
                            capture_output=True, text=True, timeout=300, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert result.returncode == 2 and "Traceback" not in result.stderr.split("slm-lab: error")[-1]
    assert "loss is nan" in result.stderr and "train@" in result.stderr


def test_convnet_on_vector_observations(tmp_path):
    spec = json.loads(json.dumps(GOOD))
    spec["agent"]["net"] = {"type": "ConvNet", "conv_hid_layers": [[8, 3, 1]], "optim_spec": {"name": "Adam", "lr": 0.01}}
    result = run_cli(write(tmp_path, "s.json", json.dumps({"s": spec})), "s", "train", cwd=tmp_path)
    assert result.returncode == 2 and "Traceback" not in result.stderr.split("slm-lab: error")[-1]
    assert "needs image observations" in result.stderr and "(4,)" in result.stderr


@pytest.mark.parametrize("algorithm", ["DQN", "SARSA"])
def test_value_based_algorithm_on_continuous_actions(algorithm, tmp_path):
    spec = {
        "agent": {"name": algorithm, "algorithm": {"name": algorithm, "action_policy": "epsilon_greedy",
                                                   "explore_var_spec": {"name": "no_decay", "start_val": 0.1}},
                  "memory": {"name": "Replay", "batch_size": 8, "max_size": 100} if algorithm == "DQN"
                  else {"name": "OnPolicyBatchReplay"},
                  "net": {"type": "MLPNet", "hid_layers": [8], "optim_spec": {"name": "Adam", "lr": 0.01}}},
        "env": {"name": "Pendulum-v1", "max_frame": 300},
        "meta": {"eval_frequency": 100, "max_session": 1},
    }
    result = run_cli(write(tmp_path, "s.json", json.dumps({"s": spec})), "s", "train", cwd=tmp_path)
    assert result.returncode == 2 and "Traceback" not in result.stderr.split("slm-lab: error")[-1]
    assert "needs a Discrete action space" in result.stderr


def test_run_help_lists_every_mode_and_option():
    from typer.testing import CliRunner

    from slm_lab.cli import app

    result = CliRunner().invoke(app, ["run", "--help"], env={"COLUMNS": "200"}, terminal_width=200)
    assert result.exit_code == 0, result.output
    for mode in ("dev", "train", "search", "train@{run_dir|latest}", "enjoy@{run_dir|latest|session_spec_file}",
                 "eval@{run_dir|latest|session_spec_file}"):
        assert mode in result.output, mode
    for option in ("--set", "--episodes", "--record", "--stochastic", "--use-spec-file", "--ray-address",
                   "--tracker", "--mlflow-uri", "env.max_frame"):
        assert option in result.output, option


def test_benchmark_is_a_command():
    from typer.testing import CliRunner

    from slm_lab.cli import app

    result = CliRunner().invoke(app, ["benchmark", "--help"], env={"COLUMNS": "200"}, terminal_width=200)
    assert result.exit_code == 0 and "--out" in result.output and "BENCHMARKS.md" in result.output
