"""Reading spec files: trailing commas, YAML anchors, syntax errors with line numbers, paths, names."""

from __future__ import annotations

import json

import pytest

from slm_lab.lib.error import SpecError
from slm_lab.spec.loader import (SPEC_DIR, read_spec_file, resolve_spec_path, select_spec,
                                 strip_trailing_commas)


def test_strip_trailing_commas_outside_strings_only():
    text = '{"a": [1, 2,], "b": "x,]", "c": {"d": 1,\n},}'
    assert json.loads(strip_trailing_commas(text)) == {"a": [1, 2], "b": "x,]", "c": {"d": 1}}


def test_strip_trailing_commas_keeps_escaped_quotes():
    assert json.loads(strip_trailing_commas(r'{"a": "q\",}",}')) == {"a": 'q",}'}


def test_read_json_with_trailing_commas(tmp_path):
    path = tmp_path / "s.json"
    path.write_text('{"s": {"env": [{"name": "CartPole-v0", "max_frame": 10,}],},}')
    assert read_spec_file(path) == {"s": {"env": [{"name": "CartPole-v0", "max_frame": 10}]}}


def test_read_yaml_anchors_and_drop_anchor_holders(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text("_meta: &meta\n  max_session: 4\n  eval_frequency: 100\n"
                    "a:\n  meta: *meta\nb:\n  meta:\n    <<: *meta\n    eval_frequency: 5\n")
    specs = read_spec_file(path)
    assert set(specs) == {"a", "b"}
    assert specs["a"]["meta"] == {"max_session": 4, "eval_frequency": 100}
    assert specs["b"]["meta"] == {"max_session": 4, "eval_frequency": 5}


def test_malformed_json_names_file_and_line(tmp_path):
    path = tmp_path / "bad.json"
    path.write_text('{\n  "s": {\n    "a": 1\n    "b": 2\n  }\n}\n')
    with pytest.raises(SpecError, match=r"bad\.json.*line 4, column 5"):
        read_spec_file(path)


def test_malformed_json_line_is_true_after_comma_stripping(tmp_path):
    path = tmp_path / "bad.json"
    path.write_text('{\n  "s": {"a": [1,],},\n  "t": {"a": 1} x\n}\n')
    with pytest.raises(SpecError, match=r"line 3, column 17"):
        read_spec_file(path)


def test_malformed_yaml_names_file_and_line(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("s:\n  a: 1\n  b: [1, 2\n  c: 3\n")
    with pytest.raises(SpecError, match=r"bad\.yaml.*line \d+, column \d+") as info:
        read_spec_file(path)
    assert info.value.file == str(path)


def test_non_mapping_file_is_error(tmp_path):
    path = tmp_path / "list.json"
    path.write_text("[1, 2]")
    with pytest.raises(SpecError, match="must map spec names"):
        read_spec_file(path)


def test_resolve_absolute_cwd_and_package_relative(tmp_path, monkeypatch):
    path = tmp_path / "x.json"
    path.write_text("{}")
    assert resolve_spec_path(str(path)) == path.resolve()
    monkeypatch.chdir(tmp_path)
    assert resolve_spec_path("x.json") == path.resolve()
    assert resolve_spec_path("loader.py") == (SPEC_DIR / "loader.py").resolve()


def test_resolve_missing_file_is_error(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SpecError, match="spec file not found"):
        resolve_spec_path("nope/missing.json")


def test_unknown_spec_name_lists_names_with_did_you_mean():
    specs = {"dqn_cartpole": {}, "ppo_cartpole": {}}
    with pytest.raises(SpecError, match=r"'dqn_cartpol'.*did you mean 'dqn_cartpole'.*"
                                        r"available: dqn_cartpole, ppo_cartpole"):
        select_spec(specs, "dqn_cartpol", "f.json")


@pytest.mark.parametrize("text", ['{"s": {\n  "agent": {,\n}}', '{"a": [1,,]}', '{"a": [,]}'])
def test_stray_comma_is_not_a_trailing_comma(tmp_path, text):
    path = tmp_path / "bad.json"
    path.write_text(text)
    line = text[:text.index(",")].count("\n") + 1
    with pytest.raises(SpecError, match=f"line {line}, column"):
        read_spec_file(path)
