"""Legacy keys the original lab never read: warned about once and dropped; other unknown keys still fail."""

from __future__ import annotations

import json
import logging

import pytest

from slm_lab.lib.error import SpecError
from slm_lab.spec.validate import load_spec, load_spec_dict
from slm_lab.spec.legacy import drop_legacy_search

pytestmark = pytest.mark.usefixtures("fake_registries")


def canonical(name: str, **algorithm) -> dict:
    return {"name": name,
            "agent": {"name": "Reinforce", "algorithm": {"name": "Reinforce", **algorithm},
                      "memory": {"name": "OnPolicyReplay"}, "net": {"type": "MLPNet"}},
            "env": {"name": "CartPole-v0", "max_frame": 1000},
            "meta": {"max_session": 1}}


@pytest.fixture
def warnings(caplog):
    logger = logging.getLogger("slm_lab")
    logger.addHandler(caplog.handler)
    with caplog.at_level(logging.WARNING, logger="slm_lab"):
        yield caplog
    logger.removeHandler(caplog.handler)


def ignored_lines(caplog) -> list[str]:
    return [r.getMessage() for r in caplog.records if "ignored, as the original lab did" in r.getMessage()]


def test_legacy_algorithm_key_warns_once_and_loads(warnings):
    d = canonical("legacy_algo", gamma=0.9, normalize_state=True)
    spec = load_spec_dict(d)
    load_spec_dict(d)  # a second load of the same spec stays quiet
    assert spec.agent.algorithm.gamma == 0.9 and not hasattr(spec.agent.algorithm, "normalize_state")
    assert ignored_lines(warnings) == [
        "spec 'legacy_algo': key 'agent.algorithm.normalize_state' ignored, as the original lab did "
        "(the env section's key, never read by an algorithm)"]
    assert "normalize_state" in d["agent"]["algorithm"]  # the caller's dict is left as it was


def test_legacy_meta_key_loads():
    d = canonical("legacy_meta")
    d["meta"]["num_gpus"] = 1
    assert load_spec_dict(d).meta.max_session == 1


def test_misspelt_key_beside_a_legacy_key_still_errors():
    d = canonical("legacy_typo", gama=0.9, normalize_state=True)
    with pytest.raises(SpecError) as info:
        load_spec_dict(d)
    assert info.value.key_path == "agent.algorithm.gama"
    assert "unknown key 'gama' (did you mean 'gamma'?)" in str(info.value)


def test_misspelt_legacy_key_is_not_legacy():
    d = canonical("legacy_typo2")
    d["meta"]["num_gpu"] = 1
    with pytest.raises(SpecError, match="key 'meta.num_gpu': unknown key 'num_gpu'"):
        load_spec_dict(d)


def test_legacy_search_path_warns_and_is_dropped(warnings):
    d = canonical("legacy_search")
    d["search"] = {"agent.algorithm.clip_eps__uniform": [0.1, 0.3], "agent.algorithm.gamma__uniform": [0.9, 0.99]}
    spec = load_spec_dict(d)
    assert spec.search == {"agent.algorithm.gamma__uniform": [0.9, 0.99]}
    assert ignored_lines(warnings) == [
        "spec 'legacy_search': key 'search.agent.algorithm.clip_eps__uniform' ignored, as the original "
        "lab did (PPO reads clip_eps_spec)"]


def test_misspelt_search_path_still_errors():
    d = canonical("legacy_search_typo")
    d["search"] = {"agent.algorithm.gama__uniform": [0.9, 0.99]}
    with pytest.raises(SpecError, match="searched key 'gama' is not in agent.algorithm .did you mean 'gamma'"):
        load_spec_dict(d)


def test_pseudo_search_suffix_dropped_from_book_nesting():
    search = {"agent": [{"algorithm": {"training_batch_iter_choice": [4, 8], "gamma__choice": [0.9]},
                         "memory": {"max_size_choice": [10, 100]}}]}
    assert drop_legacy_search(search, None, None) == {
        "agent": [{"algorithm": {"gamma__choice": [0.9]}, "memory": {}}]}


def test_pseudo_search_suffix_loads_end_to_end(tmp_path, warnings):
    raw = canonical("legacy_pseudo")
    del raw["name"]
    raw["search"] = {"agent": {"algorithm": {"training_batch_iter_choice": [4, 6, 8, 10]}}}
    path = tmp_path / "s.json"
    path.write_text(json.dumps({"legacy_pseudo": raw}))
    spec = load_spec(str(path), "legacy_pseudo")
    assert spec.search == {}
    assert ignored_lines(warnings) == [
        f"{path.resolve()}: spec 'legacy_pseudo': key 'search.agent.algorithm.training_batch_iter_choice' "
        "ignored, as the original lab did (one underscore is no search type; '__choice' is)"]


def test_other_search_key_without_type_still_errors(tmp_path):
    raw = canonical("legacy_pseudo_other")
    del raw["name"]
    raw["search"] = {"agent": {"algorithm": {"gamma_choice": [0.9, 0.99]}}}
    path = tmp_path / "s.json"
    path.write_text(json.dumps({"s": raw}))
    with pytest.raises(SpecError, match="key 'agent.algorithm.gamma_choice': expected a mapping of search keys"):
        load_spec(str(path), "s")
