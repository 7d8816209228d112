"""env/playground.py: a Playground task as the lab's vector env. A fake task in numpy stands in
for the JAX one, so the adapter's own work (spaces, the final observation, terminated apart from
truncated, seeding) is checked without the optional extra; one test runs the real task where
the extra is installed."""

from types import SimpleNamespace

import numpy as np
import pytest

from slm_lab.env import Env, playground
from slm_lab.spec.sections import EnvSpec

N = 3


class FakeTask:
    """The wrapped task's interface: batched reset(keys) and step(state, action) on a State with
    obs (a dict with a privileged part), reward, done and info (truncation, final_obs)."""

    observation_size = {"state": (2,), "privileged_state": (5,)}
    action_size = 1

    def reset(self, keys):
        obs = {"state": np.asarray(keys, np.float32)[:, :1].repeat(2, 1), "privileged_state": np.zeros((N, 5))}
        return SimpleNamespace(obs=obs, reward=np.zeros(N), done=np.zeros(N), t=np.zeros(N),
                               info={"truncation": np.zeros(N), "final_obs": obs})

    def step(self, state, action):
        t = state.t + 1
        final = {"state": np.stack([t, action[:, 0]], 1).astype(np.float32), "privileged_state": np.zeros((N, 5))}
        # copy 0 terminates at t 2, copy 1 hits the time limit at t 2, copy 2 runs on
        done = np.array([t[0] == 2, t[1] == 2, False])
        truncation = np.array([0.0, 1.0, 0.0]) * done
        obs = {"state": np.where(done[:, None], -1.0, final["state"]).astype(np.float32),
               "privileged_state": final["privileged_state"]}
        return SimpleNamespace(obs=obs, reward=t * 0.5, done=done.astype(np.float32), t=np.where(done, 0, t),
                               info={"truncation": truncation, "final_obs": final})


@pytest.fixture
def fake_task(monkeypatch):
    monkeypatch.setattr(playground, "_wrapped", lambda name, max_t: (FakeTask(), FakeTask()))
    monkeypatch.setattr(playground, "_jit", lambda fn: fn)
    monkeypatch.setattr(playground, "_key", lambda seed: seed)
    monkeypatch.setattr(playground, "_split", lambda key, n: (key + 1, np.full((n, 2), key, np.float32)))


def test_spaces_use_the_state_observation(fake_task):
    env = playground.PlaygroundVectorEnv("playground/Fake", N, seed=7)
    assert env.single_observation_space.shape == (2,) and env.observation_space.shape == (N, 2)
    assert env.single_action_space.shape == (1,) and env.single_action_space.low[0] == -1.0


def test_reset_seeds_and_step_splits_terminated_from_truncated(fake_task):
    env = playground.PlaygroundVectorEnv("playground/Fake", N, seed=7)
    obs, _ = env.reset()
    assert obs.dtype == np.float32 and np.all(obs == 7)  # keys from seed 7
    assert np.all(env.reset(seed=2)[0] == 2)
    action = np.array([[0.1], [0.2], [0.3]], np.float32)
    env.step(action)
    obs, reward, terminated, truncated, info = env.step(action)
    assert terminated.tolist() == [True, False, False] and truncated.tolist() == [False, True, False]
    np.testing.assert_allclose(reward, [1.0, 1.0, 1.0])
    # the reset observation where a copy ended, its true successor in final_obs
    np.testing.assert_allclose(obs[:2], -1.0)
    np.testing.assert_allclose(info["final_obs"], [[2, 0.1], [2, 0.2], [2, 0.3]], rtol=1e-6)


def test_the_labs_env_runs_a_playground_task(fake_task):
    env = Env(EnvSpec(name="playground/Fake", num_envs=N, max_frame=100, normalize_obs=True), seed=0)
    env.reset()
    for _ in range(2):
        _, _, terminated, truncated, info = env.step(np.zeros((N, 1)))
    assert terminated[0] and truncated[1] and env.num_episodes == 2
    assert info["final_obs"].shape == (N, 2) and env.clock.frame == 2 * N


def test_rendering_a_playground_task_is_refused(fake_task):
    with pytest.raises(Exception, match="rendering a Playground task is not supported"):
        Env(EnvSpec(name="playground/Fake", num_envs=1, max_frame=100), render_mode="rgb_array")


def test_a_real_task_steps_where_the_extra_is_installed():
    pytest.importorskip("mujoco_playground")
    env = playground.PlaygroundVectorEnv("playground/CartpoleBalance", 2, max_t=5, seed=0)
    obs, _ = env.reset()
    assert obs.shape == (2, env.single_observation_space.shape[0])
    for t in range(5):
        obs, reward, terminated, truncated, info = env.step(np.zeros((2, 1), np.float32))
    assert truncated.all() and not terminated.any() and info["final_obs"].shape == obs.shape
