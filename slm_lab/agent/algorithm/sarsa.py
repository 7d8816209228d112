"""SARSA (Rummery & Niranjan 1994; book ch. 3, Algorithm 3.1) with a Q-network.

    y_t = r_t + γ (1 − terminated_t) Q(s_{t+1}, a_{t+1}),   L = loss_fn(Q(s_t, a_t), y_t)

On-policy: a_{t+1} is the action the policy took next, read from the (time, env) batch. Where
it is not in the batch — the batch's last step, or an episode cut by a time limit, whose next
action was taken in the reset state — it is drawn from the current policy at s_{t+1}, which is
the distribution the true a_{t+1} comes from. Terminal steps do not bootstrap; truncated ones do,
from the final observation.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
import torch
from pydantic import model_validator

from slm_lab.agent.algorithm import policy_util
from slm_lab.agent.algorithm.base import NAN, Algorithm, AlgorithmSpec
from slm_lab.agent.net import net_util
from slm_lab.lib.error import LabError


class SARSA(Algorithm):
    net_names: ClassVar[tuple[str, ...]] = ("net",)

    class Spec(AlgorithmSpec):
        action_pdtype: str = "Argmax"
        action_policy: str = "epsilon_greedy"

        @model_validator(mode="after")
        def _check_explore_var(self):
            if self.action_policy in ("epsilon_greedy", "boltzmann") and self.explore_var_spec is None:
                raise ValueError(f"action_policy '{self.action_policy}' needs explore_var_spec "
                                 f"(the {'epsilon' if self.action_policy == 'epsilon_greedy' else 'tau'} schedule)")
            return self

    def __init__(self, spec, memory, env, global_nets=None):
        super().__init__(spec, memory, env, global_nets)
        if not env.is_discrete:
            raise LabError(f"{type(self).__name__} needs a Discrete action space, got {env.action_space}")
        self.explore_var = policy_util.Schedule(self.algorithm_spec.explore_var_spec, default=float("nan"))
        self.init_nets(spec.agent.net, env.state_dim, env.action_dim)
        self.loss_fn = net_util.get_loss_fn(spec.agent.net.loss_spec)

    def init_nets(self, net_spec, in_dim, out_dim: int) -> None:
        self.net = self.add_net("net", net_spec, in_dim, out_dim)

    def policy(self, q: torch.Tensor) -> torch.Tensor:
        """Actions of the action policy over Q-values (epsilon_greedy, boltzmann...)."""
        a = self.algorithm_spec
        return policy_util.sample_action(a.action_policy, a.action_pdtype, self.env.action_space,
                                         q, self.explore_var.val)

    def act(self, state: np.ndarray) -> np.ndarray:
        with net_util.acting_mode(self.device):
            q = self.net(self.as_input(state))
            return self.policy(q).cpu().numpy()

    def next_actions(self, batch: dict[str, torch.Tensor], next_q: torch.Tensor) -> torch.Tensor:
        """a_{t+1} from the batch (T, num_envs); from the policy where the batch does not have it."""
        actions = batch["actions"]
        shifted = torch.empty_like(actions)
        shifted[:-1] = actions[1:]
        missing = batch["truncateds"].clone()
        missing[-1] = True
        return torch.where(missing, self.policy(next_q), shifted)

    def calc_q_loss(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        gamma = self.algorithm_spec.gamma
        q = self.net(batch["states"])
        q_sa = q.gather(-1, batch["actions"].long().unsqueeze(-1)).squeeze(-1)
        with torch.no_grad():
            next_q = self.net(batch["next_states"])
            next_q_sa = next_q.gather(-1, self.next_actions(batch, next_q).long().unsqueeze(-1)).squeeze(-1)
            target = batch["rewards"] + gamma * (~batch["terminateds"]) * next_q_sa
        return self.loss_fn(q_sa, target)

    def train(self) -> torch.Tensor:
        if not self.schedule.due(self.memory):
            return NAN
        batch = self.to_device(self.memory.sample())
        loss = self.calc_q_loss(batch)
        self.grad_norm = self.optims["net"].step(loss)
        self.loss = loss.detach()
        return self.loss

    def update(self) -> None:
        self.explore_var.update(self.clock.frame)

    def metrics(self) -> dict[str, float]:
        return {**super().metrics(), "explore_var": self.explore_var.val}
