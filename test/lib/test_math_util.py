import math

import pytest
import torch

from slm_lab.lib import math_util


def test_calc_returns_resets_at_done():
    rewards = torch.tensor([1.0, 2.0, 3.0, 4.0, 5.0])
    dones = torch.tensor([0, 0, 1, 0, 0])
    # gamma 0.5, backwards:
    # R4 = 5
    # R3 = 4 + 0.5 * 5   = 6.5
    # R2 = 3              (done: the episode ends here, nothing flows back past it)
    # R1 = 2 + 0.5 * 3   = 3.5
    # R0 = 1 + 0.5 * 3.5 = 2.75
    returns = math_util.calc_returns(rewards, dones, 0.5)
    assert torch.allclose(returns, torch.tensor([2.75, 3.5, 3.0, 6.5, 5.0]))


def test_calc_returns_batched_over_envs():
    rewards = torch.tensor([[1.0, 1.0], [1.0, 1.0], [1.0, 1.0]])
    dones = torch.tensor([[False, True], [False, False], [False, False]])
    # gamma 0.9; env 0 has no done: R2 = 1, R1 = 1 + 0.9 = 1.9, R0 = 1 + 0.9 * 1.9 = 2.71
    # env 1 is done at t=0: R2 = 1, R1 = 1.9, R0 = 1
    returns = math_util.calc_returns(rewards, dones, 0.9)
    assert torch.allclose(returns, torch.tensor([[2.71, 1.0], [1.9, 1.9], [1.0, 1.0]]))


def test_calc_returns_gamma_zero_is_reward():
    rewards = torch.tensor([1.0, -2.0, 3.0])
    assert torch.equal(math_util.calc_returns(rewards, torch.zeros(3), 0.0), rewards)


def test_center():
    returns = torch.tensor([2.75, 3.5, 3.0, 6.5, 5.0])
    # mean = 20.75 / 5 = 4.15
    expected = torch.tensor([-1.4, -0.65, -1.15, 2.35, 0.85])
    assert torch.allclose(math_util.center(returns), expected)
    assert math_util.center(returns).sum().abs() < 1e-5


def test_no_decay():
    assert math_util.no_decay(0.5, 0.1, 0, 100, 50) == 0.5


@pytest.mark.parametrize("step, expected", [
    (0, 1.0),     # before start_step
    (10, 1.0),    # at start_step
    (60, 0.55),   # 1.0 + (0.1 - 1.0) / (110 - 10) * (60 - 10) = 1.0 - 0.009 * 50
    (110, 0.1),   # at end_step
    (500, 0.1),   # held after end_step
])
def test_linear_decay(step, expected):
    assert math_util.linear_decay(1.0, 0.1, 10, 110, step) == pytest.approx(expected)


@pytest.mark.parametrize("step, expected", [(0, 0.4), (50, 0.7), (100, 1.0), (150, 1.0)])
def test_linear_decay_increasing(step, expected):
    # PER beta 0.4 -> 1.0 over 100 steps: 0.4 + 0.006 * 50 = 0.7, clamped at 1.0 after
    assert math_util.linear_decay(0.4, 1.0, 0, 100, step) == pytest.approx(expected)


@pytest.mark.parametrize("step, expected", [
    (5, 1.0),            # before start_step
    (20, 0.81),          # 5 steps per decay (100 / 20): (20 - 10) / 5 = 2 decays, 0.9^2
    (60, 0.9 ** 10),     # 10 decays = 0.3486784401
    (110, 0.01),         # at end_step
    (200, 0.01),
])
def test_rate_decay(step, expected):
    assert math_util.rate_decay(1.0, 0.01, 10, 110, step) == pytest.approx(expected)


def test_rate_decay_floors_at_end_val():
    # 0.5^(90/5) is tiny, floored at end_val 0.1
    assert math_util.rate_decay(1.0, 0.1, 0, 100, 90, decay_rate=0.5) == pytest.approx(0.1)


@pytest.mark.parametrize("step, expected", [
    (-1, 1.0),                                                # before start_step
    (0, 1.0),                                                 # 0.2 + 0.4 * 2 * 1
    (3, 0.2 + 0.4 * (1 + math.cos(3)) * (1 - 3 / 60)),        # trough: 0.2038028...
    (30, 0.2 + 0.4 * (1 + math.cos(30)) * 0.5),               # 0.4308502...
    (60, 0.2),                                                # at end_step
    (99, 0.2),
])
def test_periodic_decay(step, expected):
    # span 60 with frequency 60: one radian per step, x = step
    assert math_util.periodic_decay(1.0, 0.2, 0, 60, step) == pytest.approx(expected)
    if step == 3:
        assert expected == pytest.approx(0.2038028, abs=1e-6)
    if step == 30:
        assert expected == pytest.approx(0.4308503, abs=1e-6)


# --- actor-critic targets: one env, gamma 0.5 ---
# steps 0..4, rewards 1 each; step 1 terminates (no bootstrap), step 3 is truncated (bootstraps
# from V(final obs) = 10), step 4 is the batch's last step (bootstraps from V(s'_4) = 4).
AC_REWARDS = torch.ones(5)
AC_TERM = torch.tensor([0, 1, 0, 0, 0], dtype=torch.bool)
AC_TRUNC = torch.tensor([0, 0, 0, 1, 0], dtype=torch.bool)
AC_V = torch.tensor([1.0, 2.0, 3.0, 4.0, 5.0])        # V(s_t)
AC_NEXT_V = torch.tensor([2.0, 99.0, 4.0, 10.0, 4.0])  # V(s'_t); 99 is the terminal obs, unused


def test_calc_nstep_returns_boundaries_and_truncation():
    # R4 = 1 + 0.5 * 4        = 3     (batch end: bootstrap V(s'_4))
    # R3 = 1 + 0.5 * 10       = 6     (truncated: bootstrap V(final obs), not R4)
    # R2 = 1 + 0.5 * R3       = 4
    # R1 = 1                          (terminated: no bootstrap, 99 unused)
    # R0 = 1 + 0.5 * R1       = 1.5
    rets = math_util.calc_nstep_returns(AC_REWARDS, AC_TERM, AC_TRUNC, AC_NEXT_V, 0.5)
    assert torch.allclose(rets, torch.tensor([1.5, 1.0, 4.0, 6.0, 3.0]))


def test_calc_gaes_boundaries_and_truncation():
    # gamma 0.5, lam 0.5; δ_t = r + γ (1 − term) V(s'_t) − V(s_t):
    # δ0 = 1 + 1 − 1 = 1;  δ1 = 1 − 2 = −1;  δ2 = 1 + 2 − 3 = 0;  δ3 = 1 + 5 − 4 = 2;  δ4 = 1 + 2 − 5 = −2
    # A4 = −2;  A3 = 2 (truncated: the sum stops);  A2 = 0 + 0.25 * 2 = 0.5
    # A1 = −1 (terminated);  A0 = 1 + 0.25 * (−1) = 0.75
    gaes = math_util.calc_gaes(AC_REWARDS, AC_TERM, AC_TRUNC, AC_V, AC_NEXT_V, 0.5, 0.5)
    assert torch.allclose(gaes, torch.tensor([0.75, -1.0, 0.5, 2.0, -2.0]))


def test_gae_lambda_one_is_nstep_advantage():
    gaes = math_util.calc_gaes(AC_REWARDS, AC_TERM, AC_TRUNC, AC_V, AC_NEXT_V, 0.5, 1.0)
    rets = math_util.calc_nstep_returns(AC_REWARDS, AC_TERM, AC_TRUNC, AC_NEXT_V, 0.5)
    assert torch.allclose(gaes, rets - AC_V)


def test_calc_gaes_batched_over_envs():
    # env 1 sees the same data as the single-env case; env 0 has zeros: all δ = 0
    two = lambda x: torch.stack([torch.zeros_like(x), x], dim=1)  # noqa: E731
    gaes = math_util.calc_gaes(two(AC_REWARDS), two(AC_TERM), two(AC_TRUNC), two(AC_V), two(AC_NEXT_V),
                               0.5, 0.5)
    assert torch.allclose(gaes[:, 1], torch.tensor([0.75, -1.0, 0.5, 2.0, -2.0]))
    assert torch.equal(gaes[:, 0], torch.zeros(5))


def test_standardize_and_symlog():
    x = torch.tensor([1.0, 2.0, 3.0])  # mean 2, sample std 1
    assert torch.allclose(math_util.standardize(x), torch.tensor([-1.0, 0.0, 1.0]), atol=1e-6)
    assert torch.allclose(math_util.symlog(torch.tensor([math.e - 1, 0.0, 1 - math.e])),
                          torch.tensor([1.0, 0.0, -1.0]))
    y = torch.tensor([-100.0, -0.5, 0.0, 3.0])
    assert torch.allclose(math_util.symexp(math_util.symlog(y)), y, atol=1e-4)
