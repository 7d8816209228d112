"""CrossQ (Bhatt et al. 2024): SAC without target networks, batch-(re)normalised critics.

The critic sees (s, a) and (s', a') in ONE forward, concatenated on the batch dim, so its
batch-norm layers normalise both with the same statistics; the next-state half, detached,
gives the target (eq. 4 of the paper):

    [Q(s, a); Q(s', a')] = Q([s, a; s', a'])
    y = r + γ (1 − term) [min_i Q_i(s', a') − α log π(a'|s')]

The actor reads the critics in eval mode (running statistics). log α is clamped to
[log_alpha_min, log_alpha_max] after each step, as in SAC.
"""

from __future__ import annotations

import torch

from slm_lab.agent.algorithm.sac import SoftActorCritic, calc_q_targets
from slm_lab.agent.algorithm.target_net import TargetNets
from slm_lab.agent.net import net_util


class CrossQ(SoftActorCritic):
    discrete_entropy_ratio = 0.6  # 'auto' H̄ = 0.6 log|A|, as the original's CrossQ

    def _init_critics(self, critic_spec, env) -> None:
        in_dim, out_dim = self._critic_dims(env)
        sn = self.algorithm_spec.spectral_norm
        self.q1_net = self.add_net("q1_net", critic_spec, in_dim, out_dim, spectral_norm=sn)
        self.q2_net = self.add_net("q2_net", critic_spec, in_dim, out_dim, spectral_norm=sn)
        self.targets = TargetNets([])  # no target networks
        self.q_loss_fn = net_util.get_loss_fn(critic_spec.loss_spec)

    def joint_q(self, q_net, states, actions, next_states, next_actions) -> tuple[torch.Tensor, torch.Tensor]:
        """(Q(s, a), Q(s', a')) from one forward in train mode; discrete: over all actions."""
        q_net.train()
        if self.is_discrete:
            q = q_net(torch.cat([states, next_states]))
        else:
            q = q_net(torch.cat([torch.cat([states.flatten(1), actions], -1),
                                 torch.cat([next_states.flatten(1), next_actions], -1)])).squeeze(-1)
        return q.chunk(2)

    def calc_q_losses(self, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        states, actions, next_states = batch["states"], batch["actions"], batch["next_states"]
        with torch.no_grad():
            next_pd = self.action_pd(next_states)
            if self.is_discrete:
                next_a = None
            else:
                next_a, next_log_prob = self.sample_log_prob(next_pd, reparam=False)
        unit = None if self.is_discrete else (actions - self.action_center) / self.action_scale
        (q1, q1_next), (q2, q2_next) = (self.joint_q(q, states, unit, next_states, next_a)
                                        for q in (self.q1_net, self.q2_net))
        q_next = torch.min(q1_next, q2_next).detach()
        if self.is_discrete:
            v_next = (next_pd.probs * (q_next - self.alpha * next_pd.logits)).sum(-1)
            idx = actions.long().unsqueeze(-1)
            q1, q2 = q1.gather(-1, idx).squeeze(-1), q2.gather(-1, idx).squeeze(-1)
        else:
            v_next = q_next - self.alpha * next_log_prob
        y = calc_q_targets(batch["rewards"], batch["terminateds"], v_next, self.algorithm_spec.gamma)
        return self.q_losses(q1, q2, y)

    def calc_policy_alpha_loss(self, states: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        self.q1_net.eval()
        self.q2_net.eval()
        return super().calc_policy_alpha_loss(states)

