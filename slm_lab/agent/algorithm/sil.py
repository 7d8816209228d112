"""Self-Imitation Learning (Oh et al. 2018) on top of A2C (SIL) and PPO (PPOSIL).

After each on-policy update, `training_iter` batches from the SIL replay of finished
transitions are each trained `training_batch_iter` times on (eq. 2-3 of the paper):

    L^sil_policy = −E[log π(a|s) · max(R − V(s), 0)]       (R: the episode's discounted return)
    L^sil_value  = ½ E[max(R − V(s), 0)²]
    L^sil        = sil_policy_loss_coef · L^sil_policy + sil_val_loss_coef · L^sil_value

so only actions that did better than expected are imitated. The replay's keys (batch_size,
max_size, use_cer) sit in the spec's memory section beside the on-policy memory's name.
"""

from __future__ import annotations

import torch
from pydantic import Field

from slm_lab.agent.algorithm import policy_util
from slm_lab.agent.algorithm.actor_critic import ActorCritic
from slm_lab.agent.algorithm.base import NAN
from slm_lab.agent.algorithm.ppo import PPO
from slm_lab.agent.memory.sil import SILReplay


def sil_losses(log_probs: torch.Tensor, v_preds: torch.Tensor, rets: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(L^sil_policy, L^sil_value) with the clipped advantage max(R − V, 0)."""
    clipped_advs = (rets - v_preds).clamp(min=0.0)
    return -(log_probs * clipped_advs.detach()).mean(), 0.5 * clipped_advs.pow(2).mean()


class SelfImitation:
    """SIL's replay and updates for an actor-critic (SIL on A2C, PPOSIL on PPO): the on-policy
    batches' finished episodes enter the replay, and after each on-policy update `train` adds
    the SIL updates once the replay holds a batch."""

    def __init__(self, algorithm: ActorCritic):
        self.algorithm = algorithm
        self.replay = SILReplay(algorithm.spec.agent.memory, algorithm.algorithm_spec.gamma)

    def add(self, batch: dict[str, torch.Tensor]) -> None:
        valid = batch.get("valid")  # an episodic memory re-sends its unfinished steps later
        self.replay.add(batch, None if valid is None else valid.sum(0).numpy())

    def train(self, loss: torch.Tensor) -> torch.Tensor:
        """The on-policy update's loss, plus the mean SIL loss over training_iter replay batches
        (each trained training_batch_iter times) when the replay holds a batch."""
        if not self.replay.ready:
            return loss
        alg = self.algorithm
        a, total = alg.algorithm_spec, torch.zeros((), device=alg.device)
        for _ in range(a.training_iter):
            batch = alg.to_device(self.replay.sample())
            for _ in range(a.training_batch_iter):
                pdparam, raw_v = alg.forward(batch["states"])
                pd = policy_util.init_action_pd(a.action_pdtype, alg.env.action_space, pdparam)
                policy_loss, val_loss = sil_losses(pd.log_prob(batch["actions"]), alg._to_value(raw_v), batch["rets"])
                total += alg.step_nets(a.sil_policy_loss_coef * policy_loss, a.sil_val_loss_coef * val_loss)
        return loss + total / a.training_iter


class SIL(ActorCritic):
    """A2C's update on the on-policy batch, then SIL's from the replay."""

    class Spec(ActorCritic.Spec):
        sil_policy_loss_coef: float = 1.0
        sil_val_loss_coef: float = 1.0
        training_iter: int = Field(1, ge=1)
        training_batch_iter: int = Field(1, ge=1)

    def __init__(self, spec, memory, env, global_nets=None):
        super().__init__(spec, memory, env, global_nets)
        self.sil = SelfImitation(self)

    def sample(self) -> dict[str, torch.Tensor]:
        """The on-policy batch; its finished episodes also enter the SIL replay."""
        batch = super().sample()
        self.sil.add(batch)
        return batch

    def train(self) -> torch.Tensor:
        if not self.schedule.due(self.memory):
            return NAN
        self.loss = self.sil.train(super().train())
        return self.loss


class PPOSIL(PPO):
    """PPO's clipped update on the rollout, then SIL's from the replay."""

    class Spec(PPO.Spec, SIL.Spec):  # the keys only: the algorithm's one parent is PPO
        pass

    def __init__(self, spec, memory, env, global_nets=None):
        super().__init__(spec, memory, env, global_nets)
        self.sil = SelfImitation(self)

    def sample(self) -> dict[str, torch.Tensor]:
        """The rollout; its finished episodes also enter the SIL replay."""
        batch = super().sample()
        self.sil.add(batch)
        return batch

    def train(self) -> torch.Tensor:
        if not self.schedule.due(self.memory):
            return NAN
        self.loss = self.sil.train(super().train())
        return self.loss
