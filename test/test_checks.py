"""Mistakes that used to surface only after the sessions started (issue 26), each refused before the
run folder is made, with one line and exit 2, through the entry point the command line uses."""

import json
import re

import pytest

from slm_lab.cli import main
from slm_lab.lib.error import SpecError
from slm_lab.spec.validate import load_spec
from test.test_cli import GOOD

PPO_YAML = """s:
  agent:
    name: PPO
    algorithm: {name: PPO, time_horizon: 16, minibatch_size: 16, training_epoch: 1}
    memory: {name: OnPolicyBatchReplay}
    net:
      type: MLPNet
      hid_layers: [8]
      optim_spec: {name: Adam, lr: 3e-4}
      lr_scheduler_spec: {name: LinearToZero, frame: 1e5}
  env: {name: CartPole-v1, max_frame: 300}
  meta: {eval_frequency: 100, max_session: 1}
"""


def cli(capsys, *args) -> tuple[int, str, str]:
    """`slm-lab ARGS` in this process: (exit code, stdout, stderr)."""
    try:
        main(list(args))
        code = 0
    except SystemExit as e:
        code = e.code
    out, err = capsys.readouterr()
    return code, out, err


def refused(capsys, tmp_path, *args) -> str:
    """Run `slm-lab run ARGS` in tmp_path; it must end with one error line, exit 2 and no run folder."""
    code, _, err = cli(capsys, "run", *args)
    assert code == 2, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("slm-lab: error: "), err
    assert not (tmp_path / "data").exists()
    return lines[0]


def write_spec(tmp_path, spec: dict, name: str = "s.json") -> str:
    path = tmp_path / name
    path.write_text(json.dumps({"s": spec}))
    return str(path)


@pytest.fixture(autouse=True)
def _in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)


def test_yaml_exponent_without_a_dot_is_the_number_it_means(tmp_path):
    """PyYAML reads `3e-4` as a string, so this spec once crashed its session in a comparison."""
    (tmp_path / "s.yaml").write_text(PPO_YAML)
    spec = load_spec(str(tmp_path / "s.yaml"), "s")
    assert spec.agent.net.optim_spec["lr"] == 3e-4 and isinstance(spec.agent.net.optim_spec["lr"], float)
    assert spec.agent.net.lr_scheduler_spec["frame"] == 100_000


def test_a_json_lr_that_is_no_number_is_refused(tmp_path, capsys):
    spec = json.loads(json.dumps(GOOD))
    spec["agent"]["net"]["optim_spec"]["lr"] = "1e-3x"
    line = refused(capsys, tmp_path, write_spec(tmp_path, spec), "s", "train")
    assert line.endswith("key 'agent.net.optim_spec': optimizer 'Adam': 'lr' expects a number, got '1e-3x'")


NUMERIC = [  # (net key, spec, what it becomes or the error)
    ("optim_spec", {"name": "SGD", "lr": "0.01", "momentum": "0.9", "nesterov": True}, {"lr": 0.01, "momentum": 0.9}),
    ("optim_spec", {"name": "Adam", "betas": ["0.9", 0.99]}, {"betas": [0.9, 0.99]}),
    ("optim_spec", {"name": "Adam", "eps": "tiny"}, "'eps' expects a number, got 'tiny'"),
    ("optim_spec", {"name": "Adam", "amsgrad": "yes"}, "'amsgrad' expects true or false, got 'yes'"),
    ("optim_spec", {"name": "Adam", "betas": 0.9}, "'betas' expects a list of numbers, got 0.9"),
    ("loss_spec", {"name": "HuberLoss", "delta": "2"}, {"delta": 2.0}),
    ("loss_spec", {"name": "SmoothL1Loss", "beta": [1]}, "'beta' expects a number, got [1]"),
    ("loss_spec", {"name": "MSELoss", "reduction": 0}, "'reduction' expects a string, got 0"),
    ("lr_scheduler_spec", {"name": "StepLR", "step_size": "1e3", "gamma": "0.5"}, {"step_size": 1000, "gamma": 0.5}),
    ("lr_scheduler_spec", {"name": "StepLR", "step_size": 2.5}, "'step_size' expects an integer, got 2.5"),
    ("lr_scheduler_spec", {"name": "LinearToZero", "frame": "many"}, "'frame' expects an integer, got 'many'"),
]


@pytest.mark.parametrize("key, value, expected", NUMERIC)
def test_numeric_kwargs_of_optimiser_loss_and_scheduler_specs(key, value, expected, tmp_path):
    spec = json.loads(json.dumps(GOOD))
    spec["agent"]["net"][key] = value
    path = write_spec(tmp_path, spec)
    if isinstance(expected, str):
        with pytest.raises(SpecError, match=f"key 'agent.net.{key}': .*: {re.escape(expected)}$"):
            load_spec(path, "s")
    else:
        loaded = getattr(load_spec(path, "s").agent.net, key)
        assert {k: loaded[k] for k in expected} == expected


@pytest.mark.parametrize("value, expected", [
    ({"name": "linear_decay", "start_val": "1.0", "end_val": "0.1", "start_step": "0", "end_step": 1e3},
     {"start_val": 1.0, "end_val": 0.1, "start_step": 0, "end_step": 1000}),
    ({"name": "linear_decay", "start_val": "high", "end_val": 0.1}, "expected a number, got 'high'"),
    ({"name": "linear_decay", "start_val": 1.0, "end_step": 2.5}, "expected an integer, got 2.5"),
])
def test_numeric_keys_of_schedule_specs(value, expected, tmp_path):
    spec = json.loads(json.dumps(GOOD))
    spec["agent"]["algorithm"]["entropy_coef_spec"] = value
    path = write_spec(tmp_path, spec)
    if isinstance(expected, str):
        with pytest.raises(SpecError, match=f"key 'agent.algorithm.entropy_coef_spec.*': {expected}"):
            load_spec(path, "s")
    else:
        loaded = load_spec(path, "s").agent.algorithm.entropy_coef_spec
        assert {k: getattr(loaded, k) for k in expected} == expected


def test_dqn_on_a_box_action_space_is_refused_before_the_run(tmp_path, capsys):
    spec = {"agent": {"name": "DQN", "algorithm": {"name": "DQN", "explore_var_spec": {"start_val": 0.1}},
                      "memory": {"name": "Replay", "batch_size": 8, "max_size": 100},
                      "net": {"type": "MLPNet", "hid_layers": [8]}},
            "env": {"name": "Pendulum-v1", "max_frame": 300}, "meta": {"max_session": 2}}
    line = refused(capsys, tmp_path, write_spec(tmp_path, spec), "s", "train")
    assert "spec 's': DQN needs a Discrete action space, got Box(-2.0, 2.0, (1,), float32)" in line


def test_a_custom_env_module_that_does_not_import_is_one_line_with_the_import_path(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("PYTHONPATH", "/opt/envs")
    (tmp_path / "my_envs.py").write_text("import no_such_dependency\n")
    spec = json.loads(json.dumps(GOOD))
    spec["env"]["name"] = "my_envs:Corridor-v0"
    spec["meta"]["max_session"] = 3  # one line, not one per session
    line = refused(capsys, tmp_path, write_spec(tmp_path, spec), "s", "train")
    assert "cannot import module my_envs (ModuleNotFoundError: No module named 'no_such_dependency')" in line
    assert f"the working directory is {tmp_path}" in line and "PYTHONPATH is /opt/envs" in line


def test_a_set_key_that_fills_nothing_is_refused_with_a_did_you_mean(tmp_path, capsys):
    line = refused(capsys, tmp_path, write_spec(tmp_path, GOOD), "s", "train", "--set", "max_frame=3000")
    assert "--set max_frame=3000: the spec has no ${max_frame} to fill" in line
    assert line.endswith("(did you mean --set env.max_frame=3000?)")
    line = refused(capsys, tmp_path, write_spec(tmp_path, GOOD), "s", "train", "--set", "env.max_fram=3000")
    assert "unknown key 'max_fram' (did you mean 'max_frame'?)" in line


@pytest.mark.parametrize("mode", ["train", "enjoy", "eval"])
def test_at_a_folder_that_is_no_run_is_one_line(mode, tmp_path, capsys):
    (tmp_path / "notes").mkdir()
    (tmp_path / "notes" / "todo.txt").write_text("not a run")
    line = refused(capsys, tmp_path, write_spec(tmp_path, GOOD), "s", f"{mode}@notes")
    assert line.endswith(f"{mode}@notes: notes is not a run folder: it has no s_spec.json, the file a run of "
                         f"'s' writes first")
