"""Custom envs (book Part IV): a gymnasium id, `module:ClassName`, or gymnasium's `module:EnvId`."""

import sys

import gymnasium as gym
import numpy as np
import pytest

from slm_lab.env import make_env
from slm_lab.env.base import resolve_env
from slm_lab.lib.error import LabError
from slm_lab.spec.sections import EnvSpec


def test_registered_id_class_path_and_module_id():
    from examples.grid_target import GridTarget

    assert resolve_env("CartPole-v1") == (None, "CartPole-v1")
    assert resolve_env("examples.grid_target:GridTarget") == (GridTarget, None)
    assert resolve_env("examples.grid_target:GridTarget-v0") == (None, "GridTarget-v0")


@pytest.mark.parametrize("name, message", [
    ("examples.no_such_module:X-v0", "cannot import module examples.no_such_module"),
    ("examples.grid_target:GridTarget-v9", "registers no env id GridTarget-v9.*did you mean 'GridTarget-v0'"),
    ("examples.grid_target:MOVES", "MOVES is not a gymnasium.Env subclass"),
])
def test_bad_custom_env_names(name, message):
    with pytest.raises(LabError, match=message):
        make_env(EnvSpec(name=name, max_frame=10))


@pytest.mark.parametrize("name", ["examples.grid_target:GridTarget-v0", "examples.grid_target:GridTarget"])
def test_make_env_of_custom_env(name):
    env = make_env(EnvSpec(name=name, num_envs=2, max_t=7, max_frame=100), seed=3)
    state = env.reset()
    assert state.shape == (2, 4) and state.dtype == np.float32 and env.is_discrete and env.action_dim == 4
    truncated = np.zeros(2, bool)
    for _ in range(7):  # max_t sets the time limit of either form
        _, _, terminated, truncated, _ = env.step(np.zeros(2, np.int64))
        if terminated.any():
            break
    assert terminated.any() or truncated.all()
    env.close()


def test_module_is_imported_from_the_working_directory(tmp_path, monkeypatch):
    """As with the `slm-lab` console script, whose sys.path lacks the working directory."""
    (tmp_path / "my_envs_pkg").mkdir()
    (tmp_path / "my_envs_pkg" / "__init__.py").write_text("")
    (tmp_path / "my_envs_pkg" / "corridor.py").write_text(
        "import gymnasium as gym\n"
        "from examples.grid_target import GridTarget\n"
        "gym.register('TinyCorridor-v0', entry_point=GridTarget, kwargs={'size': 2}, max_episode_steps=5)\n")
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "path", [p for p in sys.path if p not in ("", str(tmp_path))])
    monkeypatch.delitem(sys.modules, "my_envs_pkg", raising=False)
    monkeypatch.delitem(sys.modules, "my_envs_pkg.corridor", raising=False)
    env = make_env(EnvSpec(name="my_envs_pkg.corridor:TinyCorridor-v0", max_frame=10), seed=0)
    assert str(tmp_path) in sys.path and env.u_env.envs[0].unwrapped.size == 2
    env.close()
    gym.registry.pop("TinyCorridor-v0")
