"""A trained net's gradient step (`NetOptim`), and optimiser steps without torch's per-call
Python where the kernels can be called directly (`optim_step`)."""

from __future__ import annotations

import math
from typing import Any

import torch
from torch import nn
from torch.optim import optimizer as _optimizer_module

from slm_lab.agent.net import net_util
from slm_lab.agent.net.base import NonFiniteError


class NetOptim:
    """One trained net with its optimiser and lr scheduler: `step(loss)` is one gradient step
    (as Tianshou's `optim.step(loss)`), which an algorithm calls for each of its named nets.

    With `global_net` (Hogwild "synced", A3C: Mnih et al. 2016) `optim` is the global net's
    optimiser: the net's gradients are handed to the global parameters, the optimiser steps
    them, and the net pulls the updated weights back.
    """

    def __init__(self, net: nn.Module, optim: torch.optim.Optimizer, lr_scheduler: Any, clock: Any,
                 clip_grad_val: float | None = None, global_net: nn.Module | None = None):
        self.net, self.optim, self.lr_scheduler, self.clock = net, optim, lr_scheduler, clock
        self.clip_grad_val = clip_grad_val
        self.global_net = global_net

    @property
    def params(self) -> list[nn.Parameter]:
        """The net's parameters, listed once by the net (a lazy net has them after its first forward)."""
        return self.net.param_list

    def step(self, loss: torch.Tensor, own_grads_only: bool = False) -> float:
        """Zero the gradients, backward, then `apply`; returns the grad norm before clipping.

        own_grads_only: backpropagate only into this net's parameters, for a loss that runs
        through other nets it does not train (SAC's actor loss through the critics).
        """
        self.zero_grad()
        loss.backward(inputs=self.params if own_grads_only else None)
        return self.apply(loss)

    def zero_grad(self) -> None:
        """Clear the net's gradients, and the global net's when synced."""
        for p in self.params:
            p.grad = None
        if self.global_net is not None:
            self.optim.zero_grad(set_to_none=True)

    def apply(self, loss: torch.Tensor) -> float:
        """Step on the gradients a backward pass left: clip, stop on a NaN or inf (before the
        weights change), Hogwild push, optimiser step, Hogwild pull, lr scheduler step, clock
        tick. Called alone after one backward pass of nets that share no parameter (a separate
        actor and critic); returns the grad norm before clipping."""
        grad_norm = net_util.clip_grad_norm(self.params, self.clip_grad_val)
        if not math.isfinite(grad_norm):
            loss_val = float(loss.detach())
            what, val = ("loss", loss_val) if not math.isfinite(loss_val) else ("gradient norm", grad_norm)
            raise NonFiniteError(f"{what} is {val} at optimiser step {self.clock.opt_step}")
        if self.global_net is not None:
            net_util.push_grads(self.net, self.global_net)
        optim_step(self.optim)
        if self.global_net is not None:
            net_util.copy(self.global_net, self.net)
        self.lr_scheduler.step()
        self.clock.tick_opt()
        return grad_norm


def step_jointly(steps: list[tuple[NetOptim, torch.Tensor]]) -> list[float]:
    """One gradient step of each (net, loss) from one backward pass of the losses' sum, for nets
    that share no parameter (a separate actor and critic, SAC's twin critics): each net gets the
    gradient of its own loss, as from its own `step`, in one autograd call. A compiled loss of
    several nets (SAC's `compile`) is one autograd node, whose saved tensors a first net's
    backward would free before the second's. Returns each net's grad norm before clipping."""
    for optim, _ in steps:
        optim.zero_grad()
    sum(loss for _, loss in steps).backward(inputs=[p for optim, _ in steps for p in optim.params])
    return [optim.apply(loss) for optim, loss in steps]


def optim_step(optim: torch.optim.Optimizer) -> None:
    """optim.step(); plain Adam and AdamW (fused) and RMSprop (foreach) run their kernels from here.

    torch's step regroups the tensors by device and dtype and walks its hooks on every call: on
    a CartPole [64, 64] MLP that is 37 of fused Adam's 63 µs and 21 of RMSprop's 81 µs (a DQN
    update is about 0.9 ms). The update is the kernels' that torch would run, bit for bit;
    anything else goes to optim.step().
    """
    groups = _direct_groups(optim)
    if groups is None:
        optim.step()
        return
    with torch.no_grad():  # as torch's step: in-place updates of leaf parameters
        for group, params, grads, states in groups:
            torch._foreach_add_([st["step"] for st in states], 1)
            _DIRECT[type(optim)][1](group, params, grads, states)
    # what torch's step wrapper records for its lr scheduler: a resumed or Hogwild worker's
    # optimiser (state before its first step) steps here first, and torch would warn of a
    # scheduler stepped before its optimiser
    optim._opt_called = True


def _adam(group: dict, params: list, grads: list, states: list) -> None:
    kernel = torch._fused_adamw_ if group["decoupled_weight_decay"] else torch._fused_adam_
    beta1, beta2 = group["betas"]
    kernel(params, grads, [st["exp_avg"] for st in states], [st["exp_avg_sq"] for st in states], [],
           [st["step"] for st in states], amsgrad=False, lr=group["lr"], beta1=beta1, beta2=beta2,
           weight_decay=group["weight_decay"], eps=group["eps"], maximize=False,
           grad_scale=None, found_inf=None)


def _rmsprop(group: dict, params: list, grads: list, states: list) -> None:
    """torch's _multi_tensor_rmsprop without momentum, centring or weight decay (Hinton's RMSprop)."""
    square_avgs, alpha = [st["square_avg"] for st in states], group["alpha"]
    torch._foreach_mul_(square_avgs, alpha)
    torch._foreach_addcmul_(square_avgs, grads, grads, value=1 - alpha)
    avg = torch._foreach_sqrt(square_avgs)
    torch._foreach_add_(avg, group["eps"])
    torch._foreach_addcdiv_(params, grads, avg, value=-group["lr"])


def _adam_group_ok(group: dict) -> bool:
    return group["fused"] and not group["amsgrad"] and not any(isinstance(b, torch.Tensor) for b in group["betas"])


def _rmsprop_group_ok(group: dict) -> bool:
    return group["foreach"] and not group["centered"] and group["momentum"] == 0 and group["weight_decay"] == 0


# the optimiser classes with a direct step: (which param groups qualify, the step)
_DIRECT = {torch.optim.Adam: (_adam_group_ok, _adam), torch.optim.AdamW: (_adam_group_ok, _adam),
           torch.optim.RMSprop: (_rmsprop_group_ok, _rmsprop)}
_PLAIN_KEYS = ("maximize", "capturable", "differentiable")


def _direct_groups(optim: torch.optim.Optimizer) -> list | None:
    """(group, params, grads, states) of each param group when the kernels can be called
    directly: a plain Adam/AdamW (fused) or RMSprop (foreach), no hooks, every parameter with a
    gradient and a state (after torch's first step), all on one device and dtype, a float lr;
    else None."""
    direct = _DIRECT.get(type(optim))
    if direct is None or optim._optimizer_step_pre_hooks or optim._optimizer_step_post_hooks \
            or getattr(optim, "grad_scale", None) is not None or getattr(optim, "found_inf", None) is not None:
        return None
    if _optimizer_module._global_optimizer_pre_hooks or _optimizer_module._global_optimizer_post_hooks:
        return None
    groups = []
    for group in optim.param_groups:
        if not direct[0](group) or any(group[k] for k in _PLAIN_KEYS) or isinstance(group["lr"], torch.Tensor):
            return None
        params = group["params"]
        grads = [p.grad for p in params]
        states = [optim.state.get(p) for p in params]
        first = params[0]
        if any(g is None for g in grads) or any(not st for st in states) or any(
                p.device != first.device or p.dtype != first.dtype for p in params):
            return None
        groups.append((group, params, grads, states))
    return groups
