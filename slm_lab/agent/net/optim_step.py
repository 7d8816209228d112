"""Optimiser steps without torch's per-call Python where the kernels can be called directly."""

from __future__ import annotations

import torch
from torch.optim import optimizer as _optimizer_module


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
