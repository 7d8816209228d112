"""TorchArcNet: a net whose body is described in the spec as a torcharc-style YAML architecture.

The original lab's v5 specs use torcharc's format (github.com/kengz/torcharc):

    arc:
      modules:
        body:
          Sequential:
            - LazyLinear: {out_features: 256}
            - LazyBatchRenorm1d: {momentum: 0.01, eps: 0.001, warmup_steps: 5000}
            - ReLU:
      graph: {input: x, modules: {body: [x]}, output: body}

This is our own reader of that format (the torcharc on PyPI here is the older, different 1.x
API): each module is a torch.nn class (or the lab's LazyBatchRenorm1d) with keyword arguments,
or a Sequential list of them; the graph feeds the input through the modules in order, each
taking the outputs it names (several are concatenated on the last dim). Linear heads for
out_dim follow the output, as in MLPNet. Nothing in a spec is evaluated as code.
"""

from __future__ import annotations

from typing import Any

import torch
from pydantic import field_validator
from torch import nn

from slm_lab.agent.net.base import Net, NetSpec
from slm_lab.agent.net.batch_renorm import LazyBatchRenorm1d
from slm_lab.agent.net.net_util import flat_dim

LAB_MODULES: dict[str, type[nn.Module]] = {"LazyBatchRenorm1d": LazyBatchRenorm1d}


def _module_class(name: str) -> type[nn.Module]:
    cls = LAB_MODULES.get(name) or getattr(nn, name, None)
    if not (isinstance(cls, type) and issubclass(cls, nn.Module)):
        raise ValueError(f"unknown module '{name}' in arc (a torch.nn class or {sorted(LAB_MODULES)})")
    return cls


def build_module(spec: dict[str, Any]) -> nn.Module:
    """{Name: kwargs | None} or {Sequential: [module specs]} -> module."""
    if not isinstance(spec, dict) or len(spec) != 1:
        raise ValueError(f"an arc module is one {{ClassName: kwargs}} mapping, got {spec!r}")
    (name, kwargs), = spec.items()
    if name == "Sequential":
        return nn.Sequential(*[build_module(s) for s in kwargs])
    return _module_class(name)(**(kwargs or {}))


def check_arc(arc: dict[str, Any]) -> dict[str, Any]:
    """Check the arc's shape and build it once, so a typo fails at spec load."""
    if set(arc) != {"modules", "graph"}:
        raise ValueError(f"arc needs exactly 'modules' and 'graph', got {sorted(arc)}")
    graph = arc["graph"]
    if not {"input", "modules", "output"} <= set(graph):
        raise ValueError(f"arc.graph needs 'input', 'modules' and 'output', got {sorted(graph)}")
    if set(graph["modules"]) != set(arc["modules"]):
        raise ValueError("arc.graph.modules must name every module of arc.modules")
    for spec in arc["modules"].values():
        build_module(spec)
    return arc


class TorchArcNet(Net):
    class Spec(NetSpec):
        arc: dict[str, Any]
        hid_layers_activation: str | None = None  # in the original's specs; the arc has its own

        @field_validator("arc")
        @classmethod
        def _check_arc(cls, v: dict[str, Any]) -> dict[str, Any]:
            try:
                return check_arc(v)
            except (TypeError, KeyError, AttributeError) as err:  # pydantic reports only ValueErrors at the key
                raise ValueError(f"malformed arc ({type(err).__name__}: {err})") from err

    def __init__(self, net_spec: Spec, in_dim: int | tuple[int, ...], out_dim: int | list[int]):
        super().__init__(net_spec, in_dim, out_dim)
        arc = net_spec.arc
        self.body = nn.ModuleDict({k: build_module(v) for k, v in arc["modules"].items()})
        self.input_name, self.output_name = arc["graph"]["input"], arc["graph"]["output"]
        self.inputs = arc["graph"]["modules"]
        self.multi_head = isinstance(out_dim, (list, tuple))
        self.heads = nn.ModuleList(nn.LazyLinear(d) for d in (out_dim if self.multi_head else [out_dim]))
        self.eval()
        with torch.no_grad():  # materialise the lazy layers before an optimiser sees them
            self(torch.zeros(2, flat_dim(in_dim)))
        self.train()
        self.to(self.device)

    def forward(self, x: torch.Tensor) -> torch.Tensor | list[torch.Tensor]:
        outs = {self.input_name: x}
        for name, module in self.body.items():
            args = [outs[i] for i in self.inputs[name]]
            outs[name] = module(args[0] if len(args) == 1 else torch.cat(args, dim=-1))
        z = outs[self.output_name]
        heads = [head(z) for head in self.heads]
        return heads if self.multi_head else heads[0]
