"""`${var}` templating and the book's spec_params fan-out."""

from __future__ import annotations

import pytest

from slm_lab.lib.error import SpecError
from slm_lab.spec.template import fill_templates, parse_set_value, spec_params_sets


@pytest.mark.parametrize("text, value", [
    ("4", 4), ("-2", -2), ("1e-3", 0.001), ("0.5", 0.5), (".5", 0.5), ("3E2", 300.0),
    ("true", True), ("False", False), ("null", None), ("CartPole-v1", "CartPole-v1"), ("1e", "1e"),
])
def test_parse_set_value(text, value):
    assert parse_set_value(text) == value and type(parse_set_value(text)) is type(value)


def test_fill_typed_and_in_strings():
    raw = {"env": [{"name": "${env}", "max_frame": "${frames}"}], "meta": {"tag": "run_${env}_${frames}"}}
    filled = fill_templates(raw, {"env": "CartPole-v1", "frames": "1e4"})
    assert filled["env"][0] == {"name": "CartPole-v1", "max_frame": 10000.0}
    assert filled["meta"]["tag"] == "run_CartPole-v1_1e4"


def test_fill_leaves_input_unchanged():
    raw = {"env": {"name": "${env}"}}
    fill_templates(raw, {"env": "CartPole-v1"})
    assert raw == {"env": {"name": "${env}"}}


def test_unfilled_var_names_key_path_and_set():
    with pytest.raises(SpecError, match=r"key 'env\[0\]\.name'.*--set env=VALUE") as info:
        fill_templates({"env": [{"name": "${env}"}]})
    assert info.value.key_path == "env[0].name"


def test_unfilled_var_lists_spec_params_values():
    raw = {"env": [{"name": "${env}"}], "spec_params": {"env": ["PongNoFrameskip-v4", "QbertNoFrameskip-v4"]}}
    with pytest.raises(SpecError, match="PongNoFrameskip-v4, QbertNoFrameskip-v4"):
        fill_templates(raw)


def test_fill_drops_spec_params():
    raw = {"env": {"name": "${env}"}, "spec_params": {"env": ["A-v0"]}}
    assert fill_templates(raw, {"env": "A-v0"}) == {"env": {"name": "A-v0"}}


def test_spec_params_sets_product():
    raw = {"env": [{"name": "${env}", "num_envs": "${n}"}], "spec_params": {"env": ["A-v0", "B-v0"], "n": [1, 8]}}
    assert spec_params_sets(raw) == [{"env": "A-v0", "n": "1"}, {"env": "A-v0", "n": "8"},
                                     {"env": "B-v0", "n": "1"}, {"env": "B-v0", "n": "8"}]
    # a variable --set fills already is not fanned out
    assert spec_params_sets(raw, given=["env"]) == [{"n": "1"}, {"n": "8"}]


def test_spec_params_sets_without_spec_params_is_one_run():
    assert spec_params_sets({"env": {"name": "A-v0"}}) == [{}]
    assert spec_params_sets({"spec_params": {"env": ["A-v0"]}}, given=["env"]) == [{}]


@pytest.mark.parametrize("values", ["A-v0", [], [["A-v0"]]])
def test_bad_spec_params_is_error(values):
    with pytest.raises(SpecError, match="non-empty list of plain values") as err:
        spec_params_sets({"spec_params": {"env": values}})
    assert err.value.key_path == "spec_params.env"


def test_split_sets_vars_and_dotted_overrides():
    from slm_lab.spec.template import split_sets

    assert split_sets({"env": "CartPole-v1", "env.max_frame": "500"}) == (
        {"env": "CartPole-v1"}, {"env.max_frame": "500"})
    assert split_sets(None) == ({}, {})


def test_apply_overrides_sets_typed_values_along_paths():
    from slm_lab.spec.template import apply_overrides

    spec = {"env": {"name": "CartPole-v1", "max_frame": 100000}, "agent": {"net": {"lr_scheduler_spec": None}}}
    out = apply_overrides(spec, {"env.max_frame": "500", "agent.net.lr_scheduler_spec.name": "LinearToZero",
                                 "meta.max_session": "1"})
    assert out["env"] == {"name": "CartPole-v1", "max_frame": 500}
    assert out["agent"]["net"]["lr_scheduler_spec"] == {"name": "LinearToZero"}
    assert out["meta"] == {"max_session": 1} and spec["env"]["max_frame"] == 100000
    with pytest.raises(SpecError, match="'env.name' is 'CartPole-v1', not a section"):
        apply_overrides(spec, {"env.name.x": "1"})
    with pytest.raises(SpecError, match="dotted key path"):
        apply_overrides(spec, {"env.": "1"})


def test_load_spec_with_overrides_in_both_generations():
    from slm_lab.spec.validate import load_spec

    sets = {"env.max_frame": "300", "meta.max_session": "1", "agent.algorithm.gamma": "0.9"}
    lab = load_spec("benchmark/reinforce/reinforce_cartpole.json", "reinforce_cartpole", sets)
    assert (lab.env.max_frame, lab.meta.max_session, lab.agent.algorithm.gamma) == (300, 1, 0.9)
    import pathlib

    book = pathlib.Path(__file__).resolve().parents[3] / "shared/specs/book/benchmark/reinforce/reinforce_cartpole.json"
    if book.exists():  # the book's list sections take the same canonical paths
        spec = load_spec(str(book), "reinforce_cartpole", sets)
        assert (spec.env.max_frame, spec.meta.max_session, spec.agent.algorithm.gamma) == (300, 1, 0.9)
    with pytest.raises(SpecError, match=r"key 'env.max_fram'.*did you mean 'max_frame'"):
        load_spec("benchmark/reinforce/reinforce_cartpole.json", "reinforce_cartpole", {"env.max_fram": "3"})
    with pytest.raises(SpecError, match="env.max_frame"):
        load_spec("benchmark/reinforce/reinforce_cartpole.json", "reinforce_cartpole", {"env.max_frame": "many"})
