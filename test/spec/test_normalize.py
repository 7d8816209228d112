"""Book (v4) and v5 specs → one canonical dict; search keys flattened and checked."""

from __future__ import annotations

import pytest

from slm_lab.lib.error import SpecError
from slm_lab.spec.normalize import flatten_search, normalize_spec
from slm_lab.spec.unsupported import UnsupportedSpecError

AGENT = {"name": "Reinforce", "algorithm": {"name": "Reinforce", "gamma": 0.99},
         "memory": {"name": "OnPolicyReplay"},
         "net": {"type": "MLPNet", "hid_layers": [64], "optim_spec": {"name": "Adam", "lr": 0.01}}}
ENV = {"name": "CartPole-v0", "max_t": None, "max_frame": 1000}
META = {"distributed": False, "eval_frequency": 100, "max_session": 1, "max_trial": 1}


def v4_spec(**over) -> dict:
    spec = {"agent": [dict(AGENT)], "env": [dict(ENV)], "body": {"product": "outer", "num": 1},
            "meta": dict(META),
            "search": {"agent": [{"algorithm": {"gamma__grid_search": [0.9, 0.99]},
                                  "net": {"optim_spec": {"lr__loguniform": [1e-4, 1e-2]}}}]}}
    return {**spec, **over}


def v5_spec(**over) -> dict:
    spec = {"agent": dict(AGENT), "env": dict(ENV), "meta": dict(META),
            "search": {"agent.algorithm.gamma__grid_search": [0.9, 0.99],
                       "agent.net.optim_spec.lr__loguniform": [1e-4, 1e-2]}}
    return {**spec, **over}


def test_v4_and_v5_give_the_same_canonical_dict():
    assert normalize_spec(v4_spec(), "s") == normalize_spec(v5_spec(), "s")
    canonical = normalize_spec(v5_spec(), "s")
    assert set(canonical) == {"name", "agent", "env", "meta", "search"}
    assert canonical["name"] == "s" and canonical["agent"] == AGENT


def test_spec_params_and_body_are_dropped():
    canonical = normalize_spec(v4_spec(spec_params={"env": ["CartPole-v0"]}), "s")
    assert "spec_params" not in canonical and "body" not in canonical


def test_no_search_gives_empty_search():
    assert normalize_spec(v5_spec(search=None), "s")["search"] == {}


def test_flatten_nested_search():
    nested = {"agent": [{"algorithm": {"gamma__uniform": [0.5, 1.0], "training_iter__randint": [1, 10]},
                         "net": {"optim_spec": {"lr__choice": [0.1, 0.01]}}}],
              "env": [{"num_envs__grid_search": [1, 4]}]}
    assert flatten_search(nested) == {"agent.algorithm.gamma__uniform": [0.5, 1.0],
                                      "agent.algorithm.training_iter__randint": [1, 10],
                                      "agent.net.optim_spec.lr__choice": [0.1, 0.01],
                                      "env.num_envs__grid_search": [1, 4]}


def test_search_key_without_suffix_is_error():
    with pytest.raises(SpecError, match="needs a '__<type>' suffix"):
        flatten_search({"agent": [{"algorithm": {"gamma": 0.9}}]})


@pytest.mark.parametrize("section", ["agent", "env"])
def test_multi_agent_or_env_cannot_run_here(section):
    spec = v4_spec(**{section: [v4_spec()[section][0]] * 2})
    with pytest.raises(UnsupportedSpecError, match=f"cannot run here \\(multi_{section}\\): 2 {section}s") as info:
        normalize_spec(spec, "s")
    assert info.value.reason == f"multi_{section}" and info.value.key_path == section


def test_body_num_above_one_cannot_run_here():
    with pytest.raises(UnsupportedSpecError, match="multi_body") as info:
        normalize_spec(v4_spec(body={"product": "outer", "num": 2}), "s")
    assert info.value.key_path == "body.num"


def test_agent_list_is_checked_before_body():
    spec = v4_spec(agent=[v4_spec()["agent"][0]] * 2, body={"product": "outer", "num": 2})
    with pytest.raises(UnsupportedSpecError) as info:
        normalize_spec(spec, "s")
    assert info.value.reason == "multi_agent"


def test_class_the_original_never_had_cannot_run_here():
    spec = v5_spec(agent={**AGENT, "algorithm": {"name": "HydraDQN"}})
    with pytest.raises(UnsupportedSpecError) as info:
        normalize_spec(spec, "s")
    assert (info.value.reason, info.value.key_path) == ("not_in_original", "agent.algorithm.name")


def test_an_action_pdtype_the_original_never_had_cannot_run_here():
    # v5's ppo_playground_humanoid names Brax's NormalTanh, which v5's code never implemented
    spec = v5_spec(agent={**AGENT, "algorithm": {"name": "PPO", "action_pdtype": "NormalTanh"}})
    with pytest.raises(UnsupportedSpecError, match="action_pdtype 'NormalTanh'.*Normal for NormalTanh") as info:
        normalize_spec(spec, "s")
    assert (info.value.reason, info.value.key_path) == ("not_in_original", "agent.algorithm.action_pdtype")


def test_body_unknown_key_is_error():
    with pytest.raises(SpecError, match="unknown key 'nun'.*did you mean 'num'"):
        normalize_spec(v4_spec(body={"product": "outer", "nun": 1}), "s")


def test_bad_search_suffix_lists_allowed():
    with pytest.raises(SpecError, match="unknown search type 'grid'.*allowed: grid_search, choice"):
        normalize_spec(v5_spec(search={"agent.algorithm.gamma__grid": [0.9]}), "s")


@pytest.mark.parametrize("key, value", [
    ("agent.algorithm.gamma__uniform", [0.9]), ("agent.algorithm.gamma__quniform", [0.1, 0.9]),
    ("agent.algorithm.gamma__choice", []), ("agent.algorithm.gamma__grid_search", 0.9),
    ("agent.algorithm.gamma__uniform", ["a", "b"]),
])
def test_bad_search_values_are_errors(key, value):
    with pytest.raises(SpecError, match="expected"):
        normalize_spec(v5_spec(search={key: value}), "s")


def test_all_search_types_accepted():
    search = {"agent.algorithm.gamma__grid_search": [0.9], "agent.algorithm.gamma__choice": [0.9],
              "agent.algorithm.gamma__uniform": [0.9, 1], "agent.algorithm.gamma__loguniform": [0.9, 1],
              "agent.algorithm.gamma__quniform": [0.9, 1, 0.01], "env.max_frame__randint": [1, 9],
              "env.max_frame__qrandint": [1, 9, 2], "agent.algorithm.gamma__normal": [0.9, 0.01],
              "agent.algorithm.gamma__randn": []}
    assert normalize_spec(v5_spec(search=search), "s")["search"] == search


def test_book_num_gpus_is_what_a_search_trial_asks_for():
    # the book asked Ray for num_gpus per session when the net used a GPU (capped to the machine's)
    net = {**AGENT["net"], "gpu": True}
    spec = normalize_spec(v4_spec(agent=[{**AGENT, "net": net}], meta={**META, "max_session": 4, "num_gpus": 1}), "s")
    assert spec["meta"]["search_resources"] == {"cpu": 4, "gpu": 4} and "num_gpus" not in spec["meta"]
    spec = normalize_spec(v4_spec(meta={**META, "num_gpus": 1}), "s")  # a CPU net asks for none
    assert "search_resources" not in spec["meta"] and "num_gpus" not in spec["meta"]
