"""RunningNorm and ReturnNorm of slm_lab/env/normalize.py: running mean/variance, normalize, clip, frozen,
state_dict; the discounted-return scale of normalize_reward."""

import json

import numpy as np
import pytest

from slm_lab.env.normalize import ReturnNorm, RunningNorm


def test_prior_is_mean_0_var_1_count_1e_4():
    norm = RunningNorm((2,))
    np.testing.assert_array_equal(norm.mean, [0.0, 0.0])
    np.testing.assert_array_equal(norm.var, [1.0, 1.0])
    assert norm.count == 1e-4
    # with the prior, normalize is the identity up to eps: 1 / sqrt(1 + 1e-8) ~ 1 - 5e-9
    np.testing.assert_allclose(norm.normalize(np.array([[0.5, -2.0]], np.float32)), [[0.5, -2.0]], rtol=1e-6)


def test_update_two_batches_hand_computed():
    norm = RunningNorm((1,))
    norm.update(np.array([[1.0], [3.0]]))
    # batch: mean 2, var ((1-2)^2 + (3-2)^2) / 2 = 1, count 2; delta = 2 - 0 = 2; total = 1e-4 + 2 = 2.0001
    # mean = 0 + 2 * 2 / 2.0001 = 1.99990000
    # m2   = 1 * 1e-4 + 1 * 2 + 2^2 * (1e-4 * 2 / 2.0001) = 2.0001 + 0.00039998 = 2.00049998
    # var  = 2.00049998 / 2.0001 = 1.00019998
    assert norm.count == pytest.approx(2.0001, rel=1e-12)
    np.testing.assert_allclose(norm.mean, [1.99990000], rtol=1e-8)
    np.testing.assert_allclose(norm.var, [1.00019998], rtol=1e-8)
    norm.update(np.array([[5.0]]))
    # batch: mean 5, var 0, count 1; delta = 5 - 1.99990000 = 3.00010000; total = 3.0001
    # mean = 1.99990000 + 3.00010000 / 3.0001 = 2.99990000 (= 9 / 3.0001: the prior mean is 0)
    # m2   = 1.00019998 * 2.0001 + 0 + 3.0001^2 * (2.0001 * 1 / 3.0001) = 2.00049998 + 6.00049999 = 8.00099997
    # var  = 8.00099997 / 3.0001 = 2.66691109 (vs 8/3 = 2.66666667 for 1, 3, 5 without the prior)
    assert norm.count == pytest.approx(3.0001, rel=1e-12)
    np.testing.assert_allclose(norm.mean, [2.99990000], rtol=1e-8)
    np.testing.assert_allclose(norm.var, [2.66691109], rtol=1e-8)


def test_update_per_feature_population_variance():
    norm = RunningNorm((2,))
    norm.update(np.array([[0.0, 10.0], [4.0, 10.0]]))
    norm.update(np.array([[2.0, 10.0], [2.0, 10.0]]))
    # feature 0 data 0, 4, 2, 2: mean 2, population var (4 + 4 + 0 + 0) / 4 = 2
    # feature 1 data 10 x 4: mean 10, var 0; the prior (mass 1e-4 at mean 0, var 1) shifts both by ~1e-4 relative
    assert norm.count == pytest.approx(4.0001)
    np.testing.assert_allclose(norm.mean, [2.0, 10.0], rtol=1e-4)
    # feature 1 var: (1e-4 * (1 + 10^2) + 4 * 0.00025^2) / 4.0001 ~ 0.00252, not 0: the prior is not negligible here
    np.testing.assert_allclose(norm.var, [2.0, 0.0], atol=3e-3)
    assert norm.var[1] > 0


def test_update_agrees_with_numpy_over_many_batches():
    rng = np.random.default_rng(0)
    batches = [rng.normal([3.0, -1.0, 0.0], [2.0, 0.5, 5.0], size=(n, 3)) for n in (1, 7, 64, 3, 200, 1)]
    norm = RunningNorm((3,))
    for batch in batches:
        norm.update(batch)
    data = np.concatenate(batches)  # 276 rows: the 1e-4 prior count is negligible
    assert norm.count == pytest.approx(len(data) + 1e-4)
    np.testing.assert_allclose(norm.mean, data.mean(0), rtol=1e-5)
    np.testing.assert_allclose(norm.var, data.var(0), rtol=1e-5)


def test_update_image_shaped_uint8_batch():
    batch = np.array([[[200, 0], [255, 1]], [[250, 0], [255, 3]]], dtype=np.uint8)
    norm, ref = RunningNorm((2, 2)), RunningNorm((2, 2))
    norm.update(batch)
    ref.update(batch.astype(np.float64))
    # per pixel, batch of 2 (the prior moves them ~1e-4 relative): means 225, 0, 255, 2; no uint8 wrap-around
    np.testing.assert_allclose(norm.mean, [[225.0, 0.0], [255.0, 2.0]], rtol=1e-3)
    np.testing.assert_allclose(norm.mean, ref.mean, rtol=1e-12)
    np.testing.assert_allclose(norm.var, ref.var, rtol=1e-12)
    # pixel (0, 0): (200 - 225)^2 = (250 - 225)^2 = 625, so var ~ 625 (627.5 with the prior's 1e-4 * 225^2 / 2)
    assert norm.var[0, 0] == pytest.approx(627.5, rel=1e-3)


def test_normalize_hand_computed_and_dtype():
    norm = RunningNorm((1,))
    norm.load_state_dict({"mean": [2.0], "var": [4.0], "count": 10.0})
    x = np.array([[5.0], [2.0], [0.0]], np.float32)
    # (x - 2) / sqrt(4 + 1e-8) = (x - 2) / 2: 1.5, 0, -1
    out = norm.normalize(x)
    np.testing.assert_allclose(out, [[1.5], [0.0], [-1.0]], rtol=1e-6)
    assert out.dtype == np.float32  # the scale is cached in float32: no upcast of float32 obs
    np.testing.assert_array_equal(x, [[5.0], [2.0], [0.0]])  # the input is not normalised in place


def test_normalize_clips_to_plus_minus_clip():
    norm = RunningNorm((1,))
    norm.load_state_dict({"mean": [2.0], "var": [4.0], "count": 10.0})
    # (100 - 2) / 2 = 49 -> 10; (-100 - 2) / 2 = -51 -> -10; (20 - 2) / 2 = 9 stays
    np.testing.assert_allclose(norm.normalize(np.array([[100.0], [-100.0], [20.0]], np.float32)),
                               [[10.0], [-10.0], [9.0]], rtol=1e-6)
    tight = RunningNorm((1,), clip=3.0)
    tight.load_state_dict({"mean": [2.0], "var": [4.0], "count": 10.0})
    # (9 - 2) / 2 = 3.5 -> 3; (-5 - 2) / 2 = -3.5 -> -3; (7 - 2) / 2 = 2.5 stays
    np.testing.assert_allclose(tight.normalize(np.array([[9.0], [-5.0], [7.0]], np.float32)),
                               [[3.0], [-3.0], [2.5]], rtol=1e-6)


def test_eps_keeps_zero_variance_finite():
    norm = RunningNorm((1,))
    norm.load_state_dict({"mean": [0.0], "var": [0.0], "count": 10.0})
    # 1 / sqrt(0 + 1e-8) = 1e4: 1e-4 -> 1.0; 1 -> 1e4, clipped to 10
    np.testing.assert_allclose(norm.normalize(np.array([[1e-4], [1.0]], np.float32)), [[1.0], [10.0]], rtol=1e-5)


def test_normalize_uses_the_updated_statistics():
    norm = RunningNorm((1,))
    x = np.array([[5.0]], np.float32)
    before = norm.normalize(x).copy()  # prior: ~5
    norm.update(np.array([[1.0], [3.0]]))
    # now mean 1.9999, var 1.00019998: (5 - 1.9999) / sqrt(1.00019998 + 1e-8) = 3.0001 / 1.00009999 = 2.99980003
    np.testing.assert_allclose(before, [[5.0]], rtol=1e-6)
    np.testing.assert_allclose(norm.normalize(x), [[2.99980003]], rtol=1e-6)


def test_frozen_update_is_a_no_op():
    norm = RunningNorm((1,))
    norm.update(np.array([[1.0], [3.0]]))
    x = np.array([[5.0]], np.float32)
    mean, var, count, out = norm.mean.copy(), norm.var.copy(), norm.count, norm.normalize(x).copy()
    norm.frozen = True
    norm.update(np.array([[100.0], [-50.0]]))
    np.testing.assert_array_equal(norm.mean, mean)
    np.testing.assert_array_equal(norm.var, var)
    assert norm.count == count
    np.testing.assert_array_equal(norm.normalize(x), out)
    norm.frozen = False  # unfrozen, updates count again
    norm.update(np.array([[5.0]]))
    assert norm.count == pytest.approx(3.0001)
    np.testing.assert_allclose(norm.mean, [2.99990000], rtol=1e-8)


def test_state_dict_round_trips_through_json():
    norm = RunningNorm((2, 2))
    norm.update(np.arange(12, dtype=np.float32).reshape(3, 2, 2))
    d = json.loads(json.dumps(norm.state_dict()))  # plain lists and a float: JSON-safe
    assert d["count"] == pytest.approx(3.0001) and np.shape(d["mean"]) == (2, 2)
    fresh = RunningNorm((2, 2))
    fresh.load_state_dict(d)
    np.testing.assert_array_equal(fresh.mean, norm.mean)
    np.testing.assert_array_equal(fresh.var, norm.var)
    assert fresh.count == norm.count
    x = np.array([[[0.0, 100.0], [6.0, -3.0]]], np.float32)
    np.testing.assert_array_equal(fresh.normalize(x), norm.normalize(x))  # the cached scale is restored too


def test_load_state_dict_sets_scale_and_keeps_shape():
    norm = RunningNorm((2,))
    norm.load_state_dict({"mean": [1.0, -1.0], "var": [0.25, 9.0], "count": 50.0})
    assert norm.mean.shape == (2,) and norm.mean.dtype == np.float64 and norm.count == 50.0
    # (2 - 1) / sqrt(0.25) = 2; (2 - -1) / sqrt(9) = 1
    np.testing.assert_allclose(norm.normalize(np.array([[2.0, 2.0]], np.float32)), [[2.0, 1.0]], rtol=1e-6)
    with pytest.raises(ValueError):  # statistics of another shape are refused, not broadcast
        norm.load_state_dict({"mean": [1.0, 2.0, 3.0], "var": [1.0, 1.0, 1.0], "count": 3.0})


def test_running_norm_clip_none_leaves_values_unclipped():
    norm = RunningNorm((1,), clip=None)
    norm.load_state_dict({"mean": [2.0], "var": [4.0], "count": 10.0})
    # (100 - 2) / 2 = 49: no ±10 bound (env.clip_obs: null)
    np.testing.assert_allclose(norm.normalize(np.array([[100.0]], np.float32)), [[49.0]], rtol=1e-6)


def test_return_norm_discounted_returns_hand_computed():
    norm = ReturnNorm(num_envs=2, gamma=0.5)
    f, t = np.array([False, False]), np.array([True, False])
    norm(np.array([1.0, 2.0]), f, f)
    # G = [1, 2]
    np.testing.assert_array_equal(norm.returns, [1.0, 2.0])
    norm(np.array([1.0, 2.0]), t, f)
    # G = [0.5·1·(1 − 1) + 1, 0.5·2 + 2] = [1, 3]; env 0 terminated: its G restarts from 0
    np.testing.assert_array_equal(norm.returns, [0.0, 3.0])
    out = norm(np.array([4.0, 0.0]), f, np.array([False, True]))
    # G = [4, 0.5·3 + 0] = [4, 1.5] (truncation does not cut the discount, it only ends the episode)
    np.testing.assert_array_equal(norm.returns, [4.0, 0.0])
    # statistics of every G seen: 1, 2, 1, 3, 4, 1.5 → mean 12.5 / 6, population var 33.25 / 6 − (12.5 / 6)²
    # = 1.2013889 (the 1e-4 prior count moves it ~1e-4); rewards are divided by its sqrt, mean kept
    var = 33.25 / 6 - (12.5 / 6) ** 2
    assert norm.stats.var == pytest.approx(var, rel=1e-3)
    np.testing.assert_allclose(out, [4.0 / np.sqrt(var), 0.0], rtol=1e-3)


def test_return_norm_matches_gymnasium_normalize_reward():
    """v5's normalize_reward is gymnasium's vector NormalizeReward (same-step autoreset)."""
    from gymnasium.vector import AutoresetMode, VectorEnv
    from gymnasium.wrappers.vector import NormalizeReward

    rng = np.random.default_rng(0)
    script = [(rng.normal(size=3), rng.random(3) < 0.1, rng.random(3) < 0.05) for _ in range(200)]

    class Scripted(VectorEnv):
        metadata = {"autoreset_mode": AutoresetMode.SAME_STEP}

        def __init__(self):
            self.num_envs, self.t = 3, 0

        def reset(self, *, seed=None, options=None):
            return np.zeros((3, 1)), {}

        def step(self, actions):
            reward, terminated, truncated = script[self.t]
            self.t += 1
            return np.zeros((3, 1)), reward, terminated, truncated, {}

    reference = NormalizeReward(Scripted(), gamma=0.9)
    reference.reset()
    ours = ReturnNorm(num_envs=3, gamma=0.9)
    for reward, terminated, truncated in script:
        expected = reference.step(None)[1]
        np.testing.assert_allclose(ours(reward, terminated, truncated), expected, rtol=1e-5)


def test_return_norm_frozen_and_state_dict():
    norm = ReturnNorm(num_envs=1, gamma=0.9)
    norm(np.array([3.0]), np.array([False]), np.array([False]))
    state = json.loads(json.dumps(norm.state_dict()))
    norm.frozen = True  # an eval env: statistics and returns stay
    out = norm(np.array([3.0]), np.array([False]), np.array([False]))
    assert norm.stats.count == pytest.approx(1.0001) and norm.returns[0] == 3.0
    np.testing.assert_allclose(out, 3.0 / np.sqrt(norm.stats.var + 1e-8))
    fresh = ReturnNorm(num_envs=1, gamma=0.9)
    fresh.load_state_dict(state)
    assert fresh.stats.var == norm.stats.var and fresh.stats.count == norm.stats.count
    norm.reset()
    assert norm.returns[0] == 0.0
