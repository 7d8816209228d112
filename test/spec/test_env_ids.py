"""Old Gym env ids → gymnasium 1.4 ids."""

from __future__ import annotations

import logging

import pytest

from slm_lab.lib.error import SpecError
from slm_lab.spec import env_ids
from slm_lab.spec.env_ids import map_env_id, map_spec_env_ids, registered_env_ids
from slm_lab.spec.unsupported import UnsupportedSpecError


@pytest.mark.parametrize("old, new", [
    ("CartPole-v0", "CartPole-v0"), ("CartPole-v1", "CartPole-v1"), ("Pendulum-v0", "Pendulum-v1"),
    ("LunarLander-v2", "LunarLander-v3"), ("LunarLanderContinuous-v2", "LunarLanderContinuous-v3"),
    ("BipedalWalker-v2", "BipedalWalker-v3"), ("BipedalWalker-v3", "BipedalWalker-v3"),
    ("BipedalWalkerHardcore-v2", "BipedalWalkerHardcore-v3"), ("CarRacing-v0", "CarRacing-v3"),
    ("MountainCar-v0", "MountainCar-v0"), ("Acrobot-v1", "Acrobot-v1"),
    ("PongNoFrameskip-v4", "PongNoFrameskip-v4"), ("BreakoutNoFrameskip-v4", "BreakoutNoFrameskip-v4"),
    ("HalfCheetah-v2", "HalfCheetah-v5"), ("HalfCheetah-v3", "HalfCheetah-v5"), ("Hopper-v2", "Hopper-v5"),
    ("Walker2d-v2", "Walker2d-v5"), ("Ant-v2", "Ant-v5"), ("Humanoid-v2", "Humanoid-v5"),
    ("InvertedPendulum-v2", "InvertedPendulum-v5"), ("Hopper-v5", "Hopper-v5"),
])
def test_map_env_id(old, new):
    assert map_env_id(old) == new


@pytest.mark.parametrize("old, new", [
    ("RoboschoolAnt-v1", "Ant-v5"), ("RoboschoolHalfCheetah-v1", "HalfCheetah-v5"),
    ("RoboschoolHopper-v1", "Hopper-v5"), ("RoboschoolWalker2d-v1", "Walker2d-v5"),
    ("RoboschoolHumanoid-v1", "Humanoid-v5"), ("RoboschoolInvertedPendulum-v1", "InvertedPendulum-v5"),
    ("RoboschoolInvertedDoublePendulum-v1", "InvertedDoublePendulum-v5"), ("RoboschoolReacher-v1", "Reacher-v5"),
    ("HalfCheetahBulletEnv-v0", "HalfCheetah-v5"), ("Walker2DBulletEnv-v0", "Walker2d-v5"),
    ("AntBulletEnv-v0", "Ant-v5"),
])
def test_roboschool_and_pybullet_map_to_mujoco_v5(old, new):
    assert map_env_id(old) == new


@pytest.mark.parametrize("env_id, reason", [
    ("RoboschoolHumanoidFlagrun-v1", "no_gymnasium_equivalent"),
    ("RoboschoolHumanoidFlagrunHarder-v1", "no_gymnasium_equivalent"),
    ("RoboschoolAtlasForwardWalk-v1", "no_gymnasium_equivalent"),
    ("RoboschoolInvertedPendulumSwingup-v1", "no_gymnasium_equivalent"),
    ("MinitaurBulletEnv-v0", "no_gymnasium_equivalent"),
    ("Unity3DBall-v0", "unity"), ("UnityCrawlerDynamic-v0", "unity"), ("gridworld", "old_unity_name"),
    ("2DBall", "old_unity_name"), ("vizdoom-v0", "vizdoom"), ("playground/CartpoleBalance", "playground"),
])
def test_ids_that_cannot_exist_here_say_why(env_id, reason, monkeypatch):
    monkeypatch.setattr(env_ids, "playground_tasks", lambda: None)  # the optional extra not installed
    with pytest.raises(UnsupportedSpecError, match=f"cannot run here \\({reason}\\): env '{env_id}': ") as info:
        map_env_id(env_id)
    assert info.value.reason == reason and info.value.key_path == "env.name"


def test_playground_task_names_are_checked_where_the_extra_is_installed(monkeypatch):
    monkeypatch.setattr(env_ids, "playground_tasks", lambda: frozenset({"CartpoleBalance", "CheetahRun"}))
    monkeypatch.setattr(env_ids, "playground_tasks_missing_assets", frozenset)
    assert map_env_id("playground/CartpoleBalance") == "playground/CartpoleBalance"
    with pytest.raises(SpecError, match="unknown MuJoCo Playground task 'CartpoleBalanse'.*CartpoleBalance") as info:
        map_env_id("playground/CartpoleBalanse")
    assert not isinstance(info.value, UnsupportedSpecError) and info.value.key_path == "env.name"


def test_a_playground_task_whose_robot_models_are_not_fetched_says_how_to_fetch_them(monkeypatch):
    monkeypatch.setattr(env_ids, "playground_tasks", lambda: frozenset({"CheetahRun", "Go1Getup"}))
    monkeypatch.setattr(env_ids, "playground_tasks_missing_assets", lambda: frozenset({"Go1Getup"}))
    assert map_env_id("playground/CheetahRun") == "playground/CheetahRun"
    with pytest.raises(UnsupportedSpecError, match="cannot run here \\(playground_assets\\): env 'playground/Go1Getup': "
                       ".*mujoco_menagerie.*ensure_menagerie_exists") as info:
        map_env_id("playground/Go1Getup")
    assert info.value.key_path == "env.name"


def test_unknown_id_is_not_called_unsupported():
    with pytest.raises(SpecError) as info:
        map_env_id("Roboshool-v1")
    assert not isinstance(info.value, UnsupportedSpecError)


def test_all_targets_are_registered():
    assert {"CartPole-v0", "Pendulum-v1", "PongNoFrameskip-v4", "HalfCheetah-v5"} <= registered_env_ids()


def test_mapping_is_logged(caplog):
    logger = logging.getLogger("slm_lab")
    logger.addHandler(caplog.handler)
    try:
        with caplog.at_level(logging.INFO, logger="slm_lab"):
            map_env_id("Pendulum-v0")
    finally:
        logger.removeHandler(caplog.handler)
    assert "env id Pendulum-v0 mapped to Pendulum-v1" in caplog.text


def test_unknown_env_id_did_you_mean():
    with pytest.raises(SpecError, match="unknown env id 'CartPol-v1'.*did you mean 'CartPole-v1'") as info:
        map_env_id("CartPol-v1")
    assert info.value.key_path == "env.name"


def test_entry_point_name_untouched():
    assert map_env_id("my_pkg.envs:MyEnv") == "my_pkg.envs:MyEnv"


def test_map_spec_env_ids_name_and_search():
    spec = {"env": {"name": "LunarLander-v2"}, "search": {"env.name__grid_search": ["Pendulum-v0", "CartPole-v0"]}}
    assert map_spec_env_ids(spec) == {"env": {"name": "LunarLander-v3"},
                                      "search": {"env.name__grid_search": ["Pendulum-v1", "CartPole-v0"]}}
