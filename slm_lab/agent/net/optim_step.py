"""Optimiser steps without torch's per-call Python where the kernel can be called directly."""

from __future__ import annotations

import torch
from torch.optim import optimizer as _optimizer_module


def optim_step(optim: torch.optim.Optimizer) -> None:
    """optim.step(); torch's fused Adam and AdamW run their kernel straight from here.

    torch's step regroups the tensors by device and dtype and walks its hooks on every call:
    60 µs of Python on a small net, as long as the kernel itself (a DQN update on CartPole's MLP
    is 1 ms). The update is the kernel's, bit for bit; anything else goes through optim.step().
    """
    groups = _fused_adam_groups(optim)
    if groups is None:
        optim.step()
        return
    for group, params, grads, states in groups:
        steps = [st["step"] for st in states]
        torch._foreach_add_(steps, 1)
        kernel = torch._fused_adamw_ if group["decoupled_weight_decay"] else torch._fused_adam_
        beta1, beta2 = group["betas"]
        kernel(params, grads, [st["exp_avg"] for st in states], [st["exp_avg_sq"] for st in states], [],
               steps, amsgrad=False, lr=group["lr"], beta1=beta1, beta2=beta2,
               weight_decay=group["weight_decay"], eps=group["eps"], maximize=False,
               grad_scale=None, found_inf=None)


_FUSED_ADAMS = (torch.optim.Adam, torch.optim.AdamW)
_PLAIN_KEYS = ("amsgrad", "maximize", "capturable", "differentiable")


def _fused_adam_groups(optim: torch.optim.Optimizer) -> list | None:
    """(group, params, grads, states) of each param group when the kernel can be called
    directly: fused plain Adam/AdamW, no hooks, every parameter with a gradient and a state
    (after torch's first step), all on one device and dtype, float lr and betas; else None."""
    if type(optim) not in _FUSED_ADAMS or optim._optimizer_step_pre_hooks or optim._optimizer_step_post_hooks \
            or getattr(optim, "grad_scale", None) is not None or getattr(optim, "found_inf", None) is not None:
        return None
    if _optimizer_module._global_optimizer_pre_hooks or _optimizer_module._global_optimizer_post_hooks:
        return None
    groups = []
    for group in optim.param_groups:
        if not group["fused"] or any(group[k] for k in _PLAIN_KEYS) or isinstance(group["lr"], torch.Tensor) \
                or any(isinstance(b, torch.Tensor) for b in group["betas"]):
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
