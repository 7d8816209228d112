"""The floor lines of the benchmarks: bench_util's parts against hand-computed values, and each
benchmark's nets-alone loop on a short budget."""

import sys
from pathlib import Path

import pytest
import torch

sys.path.insert(0, str(Path(__file__).parents[2] / "benchmarks"))
import bench_util  # noqa: E402  (a script folder, not a package)
import dqn_vs_sb3  # noqa: E402
import ppo_a2c_vs_sb3  # noqa: E402

BOOK = Path(__file__).parents[3] / "shared" / "specs" / "book" / "benchmark"


def test_mlp_layers():
    net = bench_util.mlp(4, [64, 32], 2, torch.nn.Tanh)
    linears = [m for m in net if isinstance(m, torch.nn.Linear)]
    assert [(m.in_features, m.out_features) for m in linears] == [(4, 64), (64, 32), (32, 2)]
    assert sum(isinstance(m, torch.nn.Tanh) for m in net) == 2


def test_optim_step_clips_the_gradient_norm():
    w = torch.nn.Parameter(torch.zeros(2))
    optim = torch.optim.SGD([w], lr=1.0)
    bench_util.optim_step(optim, [w], (w * torch.tensor([3.0, 4.0])).sum(), max_norm=1.0)
    # gradient (3, 4) has norm 5: clipped to (0.6, 0.8), so one SGD step of lr 1 lands at -(0.6, 0.8)
    torch.testing.assert_close(w.detach(), torch.tensor([-0.6, -0.8]))


def test_floor_line_by_hand():
    line = bench_util.floor_line("dqn", 1.0, 2.0, [6.0, 6.0], [9.0, 12.0])
    assert "floor 3.0 s (env alone 1.0 s + nets alone 2.0 s)" in line
    assert "slm_lab / floor 2.00x, sb3 / floor 3.50x" in line  # medians 6 and 10.5 over 3


def test_env_alone_steps_the_vector_env():
    assert bench_util.env_alone({"name": "CartPole-v1", "num_envs": 8, "max_frame": 800}, 100, seed=0) > 0


def test_dqn_greedy_steps_by_hand():
    # 50k steps: ε runs from 1 at t=0 to 0.04 at t=8,000; the net acts from t=1,000 on with
    # probability 0.96 t / 8,000 until 8,000, then 0.96: 0.96 / 8,000 × Σ_{1000}^{7999} t
    # = 0.96 × 31,496,500 / 8,000 = 3,779.58, plus 42,000 × 0.96 = 40,320: 44,099.58
    assert dqn_vs_sb3.greedy_steps(50_000) == 44_099


def test_dqn_nets_alone_runs():
    assert dqn_vs_sb3.nets_alone(1000 + 256) > 0  # one round of 128 gradient steps


@pytest.mark.parametrize("algo", ["ppo", "a2c"])
def test_ppo_a2c_floor_runs(algo):
    env_s, nets_s = ppo_a2c_vs_sb3.floor(algo, 512, seed=0)
    assert env_s > 0 and nets_s > 0


@pytest.mark.skipif(not BOOK.is_dir(), reason=f"{BOOK} not present")
def test_pong_nets_alone_runs():
    import pong_fps

    cnn, fc, width = pong_fps.conv_trunk([[32, 8, 4, 0, 1], [64, 4, 2, 0, 1], [32, 3, 1, 0, 1]], [512], (4, 84, 84))
    assert cnn(torch.zeros(1, 4, 84, 84)).shape[1] == 32 * 7 * 7 and width == 512  # 84 → 20 → 9 → 7
    spec, _ = pong_fps.lab_spec(BOOK, "a2c", 64, 1, False, {})  # 1 env: rollouts of 32 frames
    assert pong_fps.nets_alone(spec, 6, (4, 84, 84)) > 0
