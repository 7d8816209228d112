"""Env keys the lab does not read go to the env as keyword arguments (v5's make_env); names are
checked when the spec loads, values when the env is made. And the book's image_downsize."""

import gymnasium as gym
import numpy as np
import pytest

from slm_lab.env import make_env
from slm_lab.lib.error import LabError, SpecError
from slm_lab.spec.sections import EnvSpec
from test.env.test_base import _env
from test.env.test_wrappers import _fake_atari_env


class AnyKwargs(gym.Env):
    observation_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
    action_space = gym.spaces.Discrete(2)

    def __init__(self, **kwargs):
        self.kwargs = kwargs


def test_env_kwargs_reach_gymnasium_make():
    spec = EnvSpec(name="LunarLander-v3", max_frame=10, continuous=True)
    assert spec.env_kwargs == {"continuous": True}
    env = make_env(spec, seed=0)
    assert not env.is_discrete and env.action_dim == 2  # continuous LunarLander


def test_misspelt_env_key_is_one_spec_error_at_its_key():
    with pytest.raises(SpecError, match="unknown key 'continous' \\(did you mean 'continuous'\\?\\): neither") as info:
        EnvSpec(name="LunarLander-v3", max_frame=10, continous=True)
    assert info.value.key_path == "env.continous"
    with pytest.raises(SpecError, match="did you mean 'normalize_obs'"):
        EnvSpec(name="CartPole-v1", max_frame=10, normalise_obs=True)


def test_keys_the_lab_sets_are_refused():
    with pytest.raises(SpecError, match="'render_mode' is set by the lab"):
        EnvSpec(name="CartPole-v1", max_frame=10, render_mode="human")
    with pytest.raises(SpecError, match="use env.max_t"):
        EnvSpec(name="CartPole-v1", max_frame=10, max_episode_steps=5)
    pytest.importorskip("ale_py")
    with pytest.raises(SpecError, match="'frameskip' is set by the lab"):
        EnvSpec(name="PongNoFrameskip-v4", max_frame=10, frameskip=2)
    assert EnvSpec(name="ALE/Pong-v5", max_frame=10, full_action_space=True).env_kwargs  # the game's own


def test_env_class_with_var_kwargs_takes_any_name():
    spec = EnvSpec(name=f"{__name__}:AnyKwargs", max_frame=10, anything=3)
    assert make_env(spec).u_env.envs[0].unwrapped.kwargs == {"anything": 3}


def test_a_value_the_env_rejects_is_one_lab_error():
    spec = EnvSpec(name="LunarLander-v3", max_frame=10, gravity=5.0)  # LunarLander wants -12 < g < 0
    with pytest.raises(LabError, match="env 'LunarLander-v3' rejects the spec's keyword arguments"):
        make_env(spec)


def test_image_downsize_sets_atari_frame_width_and_height(monkeypatch):
    env = _fake_atari_env(monkeypatch, training=True, image_downsize=[6, 3])
    assert env.state_dim == (4, 3, 6) and env.reset().shape == (2, 4, 3, 6)  # [width, height]


def test_image_downsize_needs_an_atari_env():
    with pytest.raises(LabError, match="image_downsize needs an Atari"):
        _env("CartPole-v1", image_downsize=[64, 64])
