"""LabError, SpecError and did_you_mean of slm_lab/lib/error.py: exit code, message format, close-match hints."""

import pytest

from slm_lab.lib.error import LabError, SpecError, did_you_mean


def test_lab_error_is_an_exception_with_exit_code_2():
    assert issubclass(LabError, Exception) and LabError.exit_code == 2
    err = LabError("no such file: x.json")
    assert str(err) == "no such file: x.json" and err.exit_code == 2


def test_spec_error_is_a_lab_error():
    with pytest.raises(LabError) as info:  # the CLI catches LabError: a SpecError exits with 2 too
        raise SpecError("expected a number")
    assert isinstance(info.value, SpecError) and info.value.exit_code == 2


def test_spec_error_names_file_spec_and_key_then_what_was_expected():
    err = SpecError("expected a float in (0, 1], got 'high'", file="specs/dqn.json", spec_name="dqn_cartpole",
                    key_path="agent.algorithm.gamma")
    assert str(err) == ("specs/dqn.json: spec 'dqn_cartpole': key 'agent.algorithm.gamma': "
                        "expected a float in (0, 1], got 'high'")
    assert (err.file, err.spec_name, err.key_path) == ("specs/dqn.json", "dqn_cartpole", "agent.algorithm.gamma")
    assert err.detail == "expected a float in (0, 1], got 'high'"  # the bare message, without the location


def test_spec_error_leaves_out_the_parts_not_given():
    assert str(SpecError("bad")) == "bad"
    assert str(SpecError("bad", file="a.yaml")) == "a.yaml: bad"
    assert str(SpecError("bad", spec_name="s")) == "spec 's': bad"
    assert str(SpecError("bad", key_path="env.name")) == "key 'env.name': bad"
    assert str(SpecError("bad", file="a.yaml", key_path="env.name")) == "a.yaml: key 'env.name': bad"
    assert str(SpecError("bad", file="", spec_name="", key_path="")) == "bad"  # empty counts as not given
    assert SpecError("bad").file is None and SpecError("bad").key_path is None


def test_did_you_mean_hints_the_close_match():
    assert did_you_mean("CartPol-v1", ["Pendulum-v1", "CartPole-v1", "Acrobot-v1"]) == " (did you mean 'CartPole-v1'?)"


def test_did_you_mean_picks_the_closest_choice():
    # difflib ratio 2 * matches / total length: 'gama' vs 'gamma' = 2 * 4 / 9 = 0.89, vs 'gammas' = 2 * 4 / 10 = 0.8
    assert did_you_mean("gama", ["gammas", "gamma", "lam"]) == " (did you mean 'gamma'?)"


def test_did_you_mean_cutoff_0_6():
    # 'abc' vs 'abx': 2 * 2 / 6 = 0.67 >= 0.6, a hint; 'ab' vs 'ax': 2 * 1 / 4 = 0.5 < 0.6, none
    assert did_you_mean("abc", ["abx"]) == " (did you mean 'abx'?)"
    assert did_you_mean("ab", ["ax"]) == ""


def test_did_you_mean_empty_when_nothing_is_close():
    assert did_you_mean("zzz", ["CartPole-v1", "Pendulum-v1"]) == ""
    assert did_you_mean("anything", []) == ""


def test_did_you_mean_takes_any_iterable():
    choices = {"max_frame": 1, "num_envs": 2}
    assert did_you_mean("max_fram", choices) == " (did you mean 'max_frame'?)"  # a dict's keys
    assert did_you_mean("num_env", (c for c in choices)) == " (did you mean 'num_envs'?)"  # a one-shot generator
