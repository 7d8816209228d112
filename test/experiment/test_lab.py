import json

import pytest

from slm_lab.experiment import lab, resume
from slm_lab.lib.error import LabError
from slm_lab.spec.validate import load_spec


def test_dev_spec_is_one_small_session():
    spec = load_spec("benchmark/reinforce/reinforce_cartpole.json", "reinforce_cartpole")
    dev = lab.dev_spec(spec)
    assert (dev.meta.max_session, dev.env.max_frame) == (1, lab.DEV_MAX_FRAME)
    assert dev.meta.eval_frequency == 1000 and dev.meta.log_frequency == 1000
    assert spec.meta.max_session == 4  # the loaded spec is left as it was


@pytest.mark.parametrize("mode, message", [("eval", "unknown mode .eval."),
                                           ("trian", "unknown mode 'trian'")])
def test_modes(mode, message):
    with pytest.raises(LabError, match=message):
        lab.run_lab("benchmark/reinforce/reinforce_cartpole.json", "reinforce_cartpole", mode)


def test_search_needs_a_search_section(tmp_path, monkeypatch):
    monkeypatch.setattr(lab, "DATA_DIR", tmp_path / "data")
    spec = {"agent": {"name": "Reinforce", "algorithm": {"name": "Reinforce"}, "memory": {"name": "OnPolicyReplay"},
                      "net": {"type": "MLPNet", "hid_layers": [4]}}, "env": {"name": "CartPole-v1", "max_frame": 100}, "meta": {}}
    (tmp_path / "s.json").write_text(json.dumps({"s": spec}))
    with pytest.raises(LabError, match="no search section"):
        lab.run_lab(str(tmp_path / "s.json"), "s", "search")
    assert not (tmp_path / "data").exists()  # bad input writes nothing


def test_latest_run_dir_matches_the_spec_name_exactly(tmp_path):
    (tmp_path / "a_2026_01_01_000000").mkdir()
    (tmp_path / "a_b_2026_02_01_000000").mkdir()  # another spec whose name starts with a_
    assert resume.find_run_dir("a", "latest", tmp_path).root.name == "a_2026_01_01_000000"
    with pytest.raises(LabError, match="no run of 'c'"):
        resume.find_run_dir("c", "latest", tmp_path)


def test_spec_params_runs_once_per_env(tmp_path, monkeypatch):
    """A book spec with spec_params runs each env in turn (its own run folder), unless --set fills it."""
    monkeypatch.setattr(lab, "DATA_DIR", tmp_path / "data")
    spec = {"agent": [{"name": "Reinforce", "algorithm": {"name": "Reinforce", "training_frequency": 1},
                       "memory": {"name": "OnPolicyReplay"}, "net": {"type": "MLPNet", "hid_layers": [4]}}],
            "env": [{"name": "${env}", "max_frame": 300}], "body": {"product": "outer", "num": 1},
            "meta": {"eval_frequency": 100, "max_session": 1, "max_trial": 1},
            "spec_params": {"env": ["CartPole-v1", "Acrobot-v1"]}}
    (tmp_path / "s.json").write_text(json.dumps({"s": spec}))
    results = lab.run_lab(str(tmp_path / "s.json"), "s", "train")
    assert isinstance(results, list) and len(results) == 2
    runs = sorted((tmp_path / "data").iterdir())
    envs = [json.loads((r / "s_spec.json").read_text())["s"]["env"]["name"] for r in runs]
    assert sorted(envs) == ["Acrobot-v1", "CartPole-v1"]
    single = lab.run_lab(str(tmp_path / "s.json"), "s", "train", {"env": "CartPole-v1"})
    assert isinstance(single, dict) and len(list((tmp_path / "data").iterdir())) == 3


@pytest.fixture
def long_rollout_spec(monkeypatch):
    """PPO on CartPole training on rollouts of 150 steps × 8 envs (1200 frames), with dev's cap
    lowered to 1000 frames (the same case as a 10k cap and a longer rollout, in less time)."""
    monkeypatch.setattr(lab, "DEV_MAX_FRAME", 1000)
    return load_spec("benchmark/ppo/ppo_cartpole.json", "ppo_cartpole", {"agent.algorithm.time_horizon": "150"})


def test_dev_grows_to_the_first_update(long_rollout_spec, caplog):
    spec = long_rollout_spec
    dev = lab.fit_first_update(lab.dev_spec(spec), spec.env.max_frame)
    assert dev.env.max_frame == 150 * 8
    assert "first update is at frame 1200: max_frame 1000 → 1200" in caplog.text


def test_dev_keeps_its_cap_when_the_first_update_fits():
    spec = load_spec("benchmark/ppo/ppo_cartpole.json", "ppo_cartpole")
    assert lab.first_update_frame(spec, 10_000) == 32 * 8  # time_horizon × num_envs
    assert lab.fit_first_update(lab.dev_spec(spec), spec.env.max_frame).env.max_frame == lab.DEV_MAX_FRAME


def test_dev_says_why_it_cannot_grow(long_rollout_spec, caplog, monkeypatch):
    spec = long_rollout_spec
    monkeypatch.setattr(lab, "DEV_PROBE_FRAMES", 1100)
    dev = lab.fit_first_update(lab.dev_spec(spec), spec.env.max_frame)
    assert dev.env.max_frame == 1000
    assert "first update comes after 1100 frames" in caplog.text and "will not train" in caplog.text
