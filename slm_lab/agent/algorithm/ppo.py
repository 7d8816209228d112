"""Proximal Policy Optimization, PPO-clip (Schulman et al. 2017; book ch. 7, Algorithm 7.2).

    r_t(θ) = π_θ(a_t|s_t) / π_old(a_t|s_t)
    L^CLIP = −E[min(r_t A_t, clip(r_t, 1 − ε, 1 + ε) A_t)]          (eq. 7 of the paper)
    L      = L^CLIP − β H[π] + val_loss_coef · L^VF

Each rollout of `time_horizon` vector steps (× num_envs samples) gets GAE advantages once,
under the rollout's policy π_old, then `training_epoch` passes of shuffled minibatches of
`minibatch_size`. ε follows `clip_eps_spec`. With `clip_vloss` the value loss is clipped around
the rollout's predictions as in CleanRL/baselines: ½ max((V − V^tar)², (V_clip − V^tar)²).
"""

from __future__ import annotations

import torch
from pydantic import Field

from slm_lab.agent.algorithm import policy_util
from slm_lab.agent.algorithm.actor_critic import ActorCritic
from slm_lab.agent.algorithm.base import NAN
from slm_lab.agent.algorithm.train_schedule import TrainSchedule
from slm_lab.agent.memory.onpolicy import OnPolicyBatchReplay
from slm_lab.lib import math_util
from slm_lab.lib.error import LabError
from slm_lab.spec.base import ScheduleSpec


def clip_loss(log_probs: torch.Tensor, old_log_probs: torch.Tensor, advs: torch.Tensor,
              clip_eps: float | torch.Tensor) -> torch.Tensor:
    """L^CLIP = −mean(min(r A, clip(r, 1 − ε, 1 + ε) A)); the log-ratio is clamped so exp cannot overflow."""
    ratios = torch.exp((log_probs - old_log_probs).clamp(-20.0, 20.0))
    return -torch.min(ratios * advs, ratios.clamp(1.0 - clip_eps, 1.0 + clip_eps) * advs).mean()


def clipped_val_loss(v: torch.Tensor, old_v: torch.Tensor, v_targets: torch.Tensor,
                     clip_eps: float | torch.Tensor) -> torch.Tensor:
    """½ mean(max((V − V^tar)², (old_V + clip(V − old_V, ±ε) − V^tar)²))."""
    v_clipped = old_v + (v - old_v).clamp(-clip_eps, clip_eps)
    return 0.5 * torch.max((v - v_targets) ** 2, (v_clipped - v_targets) ** 2).mean()


class PPO(ActorCritic):
    class Spec(ActorCritic.Spec):
        lam: float | None = 0.95
        clip_eps_spec: ScheduleSpec = ScheduleSpec(start_val=0.2)
        time_horizon: int = Field(128, ge=1)  # vector steps per rollout
        minibatch_size: int = Field(64, ge=1)
        training_epoch: int = Field(4, ge=1)
        clip_vloss: bool = False
        clip_val_loss: bool = False  # the book's name for clip_vloss

    def __init__(self, spec, memory, env, global_nets=None):
        if not isinstance(memory, OnPolicyBatchReplay):
            raise LabError(f"{type(self).__name__} needs memory OnPolicyBatchReplay, got {type(memory).__name__}")
        super().__init__(spec, memory, env, global_nets)
        self.clip_eps = policy_util.Schedule(self.algorithm_spec.clip_eps_spec)
        self.minibatch_loss_fn = self.compiled(self.calc_minibatch_loss)  # both nets' forwards and losses

    def train_schedule(self) -> TrainSchedule:
        """A rollout every time_horizon vector steps."""
        return TrainSchedule.of(self.memory, self.algorithm_spec.time_horizon)

    @torch.no_grad()
    def rollout_batch(self) -> dict[str, torch.Tensor]:
        """The rollout flattened to (T · num_envs, ...) with advantages, targets and π_old's log-probs."""
        batch = self.to_device(self.sample())
        pdparam, raw_v = self.forward(batch["states"])
        advs, v_targets = self.calc_advs_v_targets(batch, self._to_value(raw_v), self.calc_boot_v(batch))
        pd = policy_util.init_action_pd(self.algorithm_spec.action_pdtype, self.env.action_space, pdparam)
        data = {"states": batch["states"], "actions": batch["actions"], "advs": advs,
                "v_targets": v_targets, "old_log_probs": pd.log_prob(batch["actions"]), "old_raw_v": raw_v}
        n = advs.numel()
        return {k: v.reshape(n, *v.shape[advs.dim():]) for k, v in data.items()}

    def calc_minibatch_loss(self, mb: dict[str, torch.Tensor], eps: torch.Tensor,
                            normalize: bool = True) -> tuple[torch.Tensor, torch.Tensor]:
        """(policy loss L^CLIP − β H, value loss) of one minibatch with clip range `eps` (a 0-d
        tensor: a compiled loss takes its value as an input, where a float clamp bound would be
        compiled in, and compiled again at each move of its schedule); `normalize` False: its
        advantages are normalised already."""
        a = self.algorithm_spec
        pdparam, raw_v = self.forward(mb["states"])
        pd = policy_util.init_action_pd(a.action_pdtype, self.env.action_space, pdparam)
        # normalised per minibatch, as baselines and SB3 do (and the original's percentile scale)
        advs = self.normalize_advs(mb["advs"]) if normalize else mb["advs"]
        policy_loss = clip_loss(pd.log_prob(mb["actions"]), mb["old_log_probs"], advs, eps) - self.entropy_bonus(pd)
        if a.clip_vloss or a.clip_val_loss:
            v_targets = math_util.symlog(mb["v_targets"]) if a.symlog else mb["v_targets"]
            val_loss = a.val_loss_coef * clipped_val_loss(raw_v, mb["old_raw_v"], v_targets, eps)
        else:
            val_loss = self.calc_val_loss(raw_v, mb["v_targets"])
        return policy_loss, val_loss

    def train(self) -> torch.Tensor:
        if not self.schedule.due(self.memory):
            return NAN
        a, data = self.algorithm_spec, self.rollout_batch()
        n = data["advs"].shape[0]
        total, count = torch.zeros((), device=self.device), 0
        # one minibatch of the whole rollout needs no shuffle (its losses are means), and its
        # advantages, the same every epoch, are standardised once; the percentile scale moves
        # with every minibatch, as in the original
        whole = a.minibatch_size >= n
        eps = torch.tensor(self.clip_eps.val, device=self.device)
        once = whole and self.adv_scale is None
        if once:
            data["advs"] = self.normalize_advs(data["advs"])
        for _ in range(a.training_epoch):
            parts = [data] if whole else ({k: v[idx] for k, v in data.items()}
                                          for idx in torch.randperm(n, device=self.device).split(a.minibatch_size))
            for mb in parts:
                total += self.step_nets(*self.minibatch_loss_fn(mb, eps, normalize=not once))
                count += 1
        self.loss = total / count
        return self.loss

    def update(self) -> None:
        super().update()
        self.clip_eps.update(self.clock.frame)

    def metrics(self) -> dict[str, float]:
        return {**super().metrics(), "clip_eps": self.clip_eps.val}
