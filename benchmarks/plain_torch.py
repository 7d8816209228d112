"""Plain PyTorch A2C and PPO on CartPole-v1, CleanRL style: the speed a hand-written loop gets here.

The third side of benchmarks/ppo_a2c_vs_sb3.py (`--plain`): one file of idiomatic PyTorch
(torch.distributions.Categorical, torch.optim, clip_grad_norm_) with no library around it, on the
same gymnasium vector env and rl-zoo3 hyperparameters as the other two sides. What it costs is
mostly the env and torch's own kernels, which every side pays, so it shows how much room a
library's own overhead leaves. As in Stable-Baselines3, actor and critic ([64, 64] tanh MLPs) share
one optimiser and one gradient-norm clip, and truncated episodes bootstrap from their final
observation.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import bench_util
import gymnasium as gym
import numpy as np
import torch
from cartpole_eval import evaluate
from gymnasium.vector import AutoresetMode, SyncVectorEnv
from torch import nn

ENV, NUM_ENVS, MAX_GRAD_NORM, VF_COEF = "CartPole-v1", 8, 0.5, 0.5


def mlp(out_dim: int) -> nn.Sequential:
    return bench_util.mlp(4, [64, 64], out_dim, nn.Tanh)


@dataclass
class Rollout:
    """T steps of NUM_ENVS envs, preallocated; final_obs[t] is s'_t (the true successor)."""

    obs: torch.Tensor
    actions: torch.Tensor
    log_probs: torch.Tensor
    rewards: torch.Tensor
    terminated: torch.Tensor
    truncated: torch.Tensor
    final_obs: torch.Tensor

    @classmethod
    def empty(cls, steps: int) -> Rollout:
        def z(*shape, dtype=torch.float32):
            return torch.zeros(steps, NUM_ENVS, *shape, dtype=dtype)
        return cls(z(4), z(dtype=torch.long), z(), z(), z(), z(dtype=torch.bool), z(4))


class Runner:
    """Steps the vector env with the actor's samples (same-step autoreset, like the other sides)."""

    def __init__(self, seed: int):
        self.env = SyncVectorEnv([lambda: gym.make(ENV)] * NUM_ENVS, autoreset_mode=AutoresetMode.SAME_STEP)
        obs, _ = self.env.reset(seed=seed)
        self.obs = torch.as_tensor(obs, dtype=torch.float32)

    @torch.no_grad()
    def collect(self, actor: nn.Module, buf: Rollout) -> None:
        for t in range(buf.obs.shape[0]):
            pd = torch.distributions.Categorical(logits=actor(self.obs))
            action = pd.sample()
            obs, reward, terminated, truncated, info = self.env.step(action.numpy())
            buf.obs[t], buf.actions[t], buf.log_probs[t] = self.obs, action, pd.log_prob(action)
            buf.rewards[t] = torch.from_numpy(reward)
            buf.terminated[t] = torch.from_numpy(terminated)
            buf.truncated[t] = torch.from_numpy(truncated)
            self.obs = torch.as_tensor(obs, dtype=torch.float32)
            buf.final_obs[t] = self.obs
            done = np.flatnonzero(terminated | truncated)
            if done.size:
                buf.final_obs[t, done] = torch.as_tensor(np.stack(info["final_obs"][done]), dtype=torch.float32)


def nstep_returns(buf: Rollout, next_v: torch.Tensor, gamma: float) -> torch.Tensor:
    """G_t = r_t + γ (1 − term_t) G_{t+1}, restarting from V(s'_t) where the episode was truncated."""
    returns, g = torch.empty_like(buf.rewards), next_v[-1]
    for t in reversed(range(buf.rewards.shape[0])):
        g = buf.rewards[t] + gamma * (1 - buf.terminated[t]) * torch.where(buf.truncated[t], next_v[t], g)
        returns[t] = g
    return returns


def gae(buf: Rollout, v: torch.Tensor, next_v: torch.Tensor, gamma: float, lam: float) -> torch.Tensor:
    """A_t = δ_t + γλ (1 − done_t) A_{t+1}, δ_t = r_t + γ (1 − term_t) V(s'_t) − V(s_t)."""
    advs, last = torch.empty_like(v), torch.zeros(NUM_ENVS)
    for t in reversed(range(v.shape[0])):
        delta = buf.rewards[t] + gamma * (1 - buf.terminated[t]) * next_v[t] - v[t]
        last = delta + gamma * lam * (1 - buf.terminated[t]) * (~buf.truncated[t]) * last
        advs[t] = last
    return advs


def run_a2c(seed: int, steps: int) -> nn.Module:
    """SB3's A2C defaults with ent_coef 0: 5-step returns, RMSprop lr 7e-4 (alpha 0.99, eps 1e-5)."""
    actor, critic = mlp(2), mlp(1)
    params = [*actor.parameters(), *critic.parameters()]
    optim = torch.optim.RMSprop(params, lr=7e-4, alpha=0.99, eps=1e-5)
    runner, buf = Runner(seed), Rollout.empty(5)
    for _ in range(steps // (5 * NUM_ENVS)):
        runner.collect(actor, buf)
        v = critic(buf.obs).squeeze(-1)
        with torch.no_grad():
            v_targets = nstep_returns(buf, critic(buf.final_obs).squeeze(-1), 0.99)
        log_probs = torch.distributions.Categorical(logits=actor(buf.obs)).log_prob(buf.actions)
        policy_loss = -(log_probs * (v_targets - v).detach()).mean()
        bench_util.optim_step(optim, params, policy_loss + VF_COEF * (v_targets - v).pow(2).mean(), MAX_GRAD_NORM)
    return actor


def run_ppo(seed: int, steps: int) -> nn.Module:
    """rl-zoo3's set: n_steps 32, one minibatch of 256, 20 epochs, γ 0.98, λ 0.8, lr 1e-3 and clip 0.2
    both decayed linearly to 0, Adam (eps 1e-5), advantages normalised per minibatch."""
    actor, critic = mlp(2), mlp(1)
    params = [*actor.parameters(), *critic.parameters()]
    optim = torch.optim.Adam(params, lr=1e-3, eps=1e-5)
    runner, buf = Runner(seed), Rollout.empty(32)
    iters = steps // (32 * NUM_ENVS)
    for i in range(iters):
        frac = 1.0 - i / iters
        optim.param_groups[0]["lr"], clip = 1e-3 * frac, 0.2 * frac
        runner.collect(actor, buf)
        with torch.no_grad():
            v = critic(buf.obs).squeeze(-1)
            advs = gae(buf, v, critic(buf.final_obs).squeeze(-1), 0.98, 0.8)
        obs, actions, old_log_probs = buf.obs.flatten(0, 1), buf.actions.flatten(), buf.log_probs.flatten()
        advs, v_targets = advs.flatten(), (advs + v).flatten()
        norm_advs = (advs - advs.mean()) / (advs.std() + 1e-8)
        for _ in range(20):
            pd = torch.distributions.Categorical(logits=actor(obs))
            ratio = (pd.log_prob(actions) - old_log_probs).exp()
            policy_loss = -torch.min(ratio * norm_advs, ratio.clamp(1 - clip, 1 + clip) * norm_advs).mean()
            value_loss = (critic(obs).squeeze(-1) - v_targets).pow(2).mean()
            bench_util.optim_step(optim, params, policy_loss + VF_COEF * value_loss, MAX_GRAD_NORM)
    return actor


def run_plain(algo: str, seed: int, steps: int) -> tuple[float, float]:
    """(wall seconds of training, greedy evaluation return) of the plain loop for `algo`."""
    torch.manual_seed(seed)
    start = time.perf_counter()
    actor = {"a2c": run_a2c, "ppo": run_ppo}[algo](seed, steps)
    wall = time.perf_counter() - start

    @torch.no_grad()
    def act(obs):
        return int(actor(torch.as_tensor(obs, dtype=torch.float32)).argmax())

    return wall, evaluate(act, seed)
