"""Multi-layer perceptron with one or several output heads (book ch. 2 policy net, ch. 4 Q-net)."""

from __future__ import annotations

import torch
from pydantic import field_validator
from torch import nn

from slm_lab.agent.net import net_util
from slm_lab.agent.net.base import Net, NetSpec
from slm_lab.lib import logger
from slm_lab.lib.error import LabError

log = logger.get_logger(__name__)


class MLPNet(Net):
    """Linear layers with a hidden activation, then one Linear head per out_dim entry.

    out_dim int: forward returns a tensor; out_dim list (e.g. [dim, dim] for a Gaussian's
    loc and scale, or [n_actions, 1] for a shared actor-critic): a list of tensors.
    """

    class Spec(NetSpec):
        hid_layers: list[int]
        hid_layers_activation: str = "relu"
        out_layer_activation: str | list[str | None] | None = None
        init_fn: str | None = None
        batch_norm: bool = False
        # in the lab's own a2c_gae_cartpole spec; the original MLPNet never read it (only
        # ConvNet scales pixels by 1/255), so it is accepted, and warned about, as a no-op
        normalize: bool = False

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

        @field_validator("normalize")
        @classmethod
        def _warn_normalize(cls, v: bool) -> bool:
            if v:
                log.warning("net.normalize has no effect on MLPNet (it scales ConvNet pixels)")
            return v

        @field_validator("init_fn")
        @classmethod
        def _check_init_fn(cls, v: str | None) -> str | None:
            return net_util.check_init_fn(v)

    def __init__(self, net_spec: Spec, in_dim: int | tuple[int, ...], out_dim: int | list[int]):
        super().__init__(net_spec, in_dim, out_dim)
        # inputs with a shape (e.g. stacked frames) are flattened over their trailing dims
        self.in_ndim = len(in_dim) if isinstance(in_dim, (tuple, list, torch.Size)) else 1
        dims = [net_util.flat_dim(in_dim), *net_spec.hid_layers]
        self.body = nn.Sequential(*[layer for d_in, d_out in zip(dims[:-1], dims[1:])
                                    for layer in self._hid_layer(d_in, d_out)])
        self.multi_head = isinstance(out_dim, (list, tuple))
        out_dims = list(out_dim) if self.multi_head else [out_dim]
        self.heads = nn.ModuleList(self._head(dims[-1], d, act)
                                   for d, act in zip(out_dims, self._out_activations(len(out_dims))))
        if net_spec.init_fn is not None:
            net_util.init_params(self, net_spec.init_fn, net_spec.hid_layers_activation)
        self.to(self.device)

    def _hid_layer(self, d_in: int, d_out: int) -> list[nn.Module]:
        norm = [nn.BatchNorm1d(d_out)] if self.net_spec.batch_norm else []
        return [nn.Linear(d_in, d_out), *norm,
                net_util.get_activation(self.net_spec.hid_layers_activation)]

    def _out_activations(self, n_heads: int) -> list[str | None]:
        acts = self.net_spec.out_layer_activation
        if not isinstance(acts, list):
            return [acts] * n_heads
        if len(acts) != n_heads:
            raise LabError(f"out_layer_activation {acts} needs one entry per head ({n_heads})")
        return acts

    @staticmethod
    def _head(d_in: int, d_out: int, activation: str | None) -> nn.Module:
        linear = nn.Linear(d_in, d_out)
        if activation is None or activation.lower() == "none":
            return linear
        return nn.Sequential(linear, net_util.get_activation(activation))

    def forward(self, x: torch.Tensor) -> torch.Tensor | list[torch.Tensor]:
        x = x.flatten(start_dim=x.dim() - self.in_ndim)
        z = self.body(x)
        outs = [head(z) for head in self.heads]
        return outs if self.multi_head else outs[0]
