"""Env: vector shapes, auto-reset bookkeeping, returns, scaling, limits, clipping, seeding."""

import json

import gymnasium as gym
import numpy as np
import pytest
import torch

from slm_lab.env import Env, make_env
from slm_lab.lib.error import LabError, SpecError
from slm_lab.spec.sections import EnvSpec
from slm_lab.spec.validate import load_spec


class CountEnv(gym.Env):
    """obs = [t, resets]; reward = t at step t; action 1 terminates; truncates itself at t = 4.

    An episode of length L therefore returns 1 + 2 + ... + L = L(L+1)/2.
    """

    observation_space = gym.spaces.Box(-np.inf, np.inf, (2,), np.float32)
    action_space = gym.spaces.Discrete(2)

    def __init__(self):
        self.t, self.resets = 0, -1

    def reset(self, seed=None, options=None):
        super().reset(seed=seed)
        self.t, self.resets = 0, self.resets + 1
        return np.array([0, self.resets], np.float32), {}

    def step(self, action):
        self.t += 1
        obs = np.array([self.t, self.resets], np.float32)
        return obs, float(self.t), bool(action == 1), self.t >= 4, {}


class EchoEnv(gym.Env):
    """Observes the action it was given, to show what reached the env after clipping."""

    observation_space = gym.spaces.Box(-np.inf, np.inf, (2,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)

    def reset(self, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(2, np.float32), {}

    def step(self, action):
        return np.asarray(action, np.float32), 0.0, False, False, {}


for _id, _cls in (("SlmTestCount-v0", CountEnv), ("SlmTestEcho-v0", EchoEnv)):
    if _id not in gym.registry:
        gym.register(_id, entry_point=_cls)


def _env(name: str, seed: int | None = 0, **kw) -> Env:
    return make_env(EnvSpec(name=name, max_frame=kw.pop("max_frame", 10_000), **kw), seed)


def _run_count_env(**kw) -> tuple[Env, list]:
    """Two CountEnvs: env 1 terminates at steps 1 and 4, env 0 truncates itself at step 4."""
    env = _env("SlmTestCount-v0", num_envs=2, **kw)
    env.reset()
    steps = [env.step(np.array(a)) for a in ([0, 1], [0, 0], [0, 0], [0, 1])]
    return env, steps


def test_cartpole_vector_shapes_and_dtypes():
    env = _env("CartPole-v1", num_envs=3)
    assert (env.num_envs, env.state_dim, env.action_dim, env.is_discrete) == (3, (4,), 2, True)
    assert env.observation_space.shape == (4,) and env.action_space.n == 2  # single-env spaces
    state = env.reset()
    assert state.shape == (3, 4) and state.dtype == np.float32
    next_state, reward, terminated, truncated, info = env.step(np.array([0, 1, 0]))
    assert next_state.shape == (3, 4) and next_state.dtype == np.float32
    assert reward.shape == (3,) and reward.dtype == np.float32
    assert terminated.dtype == np.bool_ and truncated.dtype == np.bool_ and terminated.shape == (3,)
    assert info["final_obs"].shape == (3, 4) and info["final_obs"].dtype == np.float32
    assert (env.clock.t, env.clock.frame) == (1, 3)
    env.close()


def test_terminated_and_truncated_kept_apart():
    env, steps = _run_count_env()
    terminated = np.array([s[2] for s in steps])
    truncated = np.array([s[3] for s in steps])
    np.testing.assert_array_equal(terminated, [[0, 1], [0, 0], [0, 0], [0, 1]])
    np.testing.assert_array_equal(truncated, [[0, 0], [0, 0], [0, 0], [1, 0]])


def test_final_obs_is_terminal_and_next_state_is_reset():
    env, steps = _run_count_env()
    next_state, _, _, _, info = steps[0]  # env 1 terminated at t = 1
    np.testing.assert_array_equal(next_state, [[1, 0], [0, 1]])
    np.testing.assert_array_equal(info["final_obs"], [[1, 0], [1, 0]])
    next_state, _, _, _, info = steps[1]  # nobody done: final_obs equals next_state
    np.testing.assert_array_equal(info["final_obs"], next_state)
    next_state, _, _, _, info = steps[3]  # both done
    np.testing.assert_array_equal(next_state, [[0, 1], [0, 2]])
    np.testing.assert_array_equal(info["final_obs"], [[4, 0], [3, 1]])


def test_returns_tracked_across_auto_reset():
    env = _env("SlmTestCount-v0", num_envs=2)
    env.reset()
    assert np.isnan(env.total_reward)
    env.step(np.array([0, 1]))
    assert env.total_reward == 1.0  # only env 1 has finished: return 1
    np.testing.assert_array_equal(env.last_returns, [np.nan, 1.0])
    for action in ([0, 0], [0, 0], [0, 1]):
        env.step(np.array(action))
    np.testing.assert_array_equal(env.last_returns, [10.0, 6.0])  # 1+2+3+4, 1+2+3
    np.testing.assert_array_equal(env.last_lengths, [4, 3])
    assert env.total_reward == 8.0
    np.testing.assert_array_equal(env.recent_returns(), [1.0, 10.0, 6.0])
    assert (env.num_episodes, env.clock.epi, env.clock.frame) == (3, 3, 8)


def test_recent_returns_ring_keeps_the_latest():
    env = _env("SlmTestCount-v0", num_envs=2)
    env.reset()
    for _ in range(60):  # 120 one-step episodes of return 1, then one of 1+2
        env.step(np.array([1, 1]))
    env.step(np.array([0, 0]))
    env.step(np.array([1, 0]))
    recent = env.recent_returns()
    assert recent.size == 100 and recent[-1] == 3.0 and (recent[:-1] == 1.0).all()


@pytest.mark.parametrize("scale, expected", [(0.5, [0.5, 0.5]), ("sign", [1.0, 1.0])])
def test_reward_scaling_leaves_total_reward_raw(scale, expected):
    env, steps = _run_count_env(reward_scale=scale)
    np.testing.assert_array_equal(steps[0][1], expected)
    assert steps[0][1].dtype == np.float32
    assert env.total_reward == 8.0


def test_max_t_truncates():
    env = _env("SlmTestCount-v0", max_t=2)
    env.reset()
    _, _, terminated, truncated, _ = env.step(np.array([0]))
    assert not truncated[0]
    _, _, terminated, truncated, _ = env.step(np.array([0]))
    assert truncated[0] and not terminated[0] and env.last_lengths[0] == 2
    cartpole = _env("CartPole-v1", num_envs=2, max_t=5)  # overrides the registered 500
    cartpole.reset()
    for _ in range(5):
        _, _, terminated, truncated, _ = cartpole.step(np.array([0, 1]))
    assert truncated.all() and not terminated.any()  # a pole cannot fall within 5 steps


def test_continuous_actions_clipped_to_box():
    env = _env("SlmTestEcho-v0", num_envs=2)
    env.reset()
    next_state, *_ = env.step(np.array([[5.0, -0.5], [-3.0, 0.25]]))
    np.testing.assert_array_equal(next_state, [[1.0, -0.5], [-1.0, 0.25]])
    pendulum = _env("Pendulum-v1", num_envs=2)
    assert (pendulum.is_discrete, pendulum.action_dim, pendulum.state_dim) == (False, 1, (3,))
    pendulum.reset()
    next_state, reward, *_ = pendulum.step(np.array([10.0, -10.0]))  # (num_envs,) for 1-d Box
    assert next_state.shape == (2, 3) and reward.shape == (2,)


def _cartpole_rollout(normalize_state: bool, steps: int = 50) -> tuple[Env, np.ndarray, list]:
    env = _env("CartPole-v1", seed=3, num_envs=3, normalize_state=normalize_state)
    states = [env.reset()]
    finals = []
    for i in range(steps):
        next_state, _, _, _, info = env.step(np.array([i % 2, (i // 3) % 2, 1]))
        states.append(next_state)
        finals.append(info["final_obs"])
    return env, np.stack(states), finals


def test_normalize_state_uses_running_stats_of_raw_obs():
    _, raw, raw_finals = _cartpole_rollout(False)
    env, norm, norm_finals = _cartpole_rollout(True)
    seen = raw.reshape(-1, 4)
    np.testing.assert_allclose(env.obs_norm.mean, seen.mean(0), rtol=1e-4, atol=1e-6)
    np.testing.assert_allclose(env.obs_norm.var, seen.var(0), rtol=1e-3, atol=1e-6)
    std = np.sqrt(env.obs_norm.var + env.obs_norm.eps)
    np.testing.assert_allclose(norm[-1], (raw[-1] - env.obs_norm.mean) / std, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(norm_finals[-1], (raw_finals[-1] - env.obs_norm.mean) / std,
                               rtol=1e-5, atol=1e-5)
    assert seen.std(0).min() < 0.1  # raw cart position and pole angle vary little
    np.testing.assert_allclose(norm.reshape(-1, 4).std(0), 1.0, atol=0.3)


def test_env_state_dict_round_trip(tmp_path):
    env, _, _ = _cartpole_rollout(True, steps=20)
    state = env.state_dict()
    saved = json.loads(json.dumps(state))  # plain numbers: JSON-safe
    torch.save(state, tmp_path / "env.pt")
    assert torch.load(tmp_path / "env.pt", weights_only=True) == saved  # and weights_only-safe
    fresh = _env("CartPole-v1", num_envs=3, normalize_state=True)
    fresh.load_state_dict(saved)
    np.testing.assert_array_equal(fresh.obs_norm.mean, env.obs_norm.mean)
    np.testing.assert_array_equal(fresh.obs_norm.var, env.obs_norm.var)
    assert fresh.obs_norm.count == env.obs_norm.count and fresh.clock.frame == 60
    with pytest.raises(LabError, match="normalize_state"):
        _env("CartPole-v1", num_envs=3).load_state_dict(saved)


def _sampled_rollout(seed: int) -> np.ndarray:
    env = _env("CartPole-v1", seed=seed, num_envs=2)
    states = [env.reset()]
    for _ in range(30):
        action = np.array([env.action_space.sample() for _ in range(env.num_envs)])
        states.append(env.step(action)[0])
    return np.stack(states)


def test_same_seed_same_trajectory():
    np.testing.assert_array_equal(_sampled_rollout(7), _sampled_rollout(7))
    assert not np.array_equal(_sampled_rollout(7), _sampled_rollout(8))


def test_done_at_max_frame():
    env = _env("CartPole-v1", num_envs=2, max_frame=4)
    env.reset()
    env.step(np.array([0, 1]))
    assert not env.done
    env.step(np.array([0, 1]))
    assert env.done


def test_bad_ids_and_preprocessing_keys_are_clear_errors():
    with pytest.raises(LabError, match="did you mean 'CartPole-v1'"):
        _env("CartPole-v9")
    with pytest.raises(LabError, match="'stack' needs frame_op_len"):
        _env("CartPole-v1", frame_op="stack")
    with pytest.raises(LabError, match="life_loss_info needs an Atari"):
        _env("CartPole-v1", life_loss_info=True)


def test_vector_frame_stack_shapes():
    stacked = _env("CartPole-v1", frame_op="stack", frame_op_len=4)
    assert stacked.state_dim == (4, 4) and stacked.reset().shape == (1, 4, 4)
    concat = _env("CartPole-v1", frame_op="concat", frame_op_len=3)
    assert concat.reset().shape == (1, 12) and concat.reset().dtype == np.float32
    # the stack depth a replay memory needs to store each frame once
    assert stacked.frame_op_len == 4 and concat.frame_op_len == 3 and _env("CartPole-v1").frame_op_len is None


def test_atari_ids_construct_preprocessed_uint8():
    pytest.importorskip("ale_py")
    for name in ("ALE/Pong-v5", "PongNoFrameskip-v4"):
        env = _env(name, num_envs=2)
        state = env.reset()
        assert state.shape == (2, 4, 84, 84) and state.dtype == np.uint8 and env.action_dim == 6
        assert env.frame_op_len == 4
        next_state, _, _, _, info = env.step(np.zeros(2, dtype=np.int64))
        assert next_state.dtype == np.uint8 and info["final_obs"].dtype == np.uint8
        env.close()


def test_frozen_obs_norm_keeps_statistics():
    env, _, _ = _cartpole_rollout(True, steps=5)
    env.obs_norm.frozen = True  # e.g. an eval env reusing the training statistics
    mean, count = env.obs_norm.mean.copy(), env.obs_norm.count
    env.step(np.array([0, 1, 0]))
    np.testing.assert_array_equal(env.obs_norm.mean, mean)
    assert env.obs_norm.count == count


def test_next_step_autoreset_gives_the_original_labs_reset_step():
    """env.autoreset_mode next_step: at the end the terminal observation itself; the next step
    resets that env, ignores its action (1 would terminate) and gives reward 0, not done; that
    step counts as frames but not in an episode's length."""
    env = _env("SlmTestCount-v0", num_envs=2, autoreset_mode="next_step")
    env.reset()
    steps = [env.step(np.array(a)) for a in ([0, 1], [0, 1], [0, 0], [0, 0], [0, 0], [0, 0])]
    states = np.array([s[0] for s in steps])
    np.testing.assert_array_equal(states[:, 1], [[1, 0], [0, 1], [1, 1], [2, 1], [3, 1], [4, 1]])  # env 1
    np.testing.assert_array_equal(states[:, 0], [[1, 0], [2, 0], [3, 0], [4, 0], [0, 1], [1, 1]])  # env 0
    np.testing.assert_array_equal([s[1] for s in steps], [[1, 1], [2, 0], [3, 1], [4, 2], [0, 3], [1, 4]])
    np.testing.assert_array_equal([s[2] for s in steps], [[0, 1], [0, 0], [0, 0], [0, 0], [0, 0], [0, 0]])
    np.testing.assert_array_equal([s[3] for s in steps], [[0, 0], [0, 0], [0, 0], [1, 0], [0, 0], [0, 1]])
    for next_state, _, _, _, info in steps:
        np.testing.assert_array_equal(info["final_obs"], next_state)
    np.testing.assert_array_equal(env.last_returns, [10.0, 10.0])  # 1+2+3+4 each, the reset steps' 0 aside
    np.testing.assert_array_equal(env.last_lengths, [4, 4])
    assert (env.num_episodes, env.clock.frame) == (3, 12)
    evaluation = make_env(EnvSpec(name="SlmTestCount-v0", max_frame=10, autoreset_mode="next_step"), 0, training=False)
    evaluation.reset()
    assert evaluation.step(np.array([1]))[0][0, 0] == 0  # same-step reset: eval episodes are scored alike


def test_next_step_autoreset_is_refused_where_the_lab_resets_in_the_same_step():
    pytest.importorskip("ale_py")
    with pytest.raises(SpecError, match="next_step is for gymnasium's own vector envs") as info:
        EnvSpec(name="PongNoFrameskip-v4", max_frame=10, autoreset_mode="next_step")
    assert info.value.key_path == "env.autoreset_mode"
    spec = {"agent": {"name": "Reinforce", "algorithm": {"name": "Reinforce"}, "memory": {"name": "OnPolicyReplay"},
                      "net": {"type": "MLPNet", "hid_layers": [4]}},
            "env": {"name": "CartPole-v1", "max_frame": 300, "autoreset_mode": "next"}, "meta": {}}
    with pytest.raises(SpecError, match="key 'env.autoreset_mode'.*'same_step' or 'next_step'"):
        load_spec({"s": spec}, "s")
