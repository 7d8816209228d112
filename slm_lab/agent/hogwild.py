"""Hogwild! parallel training (book ch. 8): one global agent trained by every session.

Recht et al. 2011 (Hogwild!) and Mnih et al. 2016 (A3C): the sessions of a trial are workers
that update one set of global nets lock-free, each from its own env. `meta.distributed`:
- "shared": every worker's algorithm uses the global nets themselves; its backward pass fills
  its own (process-local) gradients and the shared optimiser steps the shared weights.
- "synced": every worker keeps a local copy; after each backward pass it hands its gradients
  to the global nets, the shared optimiser steps them and the worker pulls the weights back.
In both, the optimiser state is shared too (the original lab's GlobalAdam / GlobalRMSprop,
here any optimiser), so A3C, DPPO and async SAC come from specs alone.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import torch
from torch import nn

from slm_lab.agent.net import net_util
from slm_lab.lib.error import LabError


@dataclass
class GlobalNets:
    """The global agent's trained nets and optimisers, keyed like `Algorithm.nets`.

    Built once by the trial, in shared memory, and handed to each worker process (pickled in
    one piece, so every optimiser still holds its net's parameters on the other side).
    """

    mode: Literal["shared", "synced"]
    nets: dict[str, nn.Module]
    optims: dict[str, torch.optim.Optimizer]

    @classmethod
    def from_algorithm(cls, algorithm, mode: Literal["shared", "synced"]) -> GlobalNets:
        """Move an algorithm's nets and optimiser state to shared memory and keep them."""
        optims = {name: step.optim for name, step in algorithm.optims.items()}
        for name, net in algorithm.nets.items():
            if net.device.type != "cpu":
                raise LabError(f"meta.distributed '{mode}' shares nets through CPU memory, but net "
                               f"'{name}' is on {net.device}: set agent.net.gpu false")
            net.share_memory()
        for optim in optims.values():
            share_optim_state(optim)
        return cls(mode, dict(algorithm.nets), optims)

    def attach(self, name: str, local: nn.Module) -> tuple[nn.Module, torch.optim.Optimizer, nn.Module | None]:
        """(net, optimiser, global net to sync with) a worker's algorithm trains as its net `name`.

        "shared" returns the global net itself and no net to sync with; "synced" returns
        `local`, now a copy of the global net, and the global net, to which its `NetOptim`
        pushes the gradients and from which it pulls the weights.
        """
        if name not in self.nets:
            raise LabError(f"no global net '{name}' to attach (global nets: {sorted(self.nets)})")
        if self.mode == "shared":
            return self.nets[name], self.optims[name], None
        net_util.copy(self.nets[name], local)
        return local, self.optims[name], self.nets[name]


@torch.no_grad()
def share_optim_state(optim: torch.optim.Optimizer) -> None:
    """Create the optimiser's per-parameter state now and put it all in shared memory.

    torch optimisers create their state lazily at the first step, in whichever process takes
    it. A step on zero gradients (weight decay off) creates the missing state here (state a
    resume restored is kept); weights and step counts are then reset, so the first real step
    is the optimiser's first. An optimiser whose fresh state is not zero (NAdam's mu_product)
    cannot be made fresh this way: an error. Updates are in place, so they stay shared.
    """
    params = [p for group in optim.param_groups for p in group["params"]]
    fresh = [p for p in params if not optim.state.get(p)]
    if fresh:
        _zero_grad_step(optim, fresh)
    for p in params:
        for value in optim.state.get(p, {}).values():
            if torch.is_tensor(value):
                value.share_memory_()
    if hasattr(optim, "share_memory"):  # optimisers with state of their own (Lookahead)
        optim.share_memory()


def _zero_grad_step(optim: torch.optim.Optimizer, params: list[torch.Tensor]) -> None:
    """One optimiser step that only creates the state of `params`, then undoes its effects."""
    weights = [p.detach().clone() for p in params]
    decays = [group.get("weight_decay") for group in optim.param_groups]
    for group in optim.param_groups:
        if "weight_decay" in group:
            group["weight_decay"] = 0.0
        for p in group["params"]:
            p.grad = None  # parameters with restored state sit this step out
    for p in params:
        p.grad = torch.zeros_like(p)
    optim.step()
    for group, decay in zip(optim.param_groups, decays):
        if decay is not None:
            group["weight_decay"] = decay
    for p, w in zip(params, weights):
        p.copy_(w)
        p.grad = None
        for key, value in optim.state[p].items():
            if key == "step" and torch.is_tensor(value):
                value.zero_()
            elif torch.is_tensor(value) and value.any():
                raise LabError(f"optimiser {type(optim).__name__} cannot be shared by Hogwild workers "
                               f"(its state '{key}' does not start at zero): use Adam, RMSprop, RAdam or SGD")
