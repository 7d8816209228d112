"""Multi-layer perceptron with one or several output heads (book ch. 2 policy net, ch. 4 Q-net)."""

from __future__ import annotations

from typing import Literal

import torch
from pydantic import field_validator
from torch import nn

from slm_lab.agent.net import net_util
from slm_lab.agent.net.base import LayersSpec, Net
from slm_lab.lib import logger

log = logger.get_logger(__name__)


class MLPNet(Net):
    """Linear layers with a hidden activation, then one Linear head per out_dim entry.

    out_dim int: forward returns a tensor; out_dim list (e.g. [dim, dim] for a Gaussian's
    loc and scale, or [n_actions, 1] for a shared actor-critic): a list of tensors.
    `precision` "bfloat16" runs the hidden layers under torch.autocast in bfloat16, as ConvNet
    does; the heads, weights, gradients and optimiser state stay float32.
    """

    class Spec(LayersSpec):
        hid_layers: list[int]
        # after each hidden Linear: BatchNorm1d (CrossQ), else LayerNorm (BRO) when asked
        batch_norm: bool = False
        layer_norm: bool = False
        # in the lab's own a2c_gae_cartpole spec; the original MLPNet never read it (only
        # ConvNet scales pixels by 1/255), so it is accepted, and warned about, as a no-op
        normalize: bool = False
        precision: Literal["float32", "bfloat16"] = "float32"

        @field_validator("normalize")
        @classmethod
        def _warn_normalize(cls, v: bool) -> bool:
            if v:
                log.warning("net.normalize has no effect on MLPNet (it scales ConvNet pixels)")
            return v

    def __init__(self, net_spec: Spec, in_dim: int | tuple[int, ...], out_dim: int | list[int]):
        super().__init__(net_spec, in_dim, out_dim)
        # inputs with a shape (e.g. stacked frames) are flattened over their trailing dims
        self.in_ndim = len(in_dim) if isinstance(in_dim, (tuple, list, torch.Size)) else 1
        dims = [net_util.flat_dim(in_dim), *net_spec.hid_layers]
        self.body = nn.Sequential(*[layer for d_in, d_out in zip(dims[:-1], dims[1:])
                                    for layer in self._hid_layer(d_in, d_out)])
        self.heads = self.build_heads(dims[-1])
        self.bf16 = net_util.autocast_bf16(net_spec.precision, self.device, type(self).__name__)
        self.init_weights()
        self.to(self.device)

    def _hid_layer(self, d_in: int, d_out: int) -> list[nn.Module]:
        spec = self.net_spec
        norm = [nn.BatchNorm1d(d_out)] if spec.batch_norm else [nn.LayerNorm(d_out)] if spec.layer_norm else []
        return [nn.Linear(d_in, d_out), *norm, net_util.get_activation(spec.hid_layers_activation)]

    def forward(self, x: torch.Tensor) -> torch.Tensor | list[torch.Tensor]:
        x = x.flatten(start_dim=x.dim() - self.in_ndim)
        if not self.bf16:  # no autocast context at all: acting calls this once a step
            return self.head_outputs(self.body(x))
        with torch.autocast(self.device.type, dtype=torch.bfloat16):
            z = self.body(x)
        return self.head_outputs(z.float())  # heads in float32: values and log-probs keep full precision
