"""The typed canonical Spec: component specs by class, precise errors, load_spec end to end."""

from __future__ import annotations

import json

import pytest

from slm_lab.lib.error import SpecError
from slm_lab.spec.validate import Spec, load_spec, load_spec_dict, spec_to_dict
from slm_lab.spec.validate import AgentSpec

from test.spec.conftest import FakeAlgorithmSpec, FakeNetSpec

pytestmark = pytest.mark.usefixtures("fake_registries")


def canonical(**over) -> dict:
    spec = {"name": "s",
            "agent": {"name": "Reinforce", "algorithm": {"name": "Reinforce", "gamma": 0.9},
                      "memory": {"name": "OnPolicyReplay"},
                      "net": {"type": "MLPNet", "hid_layers": [64]}},
            "env": {"name": "CartPole-v0", "max_frame": 1000},
            "meta": {"max_session": 1, "eval_frequency": 100}}
    return {**spec, **over}


def with_agent(**over) -> dict:
    spec = canonical()
    spec["agent"].update(over)
    return spec


def error_of(d: dict) -> SpecError:
    with pytest.raises(SpecError) as info:
        load_spec_dict(d)
    return info.value


def test_components_validated_by_their_class_spec():
    spec = load_spec_dict(canonical())
    assert isinstance(spec, Spec) and isinstance(spec.agent, AgentSpec)
    assert isinstance(spec.agent.algorithm, FakeAlgorithmSpec) and spec.agent.algorithm.gamma == 0.9
    assert isinstance(spec.agent.net, FakeNetSpec) and spec.agent.critic_net is None


def test_spec_dict_round_trip_is_json():
    spec = load_spec_dict(canonical())
    d = spec_to_dict(spec)
    assert json.loads(json.dumps(d)) == d
    assert d["agent"]["algorithm"]["center_return"] is False  # subclass fields serialised
    assert load_spec_dict(d) == spec


def test_empty_net_is_none_for_random():
    spec = load_spec_dict(with_agent(name="Random", algorithm={"name": "Random"}, net={}))
    assert spec.agent.net is None


def test_algorithm_with_nets_needs_a_net():
    err = error_of(with_agent(net={}))
    assert "algorithm 'Reinforce' needs a net" in str(err)


def test_net_without_type_is_error():
    err = error_of(with_agent(net={"hid_layers": [64]}))
    assert err.key_path == "agent.net" and "missing required key 'type'" in str(err)


def test_unknown_key_did_you_mean():
    spec = canonical()
    spec["agent"]["algorithm"]["gamme"] = 0.9
    err = error_of(spec)
    assert err.key_path == "agent.algorithm.gamme"
    assert "unknown key 'gamme' (did you mean 'gamma'?)" in str(err)


def test_unknown_env_key_did_you_mean():
    spec = canonical()
    spec["env"]["num_env"] = 4
    assert "unknown key 'num_env' (did you mean 'num_envs'?)" in str(error_of(spec))


def test_wrong_type_names_path_and_expectation():
    spec = canonical()
    spec["agent"]["net"]["hid_layers"] = ["abc"]
    err = error_of(spec)
    assert err.key_path == "agent.net.hid_layers[0]"
    assert "expected an integer, got 'abc'" in str(err)


def test_union_type_error_is_one_message():
    spec = canonical()
    spec["env"]["reward_scale"] = "sgn"
    err = error_of(spec)
    assert err.key_path == "env.reward_scale"
    assert "expected a number or 'sign', got 'sgn'" in str(err) and "more" not in str(err)


def test_literal_error_did_you_mean():
    spec = canonical()
    spec["meta"]["distributed"] = "share"
    assert "did you mean 'shared'" in str(error_of(spec))


def test_nested_schedule_error_path():
    spec = canonical()
    spec["agent"]["algorithm"]["explore_var_spec"] = {"name": "linear_decay", "start_val": "x"}
    err = error_of(spec)
    assert err.key_path == "agent.algorithm.explore_var_spec.start_val"
    assert "expected a number" in str(err)


def test_missing_required_key():
    spec = canonical()
    del spec["env"]["max_frame"]
    err = error_of(spec)
    assert err.key_path == "env.max_frame" and "missing required key 'max_frame'" in str(err)


def test_bound_error():
    spec = canonical()
    spec["env"]["num_envs"] = 0
    assert "expected a value >= 1, got 0" in str(error_of(spec))


def test_all_problems_collected():
    spec = canonical()
    spec["agent"]["algorithm"]["gamme"] = 0.9
    spec["env"]["max_frame"] = "lots"
    message = str(error_of(spec))
    assert "gamme" in message and "key 'env.max_frame'" in message and "1 more" in message


def test_planned_and_unknown_component_names():
    planned = error_of(with_agent(algorithm={"name": "DQN"}))
    assert "algorithm 'DQN' is not implemented yet (implemented: Random, Reinforce)" in str(planned)
    unknown = error_of(with_agent(memory={"name": "OnPolicyReplayy"}))
    assert "unknown memory 'OnPolicyReplayy' (did you mean 'OnPolicyReplay'?)" in str(unknown)
    net = error_of(with_agent(net={"type": "ConvNet"}))
    assert "net 'ConvNet' is not implemented yet (implemented: MLPNet)" in str(net)


def write(tmp_path, name: str, data: dict) -> str:
    path = tmp_path / name
    path.write_text(json.dumps(data))
    return str(path)


def book_spec() -> dict:
    spec = canonical()
    del spec["name"]
    spec.update(agent=[spec["agent"]], env=[{"name": "${env}", "max_frame": "${frames}"}],
                body={"product": "outer", "num": 1}, spec_params={"env": ["CartPole-v0", "Pendulum-v0"]},
                search={"agent": [{"algorithm": {"gamma__uniform": [0.9, 0.99]}}]})
    return spec


def test_load_spec_end_to_end(tmp_path):
    file = write(tmp_path, "b.json", {"s": book_spec()})
    spec = load_spec(file, "s", {"env": "Pendulum-v0", "frames": "1e3"})
    assert spec.env.name == "Pendulum-v1" and spec.env.max_frame == 1000
    assert spec.search == {"agent.algorithm.gamma__uniform": [0.9, 0.99]}
    assert spec.spec_file == str((tmp_path / "b.json").resolve()) and spec.name == "s"


def test_load_spec_error_names_file_spec_and_key(tmp_path):
    raw = book_spec()
    raw["meta"]["max_sesion"] = 2
    file = write(tmp_path, "b.json", {"s": raw})
    with pytest.raises(SpecError) as info:
        load_spec(file, "s", {"env": "CartPole-v0", "frames": "100"})
    err = info.value
    assert (err.file, err.spec_name, err.key_path) == (file, "s", "meta.max_sesion")
    assert str(err).startswith(f"{file}: spec 's': key 'meta.max_sesion': unknown key 'max_sesion'")


def test_load_spec_unfilled_var_lists_spec_params(tmp_path):
    file = write(tmp_path, "b.json", {"s": book_spec()})
    with pytest.raises(SpecError, match=r"--set env=VALUE.*CartPole-v0, Pendulum-v0") as info:
        load_spec(file, "s", {"frames": "100"})
    assert info.value.file == file


def test_load_spec_unknown_env(tmp_path):
    file = write(tmp_path, "b.json", {"s": book_spec()})
    with pytest.raises(SpecError, match="unknown env id 'CartPol-v0'") as info:
        load_spec(file, "s", {"env": "CartPol-v0", "frames": "100"})
    assert info.value.spec_name == "s"


def test_load_spec_unknown_name(tmp_path):
    file = write(tmp_path, "b.json", {"s": book_spec()})
    with pytest.raises(SpecError, match="no spec named 't'"):
        load_spec(file, "t")


def test_search_path_must_exist_with_did_you_mean():
    err = error_of(canonical(search={"agent.algorithm.gamme__choice": [0.9]}))
    assert err.key_path == "search.agent.algorithm.gamme__choice"
    assert "'gamme' is not in agent.algorithm (did you mean 'gamma'?)" in str(err)


def test_search_section_must_be_searchable():
    err = error_of(canonical(search={"agnet.algorithm.gamma__choice": [0.9]}))
    assert "'agnet' is not in the spec (did you mean 'agent'?)" in str(err)


def test_search_path_may_name_a_defaulted_key():
    search = {"agent.algorithm.training_frequency__choice": [1, 2],
              "agent.algorithm.explore_var_spec.start_val__uniform": [0.1, 1.0],
              "agent.net.optim_spec.lr__loguniform": [1e-4, 1e-2]}
    spec = canonical(search=search)
    spec["agent"]["net"]["optim_spec"] = {"name": "Adam", "lr": 0.01}
    assert load_spec_dict(spec).search == search


def test_search_path_into_a_dict_value_is_checked():
    spec = canonical(search={"agent.net.optim_spec.lrr__choice": [0.1]})
    spec["agent"]["net"]["optim_spec"] = {"name": "Adam", "lr": 0.01}
    assert "did you mean 'lr'" in str(error_of(spec))
