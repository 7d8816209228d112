"""The Env's v5 keys normalize_obs / clip_obs / normalize_reward / clip_reward: what learners
see, the statistics a resume restores, and frozen statistics where the Env does not train."""

import json

import numpy as np
import pytest

from slm_lab.env import make_env
from slm_lab.lib.error import LabError
from slm_lab.spec.sections import EnvSpec
from test.env.test_base import _env  # registers SlmTestCount-v0: obs [t, resets], reward t


def _count_env(gamma: float = 0.5, training: bool = True, **kw):
    spec = EnvSpec(name="SlmTestCount-v0", max_frame=10_000, **kw)
    spec._gamma = gamma  # what Spec sets from agent.algorithm.gamma
    return make_env(spec, seed=0, training=training)


def _rewards(env, steps: int = 4) -> list[float]:
    env.reset()
    return [float(env.step(np.array([0]))[1][0]) for _ in range(steps)]


def test_normalize_reward_divides_by_the_std_of_the_discounted_return():
    env = _count_env(normalize_reward=True, clip_reward=None)
    # rewards 1, 2, 3, 4 (then the env truncates); G with γ = 0.5: 1, 2.5, 4.25, 6.125
    # step 1: statistics of {1} with the 1e-4 prior: var = (1e-4 + 1e-4 / 1.0001) / 1.0001 = 1.9997e-4
    # step 2: {1, 2.5}: mean 1.75, var 0.5625 (+ the prior's ~1.2e-4 · (1 + 1.75²) / 2 = 2.4e-4)
    g = np.array([1.0, 2.5, 4.25, 6.125])
    expected = [1 / np.sqrt(1.9997e-4), 2 / np.sqrt(0.5625 + 2.4e-4),
                3 / np.sqrt(g[:3].var()), 4 / np.sqrt(g.var())]
    np.testing.assert_allclose(_rewards(env), expected, rtol=2e-3)
    assert env.total_reward == 10.0  # returns stay raw


def test_normalize_reward_is_clipped_at_10_by_default():
    env = _count_env(normalize_reward=True)
    assert env.clip_reward == (-10.0, 10.0)
    assert _rewards(env)[0] == 10.0  # 1 / sqrt(1.9997e-4) = 70.7 → 10


def test_clip_reward_bounds_and_pair():
    assert _rewards(_count_env(clip_reward=2.5)) == [1.0, 2.0, 2.5, 2.5]
    assert _rewards(_count_env(clip_reward=[-1.0, 1.5])) == [1.0, 1.5, 1.5, 1.5]


def test_reward_scale_comes_before_normalizing():
    # scaling every reward by 10 scales every G by 10: the normalised rewards are the same
    plain = _rewards(_count_env(normalize_reward=True, clip_reward=None))
    scaled = _rewards(_count_env(normalize_reward=True, clip_reward=None, reward_scale=10.0))
    np.testing.assert_allclose(scaled[1:], plain[1:], rtol=1e-3)  # step 1 is dominated by the prior


def test_clip_obs_alone_clips_raw_observations():
    env = _count_env(clip_obs=2.0)
    env.reset()
    for _ in range(3):
        state = env.step(np.array([0]))[0]
    np.testing.assert_array_equal(state, [[2.0, 0.0]])  # t = 3 clipped to 2
    assert env.obs_norm is None


def test_normalize_obs_clips_at_10_by_default_or_as_given_or_not():
    assert _env("CartPole-v1", normalize_obs=True).obs_norm.clip == 10.0
    assert _env("CartPole-v1", normalize_state=True).obs_norm.clip == 10.0
    assert _env("CartPole-v1", normalize_obs=True, clip_obs=0.5).obs_norm.clip == 0.5
    assert _env("CartPole-v1", normalize_obs=True, clip_obs=None).obs_norm.clip is None
    env = _env("CartPole-v1", num_envs=2, normalize_obs=True, clip_obs=0.5)
    states = [env.reset()] + [env.step(np.array([0, 1]))[0] for _ in range(20)]
    assert np.abs(np.stack(states)).max() == pytest.approx(0.5)


def test_reward_statistics_are_checkpointed_and_restored():
    env = _count_env(normalize_reward=True)
    _rewards(env, steps=6)
    saved = json.loads(json.dumps(env.state_dict()))
    assert saved["reward_norm"]["count"] == pytest.approx(6.0001)
    fresh = _count_env(normalize_reward=True)
    fresh.load_state_dict(saved)
    assert fresh.reward_norm.stats.var == env.reward_norm.stats.var
    with pytest.raises(LabError, match="normalize_reward differs"):
        _count_env().load_state_dict(saved)
    old = {k: v for k, v in saved.items() if k != "reward_norm"}  # a checkpoint from before
    _count_env().load_state_dict(old)


def test_reward_statistics_frozen_where_the_env_does_not_train():
    env = _count_env(normalize_reward=True, training=False)
    assert env.reward_norm.frozen
    _rewards(env)
    assert env.reward_norm.stats.count == 1e-4


def test_reset_discards_unfinished_returns():
    env = _count_env(normalize_reward=True)
    _rewards(env, steps=2)
    assert env.reward_norm.returns[0] == 2.5
    env.reset()
    assert env.reward_norm.returns[0] == 0.0
