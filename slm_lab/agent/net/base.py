"""The Net interface (docs/ARCHITECTURE.md §7): a torch module built from its spec; the
algorithm's `NetOptim` (optim_step.py) trains it."""

from __future__ import annotations

from typing import Any, ClassVar, Literal

import torch
from pydantic import Field, field_validator
from torch import nn

from slm_lab.agent.net import net_util, weights
from slm_lab.lib import logger
from slm_lab.lib.error import LabError
from slm_lab.spec.base import SpecModel


log = logger.get_logger(__name__)


class NonFiniteError(LabError):
    """A NaN or inf loss or gradient; the weights were left as they were."""


class NetSpec(SpecModel):
    """Keys every net type shares; each net's `Spec` adds its architecture keys.

    optim_spec, loss_spec and lr_scheduler_spec are {"name": class, **kwargs}: checked
    here, at spec-validation time, so a typo is reported before a run starts.
    """

    type: str
    clip_grad_val: float | None = Field(None, gt=0)
    loss_spec: dict[str, Any] = Field(default_factory=lambda: {"name": "MSELoss"})
    # the original lab's default too: Adam at torch's lr (1e-3)
    optim_spec: dict[str, Any] = Field(default_factory=lambda: {"name": "Adam"})
    lr_scheduler_spec: dict[str, Any] | None = None
    update_type: Literal["replace", "polyak"] = "replace"
    # frames between target-net updates; the original also took fractions (< 1: every step)
    update_frequency: int | float = Field(1, gt=0)
    polyak_coef: float = Field(0.0, ge=0.0, le=1.0)  # weights the online net: see polyak_update
    gpu: bool | Literal["auto"] = False
    shared: bool = False
    use_same_optim: bool = False
    actor_optim_spec: dict[str, Any] | None = None
    critic_optim_spec: dict[str, Any] | None = None

    @field_validator("optim_spec", "actor_optim_spec", "critic_optim_spec")
    @classmethod
    def _check_optim(cls, v: dict[str, Any] | None) -> dict[str, Any] | None:
        return net_util.check_optim_spec(v)

    @field_validator("loss_spec")
    @classmethod
    def _check_loss(cls, v: dict[str, Any]) -> dict[str, Any]:
        return net_util.check_loss_spec(v)

    @field_validator("lr_scheduler_spec")
    @classmethod
    def _check_lr_scheduler(cls, v: dict[str, Any] | None) -> dict[str, Any] | None:
        return net_util.check_lr_scheduler_spec(v)


class LayersSpec(NetSpec):
    """Keys of the nets the lab builds from layers and output heads (MLP, conv, recurrent, arc).

    init_fn: an nn.init function for every Linear/Conv weight (biases 0), with the gain of
    hid_layers_activation. actor_init_std / critic_init_std: see weights.init_heads.
    log_std_init: see Net.build_heads.
    """

    hid_layers_activation: str = "relu"
    out_layer_activation: str | list[str | None] | None = None
    init_fn: str | None = None
    log_std_init: float | None = None
    actor_init_std: float | None = Field(None, ge=0)
    critic_init_std: float | None = Field(None, ge=0)

    @field_validator("hid_layers_activation")
    @classmethod
    def _check_activation(cls, v: str) -> str:
        return net_util.check_activation(v)

    @field_validator("out_layer_activation")
    @classmethod
    def _check_out_activation(cls, v: str | list[str | None] | None):
        for name in v if isinstance(v, list) else [v]:
            net_util.check_activation(name)
        return v

    @field_validator("init_fn")
    @classmethod
    def _check_init_fn(cls, v: str | None) -> str | None:
        return net_util.check_init_fn(v)


def actor_critic_specs(net_spec: NetSpec) -> tuple[NetSpec, NetSpec]:
    """The actor's and the critic's net specs of an actor-critic, by the original's rule: a key
    actor_X is X for the actor and critic_X is X for the critic (actor_optim_spec, critic_arc),
    and with use_same_optim the critic is built from the actor's spec.

    By that rule the original's nets never saw actor_init_std and critic_init_std (they became
    an `init_std` no net reads), so the original's actor-critic runs had no head re-init; they
    are dropped here too, with a warning, so those runs are reproduced.
    """
    fields = type(net_spec).model_fields
    prefixed = [k for k in fields if k.startswith(("actor_", "critic_"))]
    specs = []
    for role in ("actor_", "critic_"):
        update = {k: fields[k].default for k in prefixed}
        for k in prefixed:
            base = k.removeprefix(role)
            if k.startswith(role) and base in fields and getattr(net_spec, k) is not None:
                update[base] = getattr(net_spec, k)
        specs.append(net_spec.model_copy(update=update))
    dropped = [k for k in ("actor_init_std", "critic_init_std") if getattr(net_spec, k, None) is not None]
    if dropped:
        log.warning(f"net.{' and net.'.join(dropped)} have no effect on an actor-critic's nets, as in the "
                    "original (its actor_/critic_ key split renamed them to init_std, which no net reads)")
    actor, critic = specs
    return actor, actor if net_spec.use_same_optim else critic


class Net(nn.Module):
    """Base of the lab's nets: keeps the spec, picks the device, builds the output heads."""

    Spec: ClassVar[type[NetSpec]] = NetSpec

    def __init__(self, net_spec: NetSpec, in_dim: int | tuple[int, ...], out_dim: int | list[int]):
        super().__init__()
        self.net_spec = net_spec
        self.in_dim = in_dim
        self.out_dim = out_dim
        self.device = net_util.get_device(net_spec.gpu)

    def build_heads(self, d_in: int) -> nn.ModuleList:
        """One Linear head (with its out_layer_activation) per out_dim entry; sets multi_head
        and log_std.

        With log_std_init, a Gaussian policy's heads [loc, scale] become a loc head and
        `log_std`, one learnt log-scale per action dim that no state changes (CleanRL's
        continuous PPO), starting at log_std_init. As in the original, only for two equal
        heads of a multi-dim action: a 1-D action (there one 2-unit head) and a shared
        actor-critic ([loc, scale, value]) keep their scale head.
        """
        self.multi_head = isinstance(self.out_dim, (list, tuple))
        out_dims = list(self.out_dim) if self.multi_head else [self.out_dim]
        acts = getattr(self.net_spec, "out_layer_activation", None)
        if not isinstance(acts, list):
            acts = [acts] * len(out_dims)
        elif len(acts) != len(out_dims):
            raise LabError(f"out_layer_activation {acts} needs one entry per head ({len(out_dims)})")
        self.log_std = self._log_std(out_dims)
        if self.log_std is not None:
            out_dims, acts = out_dims[:1], acts[:1]
        return nn.ModuleList(net_util.linear_head(d_in, d, a) for d, a in zip(out_dims, acts))

    def _log_std(self, out_dims: list[int]) -> nn.Parameter | None:
        init = getattr(self.net_spec, "log_std_init", None)
        if init is None:
            return None
        if len(out_dims) == 2 and out_dims[0] == out_dims[1] > 1:
            return nn.Parameter(torch.full((out_dims[0],), float(init)))
        # one head is a critic or logits built from the policy's spec: nothing to say then
        if len(out_dims) > 1:
            log.warning(f"net.log_std_init has no effect on heads {out_dims}: as in the original, "
                        "only a policy of a multi-dim action with heads [loc, scale] takes it")
        return None

    def init_weights(self) -> None:
        """The spec's init_fn over every Linear/Conv (heads too), then the head stds."""
        spec = self.net_spec
        if spec.init_fn is not None:
            net_util.init_params(self, spec.init_fn, spec.hid_layers_activation)
        weights.init_heads(self.heads, spec.actor_init_std, spec.critic_init_std)

    def head_outputs(self, z: torch.Tensor, lead: tuple[int, ...] | None = None) -> torch.Tensor | list[torch.Tensor]:
        """The heads applied to features z; outputs reshaped to `lead` leading dims when given."""
        outs = [head(z) if lead is None else head(z).reshape(*lead, -1) for head in self.heads]
        if self.log_std is not None:
            return [outs[0], self.log_std.expand_as(outs[0])]
        return outs if self.multi_head else outs[0]

    @property
    def param_list(self) -> list[nn.Parameter]:
        """The parameters, listed once: walking the modules each step costs more than the clip.

        Safe to keep: moving the net (`to`), loading weights and Hogwild's share_memory all
        keep the same Parameter objects.
        """
        if "_param_list" not in self.__dict__:
            self.__dict__["_param_list"] = list(self.parameters())
        return self.__dict__["_param_list"]
