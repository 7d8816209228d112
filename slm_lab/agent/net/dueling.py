"""Dueling Q-network (Wang et al. 2016; book ch. 5.4): Q(s, a) = V(s) + A(s, a) − mean_a' A(s, a')."""

from __future__ import annotations

import torch

from slm_lab.agent.net.mlp import MLPNet


class DuelingMLPNet(MLPNet):
    """An MLP body with a state-value head V and an advantage head A over the n actions.

    Subtracting the mean advantage makes V and A identifiable (eq. 9 of the paper).
    """

    class Spec(MLPNet.Spec):
        pass

    def __init__(self, net_spec: Spec, in_dim: int | tuple[int, ...], out_dim: int):
        super().__init__(net_spec, in_dim, [1, out_dim])
        self.out_dim = out_dim

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        v, adv = super().forward(x)
        return v + adv - adv.mean(dim=-1, keepdim=True)
