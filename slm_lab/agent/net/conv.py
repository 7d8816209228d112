"""Convolutional nets for image observations (book ch. 5.5 / 14.2; Mnih et al. 2015's Atari net)."""

from __future__ import annotations

from typing import Literal

import torch
from pydantic import field_validator
from torch import nn

from slm_lab.agent.net import net_util
from slm_lab.agent.net.base import LayersSpec, Net
from slm_lab.lib.error import LabError


class ConvNet(Net):
    """Conv layers, then fully connected layers, then one Linear head per out_dim entry.

    Each `conv_hid_layers` entry is [out_channels, kernel, stride, padding, dilation] (the last
    two may be left out). Input is channel-first (C, H, W); `normalize` scales uint8 pixels by
    1/255 inside the net, so replay memories can keep frames as uint8. The conv layers keep
    their tensors channels-last in memory (NHWC), the layout oneDNN and cuDNN convolve fastest;
    shapes and results are unchanged. `precision` "bfloat16" runs the conv and hidden fc layers
    under torch.autocast in bfloat16; the heads, weights, gradients and optimiser state stay
    float32. It trains about 2x faster on CPUs with AMX and on recent GPUs; where the device has
    no native bfloat16 the net runs float32 and says so (emulated, it would be several times slower).
    """

    class Spec(LayersSpec):
        conv_hid_layers: list[list[int]]
        fc_hid_layers: list[int] = []
        normalize: bool = False
        batch_norm: bool = False
        precision: Literal["float32", "bfloat16"] = "float32"

        @field_validator("conv_hid_layers")
        @classmethod
        def _check_conv(cls, v: list[list[int]]) -> list[list[int]]:
            for layer in v:
                if not 3 <= len(layer) <= 5:
                    raise ValueError(f"each conv layer is [out_channels, kernel, stride, padding, "
                                     f"dilation] (3 to 5 numbers), got {layer}")
            return v

    def __init__(self, net_spec: Spec, in_dim: int | tuple[int, ...], out_dim: int | list[int]):
        super().__init__(net_spec, in_dim, out_dim)
        if not isinstance(in_dim, (tuple, list, torch.Size)) or len(in_dim) != 3:
            shape = tuple(in_dim) if isinstance(in_dim, (tuple, list, torch.Size)) else (in_dim,)
            raise LabError(f"net type {type(self).__name__} needs image observations of shape (channels, "
                           f"height, width); this env's observations have shape {shape}: use MLPNet")
        channels = [in_dim[0]] + [layer[0] for layer in net_spec.conv_hid_layers]
        self.conv = nn.Sequential(*[m for c_in, layer in zip(channels, net_spec.conv_hid_layers)
                                    for m in self._conv_layer(c_in, layer)])
        with torch.no_grad():  # infer the flattened conv output size from a dummy frame
            conv_dim = self.conv(torch.zeros(1, *in_dim)).flatten(1).shape[1]
        dims = [conv_dim, *net_spec.fc_hid_layers]
        self.fc = nn.Sequential(*net_util.fc_layers(dims, net_spec.hid_layers_activation))
        self.heads = self.build_heads(dims[-1])
        self.bf16 = net_util.autocast_bf16(net_spec.precision, self.device, type(self).__name__)
        self.init_weights()
        self.to(self.device)
        self.conv.to(memory_format=torch.channels_last)

    def _conv_layer(self, in_channels: int, layer: list[int]) -> list[nn.Module]:
        out_channels, kernel, stride, *rest = layer
        padding, dilation = (rest + [0, 1][len(rest):])[:2]
        conv = nn.Conv2d(in_channels, out_channels, kernel, stride, padding, dilation)
        norm = [nn.BatchNorm2d(out_channels)] if self.net_spec.batch_norm else []
        return [conv, *norm, net_util.get_activation(self.net_spec.hid_layers_activation)]

    def forward(self, x: torch.Tensor) -> torch.Tensor | list[torch.Tensor]:
        # any leading dims, e.g. an on-policy rollout's (time, num_envs, C, H, W) in one forward
        lead = x.shape[:-3]
        x = x.reshape(-1, *x.shape[-3:])
        x = x.contiguous(memory_format=torch.channels_last)  # while uint8: 4x fewer bytes to move
        x = x.to(torch.float32, copy=True)  # the net's own copy, so scaling it in place is safe
        if self.net_spec.normalize:
            x.div_(255.0)
        with torch.autocast(self.device.type, dtype=torch.bfloat16, enabled=self.bf16):
            z = self.fc(self.conv(x).flatten(1))
        return self.head_outputs(z.float(), lead)  # heads in float32: values and logits keep full precision


class DuelingConvNet(ConvNet):
    """ConvNet with dueling heads (Wang et al. 2016): Q = V + A − mean A."""

    class Spec(ConvNet.Spec):
        pass

    def __init__(self, net_spec: Spec, in_dim: tuple[int, ...], out_dim: int):
        super().__init__(net_spec, in_dim, [1, out_dim])
        self.out_dim = out_dim

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        v, adv = super().forward(x)
        return v + adv - adv.mean(dim=-1, keepdim=True)
