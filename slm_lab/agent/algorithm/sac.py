"""Soft Actor-Critic with twin Q-nets and automatic entropy tuning.

Haarnoja et al. 2018 ("SAC: Algorithms and Applications", eq. 5-7, 11, 18) for Box actions,
Christodoulou 2019 (discrete SAC, eq. 10-12) for Discrete ones, where expectations over the
policy are computed exactly instead of sampled:

    y      = r + γ (1 − term) [min_i Q̄_i(s', a') − α log π(a'|s')],  a' ~ π(·|s')     (Q target)
    J_Q    = E[(Q_i(s, a) − y)²]                                                   (each of 2 nets)
    J_π    = E[α log π(a|s) − min_i Q_i(s, a)],  a = f(ε; s) reparameterised
    J_α    = E[−α (log π(a|s) + H̄)]       H̄: target entropy, −dim(A) or 0.98 log|A|

Box actions are u ~ N(μ, σ), a = tanh(u) in [−1, 1], with the change of variables
log π(a) = log N(u) − Σ log(1 − tanh² u) (Haarnoja et al. 2018, appendix C). The env gets
a rescaled to [low, high]; π, its entropy target −dim(A) and the Q-nets all live on [−1, 1],
as in the original lab, Stable-Baselines3 and the CrossQ reference code. Target nets Q̄
follow by polyak averaging (net.polyak_coef) after each gradient step, or by copy every
net.update_frequency frames when update_type is "replace".
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
import torch
import torch.nn.functional as F
from pydantic import Field

from slm_lab.agent.algorithm import policy_util
from slm_lab.agent.algorithm.base import NAN, Algorithm, AlgorithmSpec, CompileSpec
from slm_lab.agent.algorithm.target_net import TargetNets, target_copies
from slm_lab.agent.algorithm.train_schedule import TrainSchedule
from slm_lab.agent.net import net_util
from slm_lab.agent.net.optim_step import optim_step, step_jointly
from slm_lab.lib import logger, math_util

log = logger.get_logger(__name__)


def tanh_log_prob(pd: torch.distributions.Distribution, u: torch.Tensor) -> torch.Tensor:
    """log π(a) of a = tanh(u): log p(u) − Σ log(1 − tanh² u).

    log(1 − tanh² u) = 2 (log 2 − u − softplus(−2u)) is exact and stays finite for large |u|.
    """
    log_det = 2.0 * (math.log(2.0) - u - F.softplus(-2.0 * u))
    return pd.log_prob(u) - log_det.sum(-1)


def calc_q_targets(rewards: torch.Tensor, terminateds: torch.Tensor, v_next: torch.Tensor,
                   gamma: float) -> torch.Tensor:
    """y = r + γ (1 − term) V(s'): bootstraps through truncation, stops at termination."""
    return rewards + gamma * (1.0 - terminateds.to(rewards.dtype)) * v_next


def calc_alpha_loss(log_alpha: torch.Tensor, log_probs: torch.Tensor, target_entropy: float) -> torch.Tensor:
    """J_α = −mean(α (log π + H̄)) with log π detached: α rises while the entropy is below H̄.

    For discrete actions pass −H (the exact expectation of log π) as log_probs.
    """
    return -(log_alpha.exp() * (log_probs.detach() + target_entropy)).mean()


def alpha_optim_spec(optim_spec: dict, alpha_lr: float | None) -> dict:
    """The actor's optimiser spec, with lr alpha_lr when given (a slower α steadies training)."""
    return optim_spec if alpha_lr is None else {**optim_spec, "lr": alpha_lr}


def symlog_loss(loss_fn, q: torch.Tensor, y: torch.Tensor, symlog: bool) -> torch.Tensor:
    """loss_fn(Q, y), or loss_fn(symlog Q, symlog y): the original's SAC/CrossQ symlog, which
    compresses the loss of large Q-values while the critics still output Q itself."""
    return loss_fn(math_util.symlog(q), math_util.symlog(y)) if symlog else loss_fn(q, y)


class SoftActorCritic(Algorithm):
    class Spec(AlgorithmSpec, CompileSpec):
        training_start_step: int | None = None  # frames of random actions, then training; None: batch_size
        training_iter: int | None = Field(None, ge=1)  # gradient steps per training; None: num_envs
        policy_delay: int = Field(1, ge=1)  # actor and alpha step every policy_delay critic steps
        target_entropy: float | Literal["auto"] = "auto"
        # log α is clamped after each step, as the original v5 does: α in [0.0067, 7.4] by default
        log_alpha_min: float | None = -5.0
        log_alpha_max: float | None = 2.0
        alpha_lr: float | None = Field(None, gt=0)  # None: the actor's optimiser lr
        symlog: bool = False  # critics' loss on symlog(Q) and symlog(y) (DreamerV3 compression)
        spectral_norm: bool = False  # on each critic's penultimate Linear (net.weights), as the original v5

    # 'auto' H̄ = ratio · log|A|. Christodoulou 2019 uses 0.98; with the paper's sign of J_α that
    # keeps the policy near uniform on CartPole, so the lab uses 0.6, as the original's CrossQ
    discrete_entropy_ratio = 0.6

    def __init__(self, spec, memory, env, global_nets=None):
        super().__init__(spec, memory, env, global_nets)
        a = self.algorithm_spec
        self.is_discrete = env.is_discrete
        self.net = self.add_net("net", spec.agent.net, env.state_dim,
                                policy_util.get_pdparam_dim(a.action_pdtype, env.action_space))
        self._init_action_scale(env.action_space)
        self._init_critics(spec.agent.critic_net or spec.agent.net, env)
        self._init_alpha(spec.agent.net, env)
        self.train_iter_count = 0
        self.q_losses_fn = self.compiled(self.calc_q_losses)  # the critics' loss: target, both forwards

    def train_schedule(self) -> TrainSchedule:
        """training_iter gradient steps a training, one per frame (num_envs) by default."""
        a = self.algorithm_spec
        return TrainSchedule.of(self.memory, a.training_frequency, a.training_start_step,
                                a.training_iter or self.env.num_envs)

    def _init_action_scale(self, space) -> None:
        if self.is_discrete:
            return
        low, high = (torch.as_tensor(b, device=self.device) for b in (space.low, space.high))
        self.action_center, self.action_scale = (high + low) / 2, (high - low) / 2

    def _critic_dims(self, env) -> tuple[int | tuple, int]:
        if self.is_discrete:
            return env.state_dim, env.action_dim
        return int(np.prod(env.state_dim)) + env.action_dim, 1

    def _init_critics(self, critic_spec, env) -> None:
        in_dim, out_dim = self._critic_dims(env)
        sn = self.algorithm_spec.spectral_norm
        self.q1_net = self.add_net("q1_net", critic_spec, in_dim, out_dim, spectral_norm=sn)
        self.q2_net = self.add_net("q2_net", critic_spec, in_dim, out_dim, spectral_norm=sn)
        # not in self.nets (no optimiser); they follow the online nets in update_targets
        self.target_q1_net, self.target_q2_net = target_copies([self.q1_net, self.q2_net], critic_spec, in_dim,
                                                               out_dim, spectral_norm=sn)
        self.targets = TargetNets(list(zip([self.q1_net, self.q2_net], [self.target_q1_net, self.target_q2_net])),
                                  critic_spec.update_type, critic_spec.update_frequency, critic_spec.polyak_coef)
        self.q_loss_fn = net_util.get_loss_fn(critic_spec.loss_spec)

    def _init_alpha(self, net_spec, env) -> None:
        a = self.algorithm_spec
        if a.target_entropy != "auto":
            self.target_entropy = float(a.target_entropy)
        elif self.is_discrete:
            self.target_entropy = self.discrete_entropy_ratio * math.log(env.action_dim)
        else:
            self.target_entropy = -float(env.action_dim)
        self.log_alpha = torch.zeros(1, device=self.device, requires_grad=True)
        self.alpha = self.log_alpha.detach().exp()
        self.alpha_optim = net_util.get_optim(self.log_alpha, alpha_optim_spec(net_spec.optim_spec, a.alpha_lr))

    # --- acting ---

    def action_pd(self, states: torch.Tensor) -> torch.distributions.Distribution:
        a = self.algorithm_spec
        return policy_util.init_action_pd(a.action_pdtype, self.env.action_space, self.net(states))

    def squash(self, u: torch.Tensor) -> torch.Tensor:
        """Env action from the pre-tanh sample: center + scale · tanh(u)."""
        return self.action_center + self.action_scale * torch.tanh(u)

    def act(self, state: np.ndarray) -> np.ndarray:
        with net_util.acting_mode(self.device):
            if self.clock.frame < self.schedule.start:
                return policy_util.random_action(self.env.action_space, self.env.num_envs).numpy()
            u = self.action_pd(self.as_input(state)).sample()
            return (u if self.is_discrete else self.squash(u)).cpu().numpy()

    # --- losses ---

    def sample_log_prob(self, pd, reparam: bool) -> tuple[torch.Tensor, torch.Tensor]:
        """(a in [−1, 1] for the Q-nets, log π(a|s)) of a fresh Box sample."""
        u = pd.rsample() if reparam else pd.sample()
        return torch.tanh(u), tanh_log_prob(pd, u)

    def calc_q(self, q_net, states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """Q(s, ·) (batch, n) for discrete; Q(s, a) (batch,) for Box with a in [−1, 1]."""
        if self.is_discrete:
            return q_net(states)
        return q_net(torch.cat([states.flatten(1), actions], dim=-1)).squeeze(-1)

    @torch.no_grad()
    def calc_v_next(self, next_states: torch.Tensor) -> torch.Tensor:
        """V(s') = E_a'[min Q̄(s', a') − α log π(a'|s')], exact over Discrete actions."""
        pd = self.action_pd(next_states)
        if self.is_discrete:
            q = torch.min(self.calc_q(self.target_q1_net, next_states, None),
                          self.calc_q(self.target_q2_net, next_states, None))
            return (pd.probs * (q - self.alpha * pd.logits)).sum(-1)  # Categorical logits are log π
        a, log_prob = self.sample_log_prob(pd, reparam=False)
        q = torch.min(self.calc_q(self.target_q1_net, next_states, a),
                      self.calc_q(self.target_q2_net, next_states, a))
        return q - self.alpha * log_prob

    def calc_q_losses(self, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        """J_Q of both critics against one target y."""
        a = self.algorithm_spec
        y = calc_q_targets(batch["rewards"], batch["terminateds"], self.calc_v_next(batch["next_states"]), a.gamma)
        states, actions = batch["states"], batch["actions"]
        if self.is_discrete:
            idx = actions.long().unsqueeze(-1)
            q1, q2 = (self.calc_q(q, states, None).gather(-1, idx).squeeze(-1) for q in (self.q1_net, self.q2_net))
        else:
            unit = (actions - self.action_center) / self.action_scale
            q1, q2 = (self.calc_q(q, states, unit) for q in (self.q1_net, self.q2_net))
        return self.q_losses(q1, q2, y)

    def q_losses(self, q1: torch.Tensor, q2: torch.Tensor, y: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        symlog = self.algorithm_spec.symlog
        return symlog_loss(self.q_loss_fn, q1, y, symlog), symlog_loss(self.q_loss_fn, q2, y, symlog)

    def calc_policy_alpha_loss(self, states: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(J_π, J_α); the critics are read, not trained, by J_π."""
        pd = self.action_pd(states)
        if self.is_discrete:
            log_probs = pd.logits
            with torch.no_grad():
                q = torch.min(self.calc_q(self.q1_net, states, None), self.calc_q(self.q2_net, states, None))
            policy_loss = (pd.probs * (self.alpha * log_probs - q)).sum(-1).mean()
            neg_entropy = (pd.probs * log_probs).sum(-1)
            return policy_loss, calc_alpha_loss(self.log_alpha, neg_entropy, self.target_entropy)
        a, log_prob = self.sample_log_prob(pd, reparam=True)
        q = torch.min(self.calc_q(self.q1_net, states, a), self.calc_q(self.q2_net, states, a))
        policy_loss = (self.alpha * log_prob - q).mean()
        return policy_loss, calc_alpha_loss(self.log_alpha, log_prob, self.target_entropy)

    # --- training ---

    def train(self) -> torch.Tensor:
        if not self.schedule.due(self.memory):
            return NAN
        total = torch.zeros((), device=self.device)
        for batch in self.memory.sample_batches(self.schedule.iters):
            total += self.train_step(self.to_device(batch))
        self.loss = total / self.schedule.iters
        return self.loss

    def train_step(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        """Critics, then (every policy_delay steps) actor and alpha, then target nets."""
        q1_loss, q2_loss = self.q_losses_fn(batch)
        step_jointly([(self.optims["q1_net"], q1_loss), (self.optims["q2_net"], q2_loss)])
        loss = (q1_loss + q2_loss).detach()
        self.train_iter_count += 1
        if self.train_iter_count % self.algorithm_spec.policy_delay == 0:
            policy_loss, alpha_loss = self.calc_policy_alpha_loss(batch["states"])
            self.grad_norm = self.step("net", policy_loss)
            self.step_alpha(alpha_loss)
            loss += (policy_loss + alpha_loss).detach()
        self.update_targets()
        return loss

    def step(self, name: str, loss: torch.Tensor) -> float:
        # the actor's loss runs through both critics: computing their weight gradients too would
        # cost a fifth of the actor's step (256-wide nets), so each net backpropagates into its own
        return self.optims[name].step(loss, own_grads_only=True)

    def step_alpha(self, alpha_loss: torch.Tensor) -> None:
        self.alpha_optim.zero_grad(set_to_none=True)
        alpha_loss.backward()
        optim_step(self.alpha_optim)
        low, high = self.algorithm_spec.log_alpha_min, self.algorithm_spec.log_alpha_max
        if low is not None or high is not None:
            with torch.no_grad():
                self.log_alpha.clamp_(low, high)
        self.alpha = self.log_alpha.detach().exp()

    def update_targets(self) -> None:
        """Polyak after every gradient step; a copy only where a multiple of update_frequency was passed."""
        if self.targets.update_type == "polyak" or self.targets.due(self.clock.frame, self.env.num_envs):
            self.targets.update()

    def metrics(self) -> dict[str, float]:
        return {**super().metrics(), "alpha": float(self.alpha)}

    def state_dict(self) -> dict:
        return {**super().state_dict(), "log_alpha": self.log_alpha.detach().clone(),
                "alpha_optim": self.alpha_optim.state_dict(),
                "targets": self.targets.state_dict(),
                "train_iter_count": self.train_iter_count}  # the policy_delay phase

    def load_state_dict(self, state: dict) -> None:
        super().load_state_dict(state)
        with torch.no_grad():
            self.log_alpha.copy_(state["log_alpha"])
        self.alpha = self.log_alpha.detach().exp()
        self.alpha_optim.load_state_dict(state["alpha_optim"])
        self.targets.load_state_dict(state["targets"])
        self.train_iter_count = state.get("train_iter_count", 0)  # checkpoints before 2026-12-24 lack it
