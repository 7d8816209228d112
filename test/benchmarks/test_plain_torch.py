"""benchmarks/plain_torch.py: the plain PyTorch side computes the lab's targets and learns."""

import sys
from pathlib import Path

import pytest
import torch

from slm_lab.lib import math_util

sys.path.insert(0, str(Path(__file__).parents[2] / "benchmarks"))
import plain_torch  # noqa: E402  (a script folder, not a package)


def random_rollout(steps: int = 6) -> "plain_torch.Rollout":
    g = torch.Generator().manual_seed(0)
    buf = plain_torch.Rollout.empty(steps)
    buf.rewards.copy_(torch.rand(buf.rewards.shape, generator=g))
    ends = torch.rand(buf.rewards.shape, generator=g)
    buf.terminated.copy_((ends < 0.2).float())
    buf.truncated.copy_((ends > 0.85))  # some steps end by time limit, none both ways
    return buf


def test_nstep_returns_match_the_lab():
    buf = random_rollout()
    next_v = torch.randn(buf.rewards.shape, generator=torch.Generator().manual_seed(1))
    expected = math_util.calc_nstep_returns(buf.rewards, buf.terminated, buf.truncated, next_v, 0.99)
    torch.testing.assert_close(plain_torch.nstep_returns(buf, next_v, 0.99), expected)


def test_nstep_returns_by_hand():
    buf = plain_torch.Rollout.empty(2)
    buf.rewards[:, 0] = torch.tensor([1.0, 2.0])
    buf.truncated[0, 0] = True  # env 0: truncated at t 0, so R_0 = 1 + 0.5 V(s'_0)
    next_v = torch.full((2, plain_torch.NUM_ENVS), 10.0)
    returns = plain_torch.nstep_returns(buf, next_v, 0.5)
    assert returns[0, 0].item() == pytest.approx(1 + 0.5 * 10)  # 6, not 1 + 0.5 R_1
    assert returns[1, 0].item() == pytest.approx(2 + 0.5 * 10)  # the batch's end bootstraps: 7


def test_gae_matches_the_lab():
    buf = random_rollout()
    g = torch.Generator().manual_seed(2)
    v, next_v = torch.randn(buf.rewards.shape, generator=g), torch.randn(buf.rewards.shape, generator=g)
    expected = math_util.calc_gaes(buf.rewards, buf.terminated, buf.truncated, v, next_v, 0.98, 0.8)
    torch.testing.assert_close(plain_torch.gae(buf, v, next_v, 0.98, 0.8), expected)


@pytest.mark.parametrize("algo", ["a2c", "ppo"])
def test_plain_loop_runs_end_to_end(algo):
    wall, ret = plain_torch.run_plain(algo, seed=0, steps=2048)
    assert wall > 0 and 8 <= ret <= 500  # a greedy CartPole-v1 episode lasts 8 to 500 steps
