"""REINFORCE (Williams 1992; book ch. 2, Algorithm 2.1) with an optional baseline.

    ∇J(θ) ≈ Σ_t R_t(τ) ∇ log π_θ(a_t | s_t),   R_t = Σ_{t'≥t} γ^{t'-t} r_{t'}

`center_return` subtracts the batch mean of R_t (the book's simple baseline, §2.5.1); an
entropy bonus weighted by the `entropy_coef_spec` schedule encourages exploration.
"""

from __future__ import annotations

import numpy as np
import torch

from slm_lab.agent.algorithm import policy_util
from slm_lab.agent.algorithm.base import NAN, Algorithm, AlgorithmSpec
from slm_lab.agent.net import net_util
from slm_lab.lib import math_util
from slm_lab.spec.base import ScheduleSpec


class Reinforce(Algorithm):
    class Spec(AlgorithmSpec):
        center_return: bool = False
        entropy_coef_spec: ScheduleSpec | None = None

    def __init__(self, spec, memory, env, global_nets=None):
        super().__init__(spec, memory, env, global_nets)
        a = self.algorithm_spec
        out_dim = policy_util.get_pdparam_dim(a.action_pdtype, env.action_space)
        self.net = self.add_net("net", spec.agent.net, env.state_dim, out_dim)
        self.entropy_coef = policy_util.Schedule(a.entropy_coef_spec, default=0.0)
        self.explore_var = policy_util.Schedule(a.explore_var_spec, default=float("nan"))
        self.entropy_bonus = policy_util.EntropyBonus(self.entropy_coef)

    def act(self, state: np.ndarray) -> np.ndarray:
        a = self.algorithm_spec
        with net_util.acting_mode(self.device):
            pdparam = self.net(self.as_input(state))
            action = policy_util.sample_action(
                a.action_policy, a.action_pdtype, self.env.action_space, pdparam, self.explore_var.val)
            return action.cpu().numpy()

    def train(self) -> torch.Tensor:
        if not self.schedule.due(self.memory):
            return NAN
        a, batch = self.algorithm_spec, self.to_device(self.memory.sample())
        valid = batch.get("valid", torch.ones_like(batch["dones"]))  # steps of finished episodes
        rets = math_util.calc_returns(batch["rewards"], batch["dones"], a.gamma)[valid]
        if a.center_return:
            rets = math_util.center(rets)
        pd = policy_util.init_action_pd(a.action_pdtype, self.env.action_space, self.net(batch["states"][valid]))
        policy_loss = -(pd.log_prob(batch["actions"][valid]) * rets).mean()
        loss = policy_loss - self.entropy_bonus(pd)
        self.grad_norm = self.optims["net"].step(loss)
        self.loss = loss.detach()
        return self.loss

    def update(self) -> None:
        self.entropy_coef.update(self.clock.frame)
        self.explore_var.update(self.clock.frame)

    def metrics(self) -> dict[str, float]:
        return {**super().metrics(), **self.entropy_bonus.metrics(), "explore_var": self.explore_var.val}
