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

The net takes the keys of the lab's layered nets (LayersSpec): init_fn with the gain of
hid_layers_activation (the arc's own activations do not change it, as in the original),
out_layer_activation, log_std_init and the head stds.
"""

from __future__ import annotations

from typing import Any

import torch
from pydantic import field_validator, model_validator
from torch import nn

from slm_lab.agent.net.base import LayersSpec, Net
from slm_lab.agent.net.batch_renorm import LazyBatchRenorm1d
from slm_lab.lib import logger
from slm_lab.lib.error import LabError, did_you_mean

log = logger.get_logger(__name__)

LAB_MODULES: dict[str, type[nn.Module]] = {"LazyBatchRenorm1d": LazyBatchRenorm1d}


def _module_class(name: str) -> type[nn.Module]:
    cls = LAB_MODULES.get(name) or getattr(nn, name, None)
    if not (isinstance(cls, type) and issubclass(cls, nn.Module)):
        modules = [n for n, c in vars(nn).items() if isinstance(c, type) and issubclass(c, nn.Module)]
        hint = did_you_mean(name, [*modules, *LAB_MODULES])
        raise ValueError(f"unknown module '{name}' in arc{hint} (a torch.nn class or {sorted(LAB_MODULES)})")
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
    """The arc's graph as the body, its output flattened, then the heads of out_dim.

    Inputs keep their shape (a conv arc takes (C, H, W) frames); any leading dims before
    in_dim are batch dims. `normalize` scales pixels by 1/255 before the body, as ConvNet.
    """

    class Spec(LayersSpec):
        arc: dict[str, Any] | None = None
        # an actor-critic's two bodies: ActorCritic builds its policy net with actor_arc and
        # its critic with critic_arc, each in place of arc (the original's actor_/critic_ keys)
        actor_arc: dict[str, Any] | None = None
        critic_arc: dict[str, Any] | None = None
        normalize: bool = False
        # in the original's a2c arc specs (false there), which its TorchArcNet never read: accepted,
        # and warned about when true, as a no-op (an arc puts its norm layers in its modules)
        batch_norm: bool = False

        @field_validator("arc", "actor_arc", "critic_arc")
        @classmethod
        def _check_arc(cls, v: dict[str, Any] | None) -> dict[str, Any] | None:
            if v is None:
                return None
            try:
                return check_arc(v)
            except (TypeError, KeyError, AttributeError) as err:  # pydantic reports only ValueErrors at the key
                raise ValueError(f"malformed arc ({type(err).__name__}: {err})") from err

        @field_validator("batch_norm")
        @classmethod
        def _warn_batch_norm(cls, v: bool) -> bool:
            if v:
                log.warning("net.batch_norm has no effect on TorchArcNet (put norm layers in the arc)")
            return v

        @model_validator(mode="after")
        def _needs_an_arc(self):
            if self.arc is None and self.actor_arc is None and self.critic_arc is None:
                raise ValueError("TorchArcNet needs 'arc' (or 'actor_arc' and 'critic_arc' for an actor-critic)")
            return self

    def __init__(self, net_spec: Spec, in_dim: int | tuple[int, ...], out_dim: int | list[int]):
        super().__init__(net_spec, in_dim, out_dim)
        arc = net_spec.arc
        if arc is None:
            raise LabError("TorchArcNet needs 'arc' here: actor_arc and critic_arc are read by "
                           "the actor-critic algorithms (ActorCritic, PPO, SIL), for their two nets")
        self.body = nn.ModuleDict({k: build_module(v) for k, v in arc["modules"].items()})
        self.input_name, self.output_name = arc["graph"]["input"], arc["graph"]["output"]
        self.inputs = arc["graph"]["modules"]
        self.in_shape = tuple(in_dim) if isinstance(in_dim, (tuple, list, torch.Size)) else (int(in_dim),)
        self.eval()
        with torch.no_grad():  # materialise the lazy layers, and read the body's output size
            d_body = self.features(torch.zeros(2, *self.in_shape)).shape[1]
        self.train()
        self.heads = self.build_heads(d_body)
        self.init_weights()
        self.to(self.device)

    def features(self, x: torch.Tensor) -> torch.Tensor:
        """The graph's output for a (batch, *in_dim) input, flattened to (batch, features)."""
        outs = {self.input_name: x}
        for name, module in self.body.items():
            args = [outs[i] for i in self.inputs[name]]
            outs[name] = module(args[0] if len(args) == 1 else torch.cat(args, dim=-1))
        return outs[self.output_name].flatten(1)

    def forward(self, x: torch.Tensor) -> torch.Tensor | list[torch.Tensor]:
        lead = x.shape[:x.dim() - len(self.in_shape)]
        x = x.reshape(-1, *self.in_shape).float()
        if self.net_spec.normalize:
            x = x / 255.0
        return self.head_outputs(self.features(x), lead)
