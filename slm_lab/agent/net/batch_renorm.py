"""Batch Renormalization (Ioffe 2017), as CrossQ's critics use it (Bhatt et al. 2024).

Training normalises by the batch statistics, corrected towards the running ones:

    x̂ = (x − μ_B) / σ_B · r + d,   r = clip(σ_B / σ, 1/r_max, r_max),   d = clip((μ_B − μ) / σ, ±d_max)

with r and d treated as constants (no gradient). Over the first `warmup_steps` training forwards
the clips open linearly, r_max from 1 and d_max from 0 (plain batch norm at the start) to their
full values, as in the original lab's layer, while the running statistics settle. Evaluation
uses the running statistics, so a single state can be evaluated.
"""

from __future__ import annotations

import torch
from torch import nn


class LazyBatchRenorm1d(nn.modules.lazy.LazyModuleMixin, nn.Module):
    cls_to_become = None

    def __init__(self, momentum: float = 0.01, eps: float = 1e-3, warmup_steps: int = 100000,
                 r_max: float = 3.0, d_max: float = 5.0):
        super().__init__()
        self.momentum, self.eps, self.warmup_steps, self.r_max, self.d_max = momentum, eps, warmup_steps, r_max, d_max
        self.weight = nn.UninitializedParameter()
        self.bias = nn.UninitializedParameter()
        self.register_buffer("running_mean", nn.UninitializedBuffer())
        self.register_buffer("running_var", nn.UninitializedBuffer())
        self.register_buffer("steps", torch.zeros((), dtype=torch.long))

    def initialize_parameters(self, x: torch.Tensor) -> None:
        n = x.shape[-1]
        with torch.no_grad():
            self.weight.materialize((n,))
            self.bias.materialize((n,))
            self.running_mean.materialize((n,))
            self.running_var.materialize((n,))
            self.weight.fill_(1.0)
            self.bias.zero_()
            self.running_mean.zero_()
            self.running_var.fill_(1.0)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if not self.training:
            scale = self.weight * (self.running_var + self.eps).rsqrt()
            return torch.addcmul(self.bias - self.running_mean * scale, x, scale)
        with torch.no_grad():
            mean = x.mean(0)
            centered = x - mean
            var = (centered * centered).mean(0)  # not x.var(0): torch's strided var kernel is 10x slower on CPU
            std = (var + self.eps).sqrt()
            # a tensor, so no device sync
            ramp = (self.steps / self.warmup_steps).clamp(max=1.0) if self.warmup_steps else self.steps.new_ones(())
            r_max, d_max = 1.0 + ramp * (self.r_max - 1.0), ramp * self.d_max
            running_std = (self.running_var + self.eps).sqrt()
            r = torch.minimum(torch.maximum(std / running_std, r_max.reciprocal()), r_max)
            d = torch.minimum(torch.maximum((mean - self.running_mean) / running_std, -d_max), d_max)
            self.running_mean.lerp_(mean, self.momentum)
            self.running_var.lerp_(var, self.momentum)
            self.steps += 1
        return _BatchRenorm.apply(x, centered.mul_(std.reciprocal()), std, r, d, self.weight, self.bias)


class _BatchRenorm(torch.autograd.Function):
    """y = w (x̂ r + d) + b with x̂ = (x − μ_B) / σ_B; backward is batch norm's, scaled by r.

    Hand-written: autograd's graph of the same ops takes twice as long on CPU (forward and
    backward of a 512×256 batch: 1325 vs 598 µs), and the critics run four of them per update.
    """

    @staticmethod
    def forward(ctx, x, x_hat, std, r, d, weight, bias):
        ctx.save_for_backward(x_hat, std, r, d, weight)
        return torch.addcmul(torch.addcmul(bias, weight, d), x_hat, weight * r)

    @staticmethod
    def backward(ctx, g):
        x_hat, std, r, d, weight = ctx.saved_tensors
        n = g.shape[0]
        g_sum, gx_sum = g.sum(0), (g * x_hat).sum(0)
        scale = weight * r / std
        # ∂L/∂x = (w r / σ_B)(g − mean(g) − x̂ mean(g x̂)), batch norm's gradient with r, d constant
        grad_x = torch.addcmul(g, x_hat, -gx_sum / n).mul_(scale).sub_(g_sum / n * scale)
        return grad_x, None, None, None, None, r * gx_sum + d * g_sum, g_sum
