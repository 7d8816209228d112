"""The original v5 library's arc specs (../shared/specs) build their PPO nets and train one update.

ppo_playground: separate actor_arc / critic_arc bodies and the LinearToMin lr schedule;
ppo_mujoco_arc: log_std_init, init_fn, head stds and use_same_optim.
"""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path

import pytest
import torch

from slm_lab.agent.agent import Agent
from slm_lab.env import make_env
from slm_lab.lib import util
from slm_lab.spec.validate import load_spec
from slm_lab.spec.loader import read_spec_file

SHARED_SPECS = Path(__file__).parents[3].parent / "shared" / "specs"
# env keys of these files that the env's own spec reads, not the nets: left out here
ENV_KEYS_NOT_NETS = ("normalize_obs", "normalize_reward")
MAX_FRAME = 10_000
SMALL = {"env.num_envs": "2", "agent.algorithm.time_horizon": "8", "agent.algorithm.minibatch_size": "8",
         "agent.algorithm.training_epoch": "1"}

pytestmark = pytest.mark.skipif(not SHARED_SPECS.is_dir(), reason=f"{SHARED_SPECS} not present")


def agent_of(tmp_path: Path, monkeypatch, rel: str, name: str) -> Agent:
    pytest.importorskip("mujoco")
    monkeypatch.chdir(tmp_path)  # MuJoCo writes its MUJOCO_LOG.TXT of warnings where it runs
    raw = copy.deepcopy(read_spec_file(SHARED_SPECS / rel)[name])
    for k in ENV_KEYS_NOT_NETS:
        raw["env"].pop(k, None)
    path = tmp_path / "spec.json"
    path.write_text(json.dumps({name: raw}))
    spec = load_spec(str(path), name, {"env": "HalfCheetah-v5", "max_frame": str(MAX_FRAME), **SMALL})
    util.set_random_seed(0)
    return Agent(spec, make_env(spec.env, 0))


def train_once(agent: Agent) -> float:
    """Step the env until the first training; return its loss."""
    env = agent.algorithm.env
    state = env.reset()
    loss = float("nan")
    while math.isnan(loss):
        action = agent.act(state)
        next_state, reward, terminated, truncated, info = env.step(action)
        loss = float(agent.update(state, action, reward, info["final_obs"], terminated, truncated))
        state = next_state
    return loss


def test_ppo_playground_has_two_bodies_and_a_linear_to_min_lr(tmp_path, monkeypatch):
    agent = agent_of(tmp_path, monkeypatch, "v5/benchmark_arc/ppo/ppo_playground.yaml", "ppo_playground")
    alg = agent.algorithm
    assert alg.net.heads[0].in_features == 64 and alg.critic_net.heads[0].in_features == 256
    assert len(alg.critic_net.body["body"]) == 6  # 3 x (LazyLinear 256, SiLU)
    loc, scale = alg.net(torch.zeros(5, 17))
    assert loc.shape == scale.shape == (5, 6) and alg.critic_net(torch.zeros(5, 17)).shape == (5, 1)
    before = [p.detach().clone() for p in alg.net.parameters()]
    assert math.isfinite(train_once(agent))
    assert any(not torch.equal(b, p) for b, p in zip(before, alg.net.parameters()))
    # LinearToMin, min_factor 0.033, lr 1e-3: lr = 1e-3 * (1 - 0.967 * frame / MAX_FRAME) at the step
    frame = alg.clock.frame
    for step in alg.optims.values():
        assert step.optim.param_groups[0]["lr"] == pytest.approx(1e-3 * (1 - 0.967 * frame / MAX_FRAME))


def test_ppo_mujoco_arc_has_a_state_independent_log_std(tmp_path, monkeypatch):
    agent = agent_of(tmp_path, monkeypatch, "v5/benchmark_arc/ppo/ppo_mujoco_arc.yaml", "ppo_mujoco_arc")
    alg = agent.algorithm
    assert torch.equal(alg.net.log_std.data, torch.zeros(6)) and len(alg.net.heads) == 1
    # use_same_optim: the critic is built from the actor's spec, arc included (256, 256 Tanh)
    assert alg.critic_net.net_spec.arc == alg.net.net_spec.arc and alg.critic_net.heads[0].in_features == 256
    # actor_init_std 0.01 did not reach the nets (as the original): the head keeps init_fn's
    # orthogonal init with tanh's gain 5/3, W W^T = (5/3)^2 I
    w = alg.net.heads[0].weight
    assert torch.allclose(w @ w.T, (5 / 3) ** 2 * torch.eye(6), atol=1e-4)
    assert math.isfinite(train_once(agent))
    assert alg.net.log_std.grad is not None and alg.net.log_std.grad.abs().sum() > 0
