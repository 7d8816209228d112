"""Advantage Actor-Critic, A2C (Mnih et al. 2016; book ch. 6, Algorithm 6.1).

    L = policy_loss_coef · (−E[A_t log π(a_t|s_t)]) − β H[π] + val_loss_coef · loss_fn(V(s_t), V_t^tar)

Advantages come from GAE when `lam` is set (Schulman et al. 2016), else from n-step returns
over `num_step_returns` steps (the rollout length), else from the returns over the memory's
batch (Monte Carlo with an episodic memory). Every target bootstraps from V of the true final
observation at a truncation and stops at a termination (math_util.calc_nstep_returns/calc_gaes).

`net.shared`: one net with a value head beside the policy heads, trained on the summed loss;
else a separate critic net with its own optimiser. Keys actor_X / critic_X of the net spec set X
for the actor / critic (critic_optim_spec, actor_arc); with `use_same_optim` the critic takes the
actor's (net.base.actor_critic_specs).
"""

from __future__ import annotations

from typing import Literal

import numpy as np
import torch

from slm_lab.agent.algorithm import policy_util
from slm_lab.agent.algorithm.base import NAN, Algorithm, CompileSpec
from slm_lab.agent.algorithm.reinforce import Reinforce
from slm_lab.agent.algorithm.train_schedule import TrainSchedule
from slm_lab.agent.net import net_util
from slm_lab.agent.net.base import actor_critic_specs
from slm_lab.agent.net.optim_step import step_jointly
from slm_lab.lib import math_util


class RunningStd:
    """Running std of value targets (Welford/Chan merge per batch): VecNormalize-style scaling.

    Targets and predictions are divided by max(std, 1) and clipped, so the critic's loss has a
    stable scale however large the returns are (the original's normalize_v_targets).
    """

    def __init__(self, clip: float = 10.0):
        self.count, self.mean, self.m2, self.clip = 0, 0.0, 0.0, clip

    def update(self, x: torch.Tensor) -> None:
        n, mean = x.numel(), float(x.mean())
        delta, total = mean - self.mean, self.count + n
        self.m2 += float(((x - mean) ** 2).sum()) + delta ** 2 * self.count * n / total
        self.mean += delta * n / total
        self.count = total

    def normalize(self, x: torch.Tensor) -> torch.Tensor:
        std = max(np.sqrt(self.m2 / max(self.count, 1)), 1.0)
        return (x / std).clamp(-self.clip, self.clip)

    def state_dict(self) -> dict[str, float]:
        return {"count": self.count, "mean": self.mean, "m2": self.m2}

    def load_state_dict(self, state: dict[str, float]) -> None:
        self.count, self.mean, self.m2 = state["count"], state["mean"], state["m2"]


class PercentileScale:
    """DreamerV3's advantage scale (Hafner et al. 2023), the original's normalize_advantages
    "percentile": each batch moves EMAs of its 5th and 95th percentiles (from 0, decay 0.99),
    then is divided by max(1, P95 − P5). Not centred, and small advantages stay as they are.
    """

    def __init__(self, decay: float = 0.99):
        self.decay, self.p5, self.p95 = decay, 0.0, 0.0

    def __call__(self, advs: torch.Tensor) -> torch.Tensor:
        p5, p95 = torch.quantile(advs.detach().flatten().float(), advs.new_tensor([0.05, 0.95]).float()).tolist()
        self.p5 = self.decay * self.p5 + (1 - self.decay) * p5
        self.p95 = self.decay * self.p95 + (1 - self.decay) * p95
        return advs / max(1.0, self.p95 - self.p5)

    def state_dict(self) -> dict[str, float]:
        return {"p5": self.p5, "p95": self.p95}

    def load_state_dict(self, state: dict[str, float]) -> None:
        self.p5, self.p95 = state["p5"], state["p95"]


class ActorCritic(Algorithm):
    class Spec(Reinforce.Spec, CompileSpec):  # REINFORCE's keys too, as in the original (center_return is unread)
        lam: float | None = None
        num_step_returns: int | None = None
        policy_loss_coef: float = 1.0
        val_loss_coef: float = 1.0
        # standardised per batch as both generations of the original lab do ("standardize" = true);
        # "percentile": scaled by PercentileScale (v5)
        normalize_advantages: bool | Literal["standardize", "percentile"] = True
        normalize_v_targets: bool = False
        symlog: bool = False  # the critic learns symlog(V) (DreamerV3), for large returns

    def __init__(self, spec, memory, env, global_nets=None):
        super().__init__(spec, memory, env, global_nets)
        a = self.algorithm_spec
        self.shared = spec.agent.net.shared
        self._build_nets(spec.agent.net, env)
        self.entropy_coef = policy_util.Schedule(a.entropy_coef_spec, default=0.0)
        self.explore_var = policy_util.Schedule(a.explore_var_spec, default=float("nan"))
        self.entropy_bonus = policy_util.EntropyBonus(self.entropy_coef)
        self.v_norm = RunningStd() if a.normalize_v_targets else None
        self.adv_scale = PercentileScale() if a.normalize_advantages == "percentile" else None
        self.loss_fn = net_util.get_loss_fn(spec.agent.net.loss_spec)
        self.batch_loss_fn = self.compiled(self.calc_batch_loss)  # the nets' forwards, targets and losses

    def train_schedule(self) -> TrainSchedule:
        """On a memory of vector steps, a rollout of num_step_returns steps when given."""
        a = self.algorithm_spec
        every = (a.num_step_returns or a.training_frequency) if self.memory.unit == "step" else a.training_frequency
        return TrainSchedule.of(self.memory, every)

    def _build_nets(self, net_spec, env) -> None:
        pd_dim = policy_util.get_pdparam_dim(self.algorithm_spec.action_pdtype, env.action_space)
        pd_dims = pd_dim if isinstance(pd_dim, list) else [pd_dim]
        actor_spec, critic_spec = actor_critic_specs(net_spec)
        if self.shared:
            self.net = self.add_net("net", actor_spec, env.state_dim, [*pd_dims, 1])
        else:
            self.net = self.add_net("net", actor_spec, env.state_dim, pd_dim)
            self.critic_net = self.add_net("critic_net", critic_spec, env.state_dim, 1)

    def forward(self, states: torch.Tensor) -> tuple[torch.Tensor | list[torch.Tensor], torch.Tensor]:
        """(pdparam, raw value output) for a batch of states; one pass when the net is shared."""
        if self.shared:
            out = self.net(states)
            pdparam = out[0] if len(out) == 2 else out[:-1]
            return pdparam, out[-1].squeeze(-1)
        return self.net(states), self.critic_net(states).squeeze(-1)

    def calc_v(self, states: torch.Tensor) -> torch.Tensor:
        """V(s) in return units."""
        raw = self.net(states)[-1].squeeze(-1) if self.shared else self.critic_net(states).squeeze(-1)
        return self._to_value(raw)

    def _to_value(self, raw: torch.Tensor) -> torch.Tensor:
        return math_util.symexp(raw) if self.algorithm_spec.symlog else raw

    def act(self, state: np.ndarray) -> np.ndarray:
        a = self.algorithm_spec
        with net_util.acting_mode(self.device):
            x = self.as_input(state)
            pdparam = self.forward(x)[0] if self.shared else self.net(x)
            action = policy_util.sample_action(
                a.action_policy, a.action_pdtype, self.env.action_space, pdparam, self.explore_var.val)
            return action.cpu().numpy()

    @staticmethod
    def boot_rows(batch: dict[str, torch.Tensor]) -> torch.Tensor:
        """The (T, num_envs) steps whose s'_t is not the next row's state: the truncated steps
        (s'_t is the final observation) and the batch's last step."""
        own = batch["truncateds"].clone()
        own[-1] = True
        return own

    @torch.no_grad()
    def calc_boot_v(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        """V(s'_t) at the boot_rows, 0 elsewhere: a forward pass over those rows only, whose
        count depends on the data (so it runs before, not inside, a compiled loss)."""
        own = self.boot_rows(batch)
        boot_v = torch.zeros_like(batch["rewards"])
        boot_v[own] = self.calc_v(batch["next_states"][own]).to(boot_v.dtype)
        return boot_v

    @staticmethod
    def calc_next_v(batch: dict[str, torch.Tensor], v_preds: torch.Tensor, boot_v: torch.Tensor) -> torch.Tensor:
        """V(s'_t) over a (T, num_envs) batch: within an episode s'_t is s_{t+1}, whose value is
        v_preds[t + 1]; boot_v at the boot_rows. At a termination V(s'_t) is masked out by the
        targets, so the next row's value is harmless."""
        shifted = torch.cat([v_preds[1:], boot_v[-1:]])
        return torch.where(ActorCritic.boot_rows(batch), boot_v, shifted)

    @torch.no_grad()
    def calc_advs_v_targets(self, batch: dict[str, torch.Tensor], v_preds: torch.Tensor,
                            boot_v: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Advantages and value targets over a (T, num_envs) batch (see the module docstring)."""
        a = self.algorithm_spec
        next_v = self.calc_next_v(batch, v_preds, boot_v)
        r, term, trunc = batch["rewards"], batch["terminateds"], batch["truncateds"]
        if a.lam is not None:
            advs = math_util.calc_gaes(r, term, trunc, v_preds, next_v, a.gamma, a.lam)
            return advs, advs + v_preds
        v_targets = math_util.calc_nstep_returns(r, term, trunc, next_v, a.gamma)
        return v_targets - v_preds, v_targets

    def normalize_advs(self, advs: torch.Tensor) -> torch.Tensor:
        """The batch's advantages as normalize_advantages says: standardised, percentile-scaled or raw."""
        if self.adv_scale is not None:
            return self.adv_scale(advs)
        return math_util.standardize(advs) if self.algorithm_spec.normalize_advantages else advs

    def calc_policy_loss(self, pd, actions: torch.Tensor, advs: torch.Tensor) -> torch.Tensor:
        """−policy_loss_coef · E[A log π(a|s)] − β H[π] (book eq. 6.13, with the entropy bonus)."""
        a = self.algorithm_spec
        advs = self.normalize_advs(advs)
        return -a.policy_loss_coef * (pd.log_prob(actions) * advs).mean() - self.entropy_bonus(pd)

    def calc_val_loss(self, raw_v: torch.Tensor, v_targets: torch.Tensor) -> torch.Tensor:
        """val_loss_coef · loss_fn(V(s), V^tar), in symlog or running-std units when asked."""
        a = self.algorithm_spec
        if a.symlog:
            v_targets = math_util.symlog(v_targets)
        if self.v_norm is not None:
            self.v_norm.update(v_targets)
            raw_v, v_targets = self.v_norm.normalize(raw_v), self.v_norm.normalize(v_targets)
        return a.val_loss_coef * self.loss_fn(raw_v, v_targets)

    def update(self) -> None:
        self.entropy_coef.update(self.clock.frame)
        self.explore_var.update(self.clock.frame)

    def metrics(self) -> dict[str, float]:
        return {**super().metrics(), **self.entropy_bonus.metrics(), "explore_var": self.explore_var.val}

    def state_dict(self) -> dict:
        """Also the running statistics of the value-target and advantage normalisers."""
        stats = {k: getattr(self, k).state_dict() for k in ("v_norm", "adv_scale") if getattr(self, k)}
        return {**super().state_dict(), "normalizers": stats}

    def load_state_dict(self, state: dict) -> None:
        super().load_state_dict(state)
        for k, v in state.get("normalizers", {}).items():  # none in checkpoints of older runs
            getattr(self, k).load_state_dict(v)

    def sample(self) -> dict[str, torch.Tensor]:
        """The on-policy batch, (T, num_envs, ...) tensors on the CPU."""
        return self.memory.sample()

    def train(self) -> torch.Tensor:
        if not self.schedule.due(self.memory):
            return NAN
        batch = self.to_device(self.sample())
        self.loss = self.step_nets(*self.batch_loss_fn(batch, self.calc_boot_v(batch)))
        return self.loss

    def calc_batch_loss(self, batch: dict[str, torch.Tensor],
                        boot_v: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(policy loss, value loss) of the batch: one forward pass over its states gives the
        policy, V(s) for the value loss and, detached, for the advantages and targets."""
        valid = batch.get("valid")  # an episodic memory's steps of finished episodes
        pdparam, raw_v = self.forward(batch["states"])
        advs, v_targets = self.calc_advs_v_targets(batch, self._to_value(raw_v.detach()), boot_v)
        actions = batch["actions"]
        if valid is not None:
            pdparam = [p[valid] for p in pdparam] if isinstance(pdparam, list) else pdparam[valid]
            raw_v, advs, v_targets, actions = raw_v[valid], advs[valid], v_targets[valid], actions[valid]
        pd = policy_util.init_action_pd(self.algorithm_spec.action_pdtype, self.env.action_space, pdparam)
        return self.calc_policy_loss(pd, actions, advs), self.calc_val_loss(raw_v, v_targets)

    def step_nets(self, policy_loss: torch.Tensor, val_loss: torch.Tensor) -> torch.Tensor:
        """One optimiser step: on the summed loss for a shared net, else one per net."""
        loss = policy_loss + val_loss
        if self.shared:
            self.grad_norm = self.optims["net"].step(loss)
        else:
            self.grad_norm, _ = step_jointly([(self.optims["net"], policy_loss), (self.optims["critic_net"], val_loss)])
        return loss.detach()
