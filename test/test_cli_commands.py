"""`slm-lab --version`, `validate`, `show`, the help's examples, and train@ / enjoy@ / eval@ on
tiny in-process runs (issue 26)."""

import json
import re

import pytest
from typer.testing import CliRunner

from slm_lab.cli import app
from slm_lab.experiment.lab import format_wall
from slm_lab.spec.validate import load_spec, load_spec_dict
from test.test_checks import cli, write_spec
from test.test_cli import GOOD


@pytest.fixture(autouse=True)
def _in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)


def test_version(capsys):
    from importlib import metadata

    code, out, _ = cli(capsys, "--version")
    assert code == 0 and out.strip() == f"slm-lab {metadata.version('slm-lab')}"


def test_validate_every_spec_of_a_file_and_say_which_are_bad(tmp_path, capsys):
    bad = json.loads(json.dumps(GOOD))
    bad["agent"]["algorithm"]["gamme"] = 0.9
    path = tmp_path / "two.json"
    path.write_text(json.dumps({"good": GOOD, "bad": bad}))
    code, out, err = cli(capsys, "validate", str(path))
    assert code == 2
    assert out.splitlines() == ["good: ok (Reinforce on CartPole-v1, 1 session(s), 300 frames)"]
    assert "key 'agent.algorithm.gamme': unknown key 'gamme' (did you mean 'gamma'?)" in err
    assert err.strip().endswith("1 spec(s) of " + str(path) + " are bad (above)")
    code, out, err = cli(capsys, "validate", str(path), "bad")
    assert code == 2 and not out and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "data").exists()


def test_validate_the_library_file_of_the_demo(capsys):
    code, out, _ = cli(capsys, "validate", "benchmark/ppo/ppo_cartpole.json")
    assert code == 0 and out.splitlines() == [
        "ppo_cartpole: ok (PPO on CartPole-v1, 4 session(s), 100000 frames)",
        "ppo_shared_cartpole: ok (PPO on CartPole-v1, 4 session(s), 100000 frames)"]


def test_show_prints_the_normalised_spec_with_defaults(tmp_path, capsys):
    path = write_spec(tmp_path, GOOD)
    code, out, _ = cli(capsys, "show", path, "s", "--set", "env.num_envs=2")
    shown = json.loads(out)
    assert code == 0 and shown["env"]["num_envs"] == 2
    assert shown["meta"]["max_trial"] == 1 and shown["agent"]["net"]["hid_layers_activation"] == "relu"
    assert load_spec_dict(shown) == load_spec(path, "s", {"env.num_envs": "2"})


def test_the_help_examples_set_only_keys_that_exist(tmp_path):
    """`--set max_frame=50000` in the help once was silently ignored: every example pair must apply to
    a spec like the one it names (with a ${env} placeholder)."""
    result = CliRunner().invoke(app, ["--help"], env={"COLUMNS": "200"}, terminal_width=200)
    pairs = [p.split("=", 1) for p in re.findall(r"--set (\S+=\S+)", result.output)]
    assert {k for k, _ in pairs} == {"env", "env.max_frame"}
    spec = json.loads(json.dumps(GOOD))
    spec["env"]["name"] = "${env}"
    for key, value in pairs:
        assert load_spec(write_spec(tmp_path, spec), "s", {"env": "CartPole-v1", key: value})


@pytest.mark.parametrize("seconds, text", [(4.26, "4.3 s"), (245, "4 min 05 s"), (7380, "2 h 03 min")])
def test_wall_time_in_words(seconds, text):
    assert format_wall(seconds) == text


def test_train_then_resume_from_the_recorded_spec(tmp_path, capsys):
    """A run started with --set meta.max_session=1 resumes as it was started (the spec file asks for 2
    sessions); nothing left says so; a larger max_frame trains on and is recorded in the run's spec."""
    spec = json.loads(json.dumps(GOOD))
    spec["meta"]["max_session"] = 2
    path = write_spec(tmp_path, spec)
    code, out, _ = cli(capsys, "run", path, "s", "train", "--set", "meta.max_session=1")
    assert code == 0 and re.search(r"s done in [\d.]+ s: final_return", out)
    run = next((tmp_path / "data").iterdir())
    metrics = (run / "s_t0_trial_metrics_scalar.json").read_text()
    code, out, _ = cli(capsys, "run", path, "s", "train@latest")
    assert code == 0 and "s: nothing left to train: every session reached its 300 frames" in out
    assert "--set env.max_frame=600" in out and (run / "s_t0_trial_metrics_scalar.json").read_text() == metrics
    code, _, err = cli(capsys, "run", path, "s", f"train@{run}", "--set", "meta.max_session=2")
    assert code == 2 and "it ran 1 session(s) and the spec asks for meta.max_session 2; resume with " \
                          "--set meta.max_session=1" in err
    code, out, _ = cli(capsys, "run", path, "s", f"train@{run}", "--set", "env.max_frame=500")
    assert code == 0 and json.loads((run / "s_t0_trial_metrics_scalar.json").read_text())["frame"] == 500
    recorded = json.loads((run / "s_spec.json").read_text())
    assert recorded["s"]["env"]["max_frame"] == 500 and recorded["s"]["meta"]["max_session"] == 1
    (resumed,) = recorded["_run"]["resumes"]
    assert (resumed["frame"], resumed["session_frames"], resumed["max_frame"]) == (300, [300], 500)
    assert resumed["sets"] == {"env.max_frame": "500"} and re.fullmatch(r"\d{4}-\d\d-\d\dT[\d:]{8}", resumed["time"])
    code, out, _ = cli(capsys, "run", path, "s", "train@latest")  # the recorded 500, not the file's 300
    assert code == 0 and "reached its 500 frames" in out


def test_resume_with_the_spec_file_as_it_is_now(tmp_path, capsys):
    path = write_spec(tmp_path, GOOD)
    assert cli(capsys, "run", path, "s", "train")[0] == 0
    spec = json.loads(json.dumps(GOOD))
    spec["env"]["max_frame"] = 400
    write_spec(tmp_path, spec)
    code, _, _ = cli(capsys, "run", path, "s", "train@latest", "--use-spec-file")
    run = next((tmp_path / "data").iterdir())
    assert code == 0 and json.loads((run / "s_t0_trial_metrics_scalar.json").read_text())["frame"] == 400
    code, _, err = cli(capsys, "run", path, "s", "train@latest", "--set", "env=CartPole-v0")
    assert code == 2 and "--set env: the recorded spec has its ${...} filled already" in err


def test_enjoy_and_eval_at_latest_or_a_run_folder(tmp_path, capsys):
    path = write_spec(tmp_path, GOOD)
    assert cli(capsys, "run", path, "s", "train")[0] == 0
    run = next((tmp_path / "data").iterdir())
    code, out, _ = cli(capsys, "run", path, "s", "enjoy@latest", "--episodes", "2")
    assert code == 0 and "s_t0_s0: playing the best checkpoint greedily" in out and out.count(" episode ") == 2
    code, out, _ = cli(capsys, "run", path, "s", f"eval@{run}", "--episodes", "3", "--stochastic")
    assert code == 0 and "played stochastically (its action policy 'default')" in out
    metrics = json.loads((run / "info" / "s_t0_s0_eval_metrics.json").read_text())
    assert metrics["episodes"] == 3 and metrics["greedy"] is False
