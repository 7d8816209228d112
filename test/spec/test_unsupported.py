"""Specs that cannot run here: one line naming the reason, exit code 2, no run folder; and
env keyword arguments the env does not take, told the same way."""

import json

import pytest

from slm_lab.spec.unsupported import REASONS, UnsupportedSpecError, env_reason
from test.test_cli import GOOD, run_cli, write


def _spec_file(tmp_path, **env) -> str:
    spec = json.loads(json.dumps(GOOD))
    spec["env"].update(env)
    return write(tmp_path, "s.json", json.dumps({"s": spec}))


@pytest.mark.parametrize("env, expected", [
    ({"name": "Unity3DBall-v0"}, "key 'env.name': cannot run here (unity): env 'Unity3DBall-v0': "),
    ({"name": "LunarLander-v3", "continous": True}, "key 'env.continous': unknown key 'continous' "
                                                    "(did you mean 'continuous'?)"),
])
def test_cli_one_line_exit_2_and_no_run_folder(tmp_path, env, expected):
    path = _spec_file(tmp_path, **env)
    result = run_cli(path, "s", "dev", cwd=tmp_path)
    assert result.returncode == 2, result.stderr
    lines = [line for line in result.stderr.splitlines() if "slm-lab: error" in line or "Error" in line]
    assert len(lines) == 1 and expected in lines[0] and path in lines[0], result.stderr
    assert "Traceback" not in result.stderr and not (tmp_path / "data").exists()


def test_every_reason_says_why_and_what_instead():
    for code, reason in REASONS.items():
        assert reason.why and reason.instead and "|" not in reason.why + reason.instead, code
    err = UnsupportedSpecError("multi_env", "2 envs", "env")
    assert err.reason == "multi_env" and err.key_path == "env"
    assert str(err) == f"key 'env': cannot run here (multi_env): 2 envs: {REASONS['multi_env'].why}; " \
                       f"instead use {REASONS['multi_env'].instead}"


def test_located_error_keeps_its_class_and_reason():
    err = UnsupportedSpecError("unity", "env 'UnityWalker-v0'", "env.name").located("f.json", "s")
    assert isinstance(err, UnsupportedSpecError) and err.reason == "unity"
    assert str(err).startswith("f.json: spec 's': key 'env.name': cannot run here (unity)")


def test_registered_or_unknown_ids_have_no_reason():
    assert env_reason("CartPole-v1") is None and env_reason("CartPol-v1") is None
