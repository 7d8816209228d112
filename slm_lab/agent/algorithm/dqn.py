"""DQN family (book ch. 4 and 5): VanillaDQN, DQN with a target network, Double DQN.

    y = r + γ (1 − terminated) Q_eval(s', argmax_a' Q_select(s', a')),   L = loss_fn(Q(s, a), y)

| class      | Q_select   | Q_eval     | reference                  |
|------------|------------|------------|----------------------------|
| VanillaDQN | net        | net        | Mnih et al. 2013           |
| DQN        | target_net | target_net | Mnih et al. 2015           |
| DoubleDQN  | net        | target_net | van Hasselt et al. 2016    |

Truncated steps bootstrap from the final observation (Pardo et al. 2018); terminal ones do not.
With PrioritizedReplay the per-transition loss is weighted by the importance-sampling weights
and |y − Q(s, a)| becomes the new priorities.

Schedule keys keep the original lab's meaning (train_schedule.py): training is due every
`training_frequency` transitions (a vector step adds num_envs) after `training_start_step`
transitions are stored; each time, `training_iter` batches are sampled and each is trained on
`training_batch_iter` times. The target net is updated every `net.update_frequency` frames:
"replace" copies the net, "polyak" sets target ← polyak_coef · net + (1 − polyak_coef) · target.
"""

from __future__ import annotations

import torch
from pydantic import Field

from slm_lab.agent.algorithm.base import NAN, CompileSpec
from slm_lab.agent.algorithm.sarsa import SARSA
from slm_lab.agent.algorithm.target_net import TargetNets, target_copies
from slm_lab.agent.algorithm.train_schedule import TrainSchedule
from slm_lab.agent.net import net_util


class VanillaDQN(SARSA):
    """Q-learning with experience replay: the max over next actions of the same net."""

    class Spec(SARSA.Spec, CompileSpec):
        training_batch_iter: int = Field(1, ge=1)
        training_iter: int = Field(1, ge=1)
        training_start_step: int | None = Field(None, ge=0)  # None: memory batch_size

    def __init__(self, spec, memory, env, global_nets=None):
        super().__init__(spec, memory, env, global_nets)
        # elementwise, so that PER's importance-sampling weights can weigh each transition
        self.loss_fn = net_util.get_loss_fn({**spec.agent.net.loss_spec, "reduction": "none"})
        self.q_loss_fn = self.compiled(self.calc_q_loss)  # the target, both forwards and the loss

    def train_schedule(self) -> TrainSchedule:
        a = self.algorithm_spec
        return TrainSchedule.of(self.memory, a.training_frequency, a.training_start_step, a.training_iter,
                                a.training_batch_iter)

    @property
    def select_net(self) -> torch.nn.Module:
        return self.net

    @property
    def eval_net(self) -> torch.nn.Module:
        return self.net

    def calc_q_loss(self, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        """(loss, |TD error|) of a replay batch."""
        gamma = self.algorithm_spec.gamma
        q_sa = self.net(batch["states"]).gather(-1, batch["actions"].long().unsqueeze(-1)).squeeze(-1)
        with torch.no_grad():
            next_q = self.eval_net(batch["next_states"])
            if self.select_net is self.eval_net:
                next_q_max = next_q.amax(dim=-1)
            else:
                select = self.select_net(batch["next_states"]).argmax(dim=-1, keepdim=True)
                next_q_max = next_q.gather(-1, select).squeeze(-1)
            target = batch["rewards"] + gamma * (~batch["terminateds"]) * next_q_max
        losses = self.loss_fn(q_sa, target)
        weights = batch.get("weights")
        loss = losses.mean() if weights is None else (weights * losses).mean()
        return loss, (target - q_sa.detach()).abs()

    def train(self) -> torch.Tensor:
        if not self.schedule.due(self.memory):
            return NAN
        sched = self.schedule
        total = torch.zeros((), device=self.device)
        for batch in self.memory.sample_batches(sched.iters):
            batch = self.to_device(batch)
            for _ in range(sched.batch_iters):
                loss, td_error = self.q_loss_fn(batch)
                self.grad_norm = self.optims["net"].step(loss)
                total += loss.detach()
                if hasattr(self.memory, "update_priorities"):
                    self.memory.update_priorities(td_error)
        self.loss = total / (sched.iters * sched.batch_iters)
        return self.loss


class DQN(VanillaDQN):
    """DQN with a target network that both selects and evaluates the next action."""

    net_names = ("net", "target_net")

    def init_nets(self, net_spec, in_dim, out_dim: int) -> None:
        super().init_nets(net_spec, in_dim, out_dim)
        # not in self.nets: it has no optimiser, and it follows net in update()
        (self.target_net,) = target_copies([self.net], net_spec, in_dim, out_dim)
        self.targets = TargetNets([(self.net, self.target_net)], net_spec.update_type, net_spec.update_frequency,
                                  net_spec.polyak_coef)

    @property
    def select_net(self) -> torch.nn.Module:
        return self.target_net

    @property
    def eval_net(self) -> torch.nn.Module:
        return self.target_net

    def update(self) -> None:
        super().update()
        if self.targets.due(self.clock.frame, self.env.num_envs):
            self.targets.update()

    def state_dict(self) -> dict:
        return {**super().state_dict(), "target_net": self.target_net.state_dict()}

    def load_state_dict(self, state: dict) -> None:
        super().load_state_dict(state)
        self.target_net.load_state_dict(state["target_net"])

    def save(self, prepath: str) -> None:
        super().save(prepath)
        net_util.save(self.target_net, f"{prepath}_target_net_model.pt")

    def load(self, prepath: str) -> None:
        super().load(prepath)
        net_util.load(self.target_net, f"{prepath}_target_net_model.pt")


class DoubleDQN(DQN):
    """The online net selects the next action and the target net evaluates it."""

    @property
    def select_net(self) -> torch.nn.Module:
        return self.net
