"""The Algorithm interface (docs/ARCHITECTURE.md §7): act, train, update, save, load."""

from __future__ import annotations

import os
import shutil
from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import TYPE_CHECKING, ClassVar

import numpy as np
import torch
from pydantic import field_validator

from slm_lab.agent.algorithm.train_schedule import TrainSchedule
from slm_lab.agent.net.optim_step import NetOptim
from slm_lab.spec.base import ScheduleSpec, SpecModel

if TYPE_CHECKING:
    from slm_lab.agent.hogwild import GlobalNets
    from slm_lab.agent.memory.base import Memory
    from slm_lab.env.base import Env


NAN = torch.tensor(float("nan"))  # the loss of a step that did not train; shared, never written


class AlgorithmSpec(SpecModel):
    """Keys shared by the book's algorithms; each algorithm's `Spec` adds its own."""

    name: str
    action_pdtype: str = "default"
    action_policy: str = "default"
    explore_var_spec: ScheduleSpec | None = None
    gamma: float = 0.99
    training_frequency: int = 1


def has_cpp_compiler() -> bool:
    """Whether torch.compile's CPU backend finds a C++ compiler: $CXX, g++, c++ or clang++."""
    return any(shutil.which(cxx) for cxx in (os.environ.get("CXX", "g++"), "c++", "clang++"))


class CompileSpec(SpecModel):
    """The `compile` key of the algorithms whose loss can be one torch.compile graph (`Algorithm.compiled`)."""

    # the loss (its forwards, and so its backward) as one graph: fewer, fused kernels where
    # launching them is the cost; paid for by a compile at the first step, and one more the
    # first time a decaying coefficient moves (and where it reaches 0); statistics kept in
    # Python (percentile advantages, normalize_v_targets) run between graphs; rounding
    # differs from eager (README, Benchmarks)
    compile: bool = False

    @field_validator("compile")
    @classmethod
    def _cpp_compiler(cls, value: bool) -> bool:
        """torch.compile's CPU backend builds C++: say so at load, not at the first update."""
        if value and not has_cpp_compiler():
            raise ValueError("torch.compile needs a C++ compiler (g++, c++ or clang++ on PATH, or $CXX); "
                             "none found: install one, or set compile: false")
        return value


class Algorithm(ABC):
    """Owns the nets of one agent and their optimiser steps.

    Every trained net is registered in `self.nets`, and its `NetOptim` (optimiser, lr scheduler
    and gradient step: `self.optims[name].step(loss)`) in `self.optims`, keyed alike, so that
    save, load, resume and Hogwild sharing find them all in one place. With `global_nets` (a
    Hogwild worker) each trained net is attached to the global net of its name
    (slm_lab/agent/hogwild.py).
    """

    Spec: ClassVar[type[AlgorithmSpec]] = AlgorithmSpec

    def __init__(self, spec, memory: Memory, env: Env, global_nets: GlobalNets | None = None):
        self.spec = spec  # the full canonical spec (agent.algorithm is an instance of Spec)
        self.algorithm_spec = spec.agent.algorithm
        self.memory = memory
        self.env = env
        self.clock = env.clock
        self.global_nets = global_nets
        self.nets: dict[str, torch.nn.Module] = {}
        self.optims: dict[str, NetOptim] = {}
        self.loss = NAN
        self.grad_norm = NAN
        self.schedule = self.train_schedule()

    def train_schedule(self) -> TrainSchedule:
        """When to train: every `training_frequency` of the memory's unit (train_schedule.py);
        an algorithm with other keys for it (time_horizon, training_iter) overrides this."""
        return TrainSchedule.of(self.memory, self.algorithm_spec.training_frequency)

    def add_net(self, name: str, net_spec, in_dim, out_dim, spectral_norm: bool = False) -> torch.nn.Module:
        """Build a net of the class `net_spec.type` names, with its optimiser and lr scheduler
        in `self.optims[name]`.

        spectral_norm: on its penultimate Linear (net.weights), before an optimiser or a
        Hogwild global net sees the parameters.
        """
        from slm_lab.agent.net import NETS, net_util, weights

        net = NETS[net_spec.type](net_spec, in_dim, out_dim)
        if spectral_norm:
            weights.spectral_norm_penultimate(net)
        if self.global_nets is None:
            optim, global_net = net_util.get_optim(net, net_spec.optim_spec), None
        else:
            net, optim, global_net = self.global_nets.attach(name, net)
        lr_scheduler = net_util.get_lr_scheduler(optim, net_spec.lr_scheduler_spec, self.clock)
        self.nets[name] = net
        self.optims[name] = NetOptim(net, optim, lr_scheduler, self.clock, net_spec.clip_grad_val, global_net)
        return net

    def compiled(self, fn: Callable) -> Callable:
        """fn as a torch.compile graph when the spec (a CompileSpec) sets `compile`, else fn itself."""
        if not self.algorithm_spec.compile:
            return fn
        from slm_lab.agent.algorithm import policy_util

        policy_util.prepare_for_compile()
        return torch.compile(fn)

    @property
    def device(self) -> torch.device:
        """Where the nets are (net.gpu): states and batches go there, actions come back to numpy."""
        return self.net.device

    def as_input(self, state: np.ndarray) -> torch.Tensor:
        """The env's batched state as a net input on the nets' device."""
        return torch.from_numpy(state).to(self.device)

    def to_device(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """A memory's batch (on the CPU) on the nets' device."""
        if self.device.type == "cpu":
            return batch
        return {k: v.to(self.device, non_blocking=True) for k, v in batch.items()}

    def metrics(self) -> dict[str, float]:
        """Values for the session dataframe; read only at checkpoints (they may sync a device)."""
        lr = next(iter(self.optims.values())).optim.param_groups[0]["lr"] if self.optims else float("nan")
        return {"loss": float(self.loss), "grad_norm": float(self.grad_norm), "lr": lr}

    @abstractmethod
    def act(self, state: np.ndarray) -> np.ndarray:
        """One batched action per env, computed without gradients."""

    @abstractmethod
    def train(self) -> torch.Tensor:
        """Train when `self.schedule` is due; return the loss (nan when no training happened)."""

    def update(self) -> None:
        """Per-step bookkeeping: schedules, target networks."""

    def state_dict(self) -> dict:
        """Everything a resume restores: nets, optimisers, lr schedulers and decay schedules.

        Schedules are found among the attributes, so an algorithm cannot forget one; an
        algorithm with more state (target nets, log alpha) extends this.
        """
        from slm_lab.agent.algorithm.policy_util import Schedule

        return {"nets": {k: v.state_dict() for k, v in self.nets.items()},
                "optims": {k: v.optim.state_dict() for k, v in self.optims.items()},
                "lr_schedulers": {k: v.lr_scheduler.state_dict() for k, v in self.optims.items()},
                "schedules": {k: v.state_dict() for k, v in vars(self).items() if isinstance(v, Schedule)}}

    def load_state_dict(self, state: dict) -> None:
        """Restore `state_dict`; a Hogwild worker keeps the global nets, which the trial restored."""
        if not self.global_nets:
            for k, step in self.optims.items():
                self.nets[k].load_state_dict(state["nets"][k])
                step.optim.load_state_dict(state["optims"][k])
        for k, step in self.optims.items():
            step.lr_scheduler.load_state_dict(state["lr_schedulers"][k])
        for k, v in state["schedules"].items():
            getattr(self, k).load_state_dict(v)

    def save(self, prepath: str) -> None:
        """Write `{prepath}_{net}_model.pt` and `{prepath}_{net}_optim.pt` for every net."""
        from slm_lab.agent.net import net_util

        for name, net in self.nets.items():
            net_util.save(net, f"{prepath}_{name}_model.pt")
            net_util.save(self.optims[name].optim, f"{prepath}_{name}_optim.pt")

    def load(self, prepath: str) -> None:
        """Load what `save` wrote (weights_only, so a checkpoint cannot run code)."""
        from slm_lab.agent.net import net_util

        for name, net in self.nets.items():
            net_util.load(net, f"{prepath}_{name}_model.pt")
            net_util.load(self.optims[name].optim, f"{prepath}_{name}_optim.pt")
