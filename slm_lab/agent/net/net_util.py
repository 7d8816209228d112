"""Net building blocks: activations, init, optimisers, lr schedulers, losses, target updates, I/O.

The `check_*` functions validate spec dicts when the spec is loaded (pydantic turns their
ValueError into a SpecError naming the key); the `get_*` functions build the torch objects.
"""

from __future__ import annotations

import inspect
import math
import os
from collections.abc import Iterable
from typing import Any

import torch
from torch import nn
from torch.optim import lr_scheduler as lr_sched

from slm_lab.agent.net.kwarg_types import coerce_kwargs
from slm_lab.lib import logger
from slm_lab.lib.error import LabError, did_you_mean

log = logger.get_logger(__name__)

ACTIVATIONS: dict[str, type[nn.Module]] = {
    "relu": nn.ReLU, "selu": nn.SELU, "tanh": nn.Tanh, "sigmoid": nn.Sigmoid,
    "leakyrelu": nn.LeakyReLU, "leaky_relu": nn.LeakyReLU, "elu": nn.ELU, "gelu": nn.GELU,
    "softplus": nn.Softplus, "silu": nn.SiLU, "mish": nn.Mish,
    "none": nn.Identity, "linear": nn.Identity, "identity": nn.Identity,
}
# activation name -> nonlinearity understood by nn.init.calculate_gain / kaiming
GAIN_NONLINEARITY = {"relu": "relu", "selu": "selu", "tanh": "tanh", "sigmoid": "sigmoid",
                     "leakyrelu": "leaky_relu", "leaky_relu": "leaky_relu"}


def _classes(module: Any, base: type) -> dict[str, type]:
    return {n: c for n, c in vars(module).items()
            if isinstance(c, type) and issubclass(c, base) and c is not base and n[0] != "_"}


# the original lab's names for Adam/RMSprop with state shared by Hogwild workers; with
# meta.distributed every optimiser's state is shared (slm_lab/agent/hogwild.py), so they are aliases
OPTIMS = {**_classes(torch.optim, torch.optim.Optimizer),
          "GlobalAdam": torch.optim.Adam, "GlobalRMSprop": torch.optim.RMSprop}


class Lookahead(torch.optim.Optimizer):
    """Lookahead (Zhang et al. 2019) around an inner optimiser named by `optimizer`.

    Every k inner steps the slow weights move α of the way to the fast ones and the fast
    weights restart from them: φ ← φ + α (θ − φ), θ ← φ. Other kwargs go to the inner optimiser.
    """

    def __init__(self, params, optimizer: str = "RAdam", k: int = 5, alpha: float = 0.5, **kwargs):
        self.inner = OPTIMS[_resolve("optimizer", optimizer, OPTIMS)](params, **kwargs)
        super().__init__(self.inner.param_groups, self.inner.defaults)
        self.param_groups, self.state = self.inner.param_groups, self.inner.state
        self.k, self.alpha = k, alpha
        self.steps = 0  # an int: each Hogwild worker counts its own steps (see share_memory)
        self.slow = [p.detach().clone() for g in self.param_groups for p in g["params"]]

    @torch.no_grad()
    def step(self, closure=None):
        loss = self.inner.step(closure)
        self.steps += 1
        if self.steps % self.k == 0:
            fast = [p for g in self.param_groups for p in g["params"]]
            for slow, p in zip(self.slow, fast):
                slow.lerp_(p, self.alpha)
                p.copy_(slow)
        return loss

    def __getstate__(self) -> dict:
        # torch.optim.Optimizer pickles only defaults, state and param_groups; Hogwild workers
        # receive the optimiser pickled, so the inner optimiser and slow weights must travel too
        return {**super().__getstate__(), "inner": self.inner, "k": self.k, "alpha": self.alpha,
                "steps": self.steps, "slow": self.slow}

    @torch.no_grad()
    def share_memory(self) -> None:
        """Hogwild: the slow weights in shared memory, restarted from the current weights.

        The step count stays each worker's own, as in the original lab (a Python int per
        process): every worker syncs the shared weights after each k of its own steps, so n
        workers sync about n times per k steps of the global agent.
        """
        self.steps = 0
        fast = [p for g in self.param_groups for p in g["params"]]
        for slow, p in zip(self.slow, fast):
            slow.copy_(p).share_memory_()


OPTIMS["Lookahead"] = Lookahead
LOSSES = {n: c for n, c in _classes(nn, nn.Module).items() if n.endswith("Loss")}
# schedulers whose arguments a spec file cannot give (callables, schedulers, metrics to step())
_NO_SPEC_SCHEDULERS = {"LambdaLR", "MultiplicativeLR", "SequentialLR", "ChainedScheduler",
                       "ReduceLROnPlateau"}
SCHEDULERS = {n: c for n, c in _classes(lr_sched, lr_sched.LRScheduler).items()
              if n not in _NO_SPEC_SCHEDULERS}
LINEAR_TO_ZERO = "LinearToZero"  # the lab's own: lr * max(0, 1 - clock.frame / frame)
# the original v5's: lr * max(min_factor, 1 - (1 - min_factor) * clock.frame / frame)
LINEAR_TO_MIN = "LinearToMin"


class NoOpLRScheduler:
    """Stands in when lr_scheduler_spec is null, so NetOptim can always call step()."""

    def __init__(self, optim: torch.optim.Optimizer):
        self.optim = optim

    def step(self) -> None:
        pass

    def get_last_lr(self) -> list[float]:
        return [group["lr"] for group in self.optim.param_groups]

    def state_dict(self) -> dict:
        return {}

    def load_state_dict(self, state: dict) -> None:
        pass


# --- spec validation (ValueError: pydantic reports it at the key) ---


def _resolve(kind: str, name: str, table: dict[str, type]) -> str:
    """The table's spelling of `name`, matched case-insensitively like the original lab."""
    by_lower = {n.lower(): n for n in table}
    if name.lower() not in by_lower:
        raise ValueError(f"unknown {kind} '{name}'{did_you_mean(name, table)}")
    return by_lower[name.lower()]


def _check_kwargs(kind: str, name: str, params: dict[str, bool], kwargs: Iterable[str]) -> None:
    """Every kwarg is a parameter and every required parameter is given; params: name -> required."""
    for k in kwargs:
        if k not in params:
            raise ValueError(f"{kind} '{name}' has no parameter '{k}'{did_you_mean(k, params)}; "
                             f"its parameters: {sorted(params)}")
    missing = [p for p, required in params.items() if required and p not in kwargs]
    if missing:
        raise ValueError(f"{kind} '{name}' needs parameter(s) {missing}")


def _init_params(cls: type, skip: int) -> dict[str, bool] | None:
    """cls.__init__'s parameters after self and `skip` positional ones; None if it takes **kwargs."""
    params = list(inspect.signature(cls.__init__).parameters.values())[1 + skip:]
    if any(p.kind is p.VAR_KEYWORD for p in params):
        return None
    return {p.name: p.default is p.empty for p in params if p.kind is not p.VAR_POSITIONAL}


def _check_class_spec(kind: str, spec: dict[str, Any], table: dict[str, type],
                      skip: int) -> dict[str, Any]:
    """Check {"name": a class of table, **kwargs of its __init__}; return it with the name's spelling
    and its kwargs coerced to their declared types."""
    if not isinstance(spec.get("name"), str):
        raise ValueError(f"{kind} spec needs a 'name' (a class name), got {spec}")
    name = _resolve(kind, spec["name"], table)
    params = _init_params(table[name], skip)
    if params is not None:
        _check_kwargs(kind, name, params, [k for k in spec if k != "name"])
    return coerce_kwargs(kind, name, table[name], {**spec, "name": name})


def check_optim_spec(spec: dict[str, Any] | None) -> dict[str, Any] | None:
    """Validate {"name": torch.optim class (or GlobalAdam/GlobalRMSprop), **its kwargs}."""
    if spec is None:
        return None
    spec = _check_class_spec("optimizer", spec, OPTIMS, skip=1)
    if spec["name"] == "Lookahead":  # the kwargs it does not take are its inner optimiser's
        inner = _resolve("optimizer", spec.get("optimizer", "RAdam"), OPTIMS)
        spec = coerce_kwargs("optimizer", inner, OPTIMS[inner], spec)
    return spec


def check_loss_spec(spec: dict[str, Any]) -> dict[str, Any]:
    """Validate {"name": torch.nn loss class, **its kwargs}."""
    return _check_class_spec("loss", spec, LOSSES, skip=0)


def check_lr_scheduler_spec(spec: dict[str, Any] | None) -> dict[str, Any] | None:
    """Validate {"name": torch.optim.lr_scheduler class, 'LinearToZero' or 'LinearToMin', **its kwargs}."""
    if not spec:
        return None
    params = {LINEAR_TO_ZERO: {"frame": True}, LINEAR_TO_MIN: {"frame": True, "min_factor": False}}
    if spec.get("name") in params:
        _check_kwargs("lr_scheduler", spec["name"], params[spec["name"]], [k for k in spec if k != "name"])
        return coerce_kwargs("lr_scheduler", spec["name"], None, spec,
                             hints={"frame": int, "min_factor": float})
    return _check_class_spec("lr_scheduler", spec, SCHEDULERS, skip=1)


def check_activation(name: str | None) -> str | None:
    if name is not None and name.lower() not in ACTIVATIONS:
        raise ValueError(f"unknown activation '{name}'{did_you_mean(name.lower(), ACTIVATIONS)}; "
                         f"options: {sorted(ACTIVATIONS)}")
    return name


def check_init_fn(name: str | None) -> str | None:
    """An in-place torch.nn.init function name such as 'orthogonal_'."""
    choices = [n for n in vars(nn.init) if n.endswith("_") and not n.startswith("_")]
    if name is not None and name not in choices:
        raise ValueError(f"unknown init_fn '{name}'{did_you_mean(name, choices)}")
    return name


# --- building ---


def get_activation(name: str | None) -> nn.Module:
    """An activation layer by case-insensitive name; None or 'none' is the identity."""
    return ACTIVATIONS[(check_activation(name) or "none").lower()]()


def has_native_bf16(device: torch.device) -> bool:
    """Whether `device` computes in bfloat16 natively: a GPU that supports it, or a CPU with
    AVX-512 BF16 or AMX (oneDNN's bfloat16 kernels); elsewhere autocast emulates it, slowly."""
    if device.type == "cuda":
        return torch.cuda.is_bf16_supported()
    return device.type == "cpu" and torch.ops.mkldnn._is_mkldnn_bf16_supported()


def autocast_bf16(precision: str, device: torch.device, net_name: str) -> bool:
    """Whether a net of `precision` runs under bfloat16 autocast on `device`; float32 with a
    warning where bfloat16 is emulated (on a CPU with AVX2 only it runs several times slower)."""
    if precision != "bfloat16":
        return False
    if has_native_bf16(device):
        return True
    log.warning(f"{net_name}: agent.net.precision bfloat16 needs a device that computes bfloat16 "
                f"natively (a CPU with AVX-512 BF16 or AMX, or a recent GPU); {device} here does not: "
                f"running float32")
    return False


def acting_mode(device: torch.device):
    """The grad mode of acting: torch.inference_mode (no autograd graph, nor the view and version
    tracking that no_grad keeps), or no_grad on a lazy-tensor device (torch._lazy, XLA), whose
    backends lack inference mode's view kernels."""
    return torch.no_grad() if device.type in ("lazy", "xla") else torch.inference_mode()


def get_device(gpu: bool | str) -> torch.device:
    """cuda when the spec asks for it (True or 'auto') and one is present, else cpu."""
    return torch.device("cuda" if gpu and torch.cuda.is_available() else "cpu")


def init_params(module: nn.Module, init_fn: str, activation: str | None = None) -> None:
    """Initialise every Linear/Conv weight with nn.init.`init_fn` and zero its bias.

    As in the original lab, orthogonal/xavier get the gain of the hidden activation and
    kaiming its nonlinearity (activations torch has no gain for use gain 1).
    """
    fn = getattr(nn.init, check_init_fn(init_fn))
    nonlinearity = GAIN_NONLINEARITY.get((activation or "").lower(), "linear")
    if "kaiming" in init_fn:
        kwargs = {"nonlinearity": nonlinearity if "relu" in nonlinearity else "linear"}
    elif "orthogonal" in init_fn or "xavier" in init_fn:
        kwargs = {"gain": nn.init.calculate_gain(nonlinearity)}
    else:
        kwargs = {}
    for m in module.modules():
        if isinstance(m, (nn.Linear, nn.modules.conv._ConvNd)):
            fn(m.weight, **kwargs)
            if m.bias is not None:
                nn.init.zeros_(m.bias)


def get_optim(net_or_params: nn.Module | torch.Tensor | Iterable[torch.Tensor],
              optim_spec: dict[str, Any]) -> torch.optim.Optimizer:
    """The optimiser of optim_spec over a net's parameters, one tensor (SAC's log alpha), or a list."""
    spec = check_optim_spec(optim_spec)
    if isinstance(net_or_params, nn.Module):
        params = net_or_params.parameters()
    elif isinstance(net_or_params, torch.Tensor):
        params = [net_or_params]
    else:
        params = net_or_params
    cls = OPTIMS[spec["name"]]
    return cls(params, **{**_kernel_kwargs(cls, spec), **{k: v for k, v in spec.items() if k != "name"}})


def _kernel_kwargs(cls: type, spec: dict[str, Any]) -> dict[str, bool]:
    """fused (else foreach) when the spec names neither: torch's CPU default is a Python loop
    over the parameters, 3x slower per step on small nets; the update is the same formula."""
    if "fused" in spec or "foreach" in spec:
        return {}
    params = inspect.signature(cls).parameters
    return {"fused": True} if "fused" in params else {"foreach": True} if "foreach" in params else {}


def get_lr_scheduler(optim: torch.optim.Optimizer, lr_scheduler_spec: dict[str, Any] | None,
                     clock: Any = None) -> Any:
    """The lr scheduler of the spec (NoOpLRScheduler for null), stepped once per NetOptim step.

    'LinearToZero' {"frame": F} scales lr by max(0, 1 - clock.frame / F): it reads the clock,
    so it is right however often it is stepped and after a resume. The book generation's factor
    had no max(0, ·), so past F frames its lr turned negative (gradient ascent); here lr stays 0.
    'LinearToMin' {"frame": F, "min_factor": m} (m 0.1 unless given, as in the original v5)
    decays the same way to m at F frames and stays there: max(m, 1 - (1 - m) clock.frame / F).
    """
    spec = check_lr_scheduler_spec(lr_scheduler_spec)
    if spec is None:
        return NoOpLRScheduler(optim)
    if spec["name"] in (LINEAR_TO_ZERO, LINEAR_TO_MIN):
        if clock is None:
            raise LabError(f"lr_scheduler '{spec['name']}' needs the env clock")
        frame = float(spec["frame"])
        floor = float(spec.get("min_factor", 0.1)) if spec["name"] == LINEAR_TO_MIN else 0.0
        return lr_sched.LambdaLR(optim, lambda _: max(floor, 1.0 - (1.0 - floor) * clock.frame / frame))
    return SCHEDULERS[spec["name"]](optim, **{k: v for k, v in spec.items() if k != "name"})


def get_loss_fn(loss_spec: dict[str, Any]) -> nn.Module:
    """The torch.nn loss of loss_spec, e.g. {"name": "SmoothL1Loss"} (Huber, used by DQN)."""
    spec = check_loss_spec(loss_spec)
    return LOSSES[spec["name"]](**{k: v for k, v in spec.items() if k != "name"})


# --- training helpers ---


def clip_grad_norm(params: Iterable[torch.Tensor], max_norm: float | None) -> float:
    """Total 2-norm of the gradients before clipping; above max_norm they are scaled down to it.

    torch's clip_grad_norm_ always rescales, by 1 when under the limit. Reading the norm first
    (free on CPU; on a GPU the one sync the NaN check needs anyway) skips that pass over the
    gradients, and the check reads the same float: 45 of the 880 µs of a DQN update on CartPole.
    """
    grads = [p.grad for p in params if p.grad is not None]
    if not grads:
        return 0.0
    norm = torch.linalg.vector_norm(torch.stack(torch._foreach_norm(grads)))
    if max_norm is not None:
        coef = max_norm / (norm + 1e-6)
        if coef < 1.0:  # False for a NaN norm: the caller stops on it
            torch._foreach_mul_(grads, coef)
    return float(norm)


def push_grads(src: nn.Module, dst: nn.Module) -> None:
    """Hand src's gradients to dst's parameters (Hogwild: a worker's grads to the global net)."""
    for s, d in zip(src.parameters(), dst.parameters()):
        d.grad = s.grad


def _params(m: nn.Module) -> list[torch.Tensor]:
    """The parameters in registration order (a Net lists them once)."""
    params = getattr(m, "param_list", None)
    return list(m.parameters()) if params is None else params


def _weights(m: nn.Module) -> list[torch.Tensor]:
    return [*_params(m), *m.buffers()]


@torch.no_grad()
def copy(src: nn.Module, dst: nn.Module) -> None:
    """dst <- src: parameters and buffers (hard target-net update), across devices too.

    One foreach copy: load_state_dict builds and checks two dicts, 8x the time on small nets.
    """
    src_w, dst_w = _weights(src), _weights(dst)
    if len(src_w) != len(dst_w) or any(s.shape != d.shape for s, d in zip(src_w, dst_w)):
        raise LabError(f"cannot copy {type(src).__name__} into {type(dst).__name__}: their weights differ in shape")
    torch._foreach_copy_(dst_w, src_w)


@torch.no_grad()
def polyak_update(src: nn.Module, dst: nn.Module, coef: float) -> None:
    """Soft target update dst <- coef * src + (1 - coef) * dst over parameters.

    `coef` weights the SOURCE (online) net, as in the original lab, where
    net_util.polyak_update(net, target_net, net.polyak_coef) computes
    target <- polyak_coef * net + (1 - polyak_coef) * target: SAC's tau = 0.005 moves the
    target slowly; coef 1 is a hard copy, 0 leaves the target unchanged.
    """
    torch._foreach_lerp_(_params(dst), _params(src), coef)


# --- checkpoints ---


def save(obj: Any, path: str) -> None:
    """torch.save obj.state_dict() (net, optimiser or scheduler) atomically: temp file, rename."""
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    tmp = f"{path}.tmp{os.getpid()}"
    torch.save(obj.state_dict(), tmp)
    os.replace(tmp, path)


def load(obj: Any, path: str) -> None:
    """Load what save wrote into obj; weights_only=True so a checkpoint cannot run code."""
    obj.load_state_dict(torch.load(path, map_location="cpu", weights_only=True))


def linear_head(d_in: int, d_out: int, activation: str | None) -> nn.Module:
    """A Linear output layer, followed by its activation unless that is None or 'none'."""
    linear = nn.Linear(d_in, d_out)
    if activation is None or activation.lower() == "none":
        return linear
    return nn.Sequential(linear, get_activation(activation))


def fc_layers(dims: list[int], activation: str) -> list[nn.Module]:
    """Linear + activation for each consecutive pair of dims."""
    return [m for d_in, d_out in zip(dims[:-1], dims[1:]) for m in (nn.Linear(d_in, d_out), get_activation(activation))]


def flat_dim(in_dim: int | tuple[int, ...]) -> int:
    """Number of input features of an int dim or a shape tuple."""
    return math.prod(in_dim) if isinstance(in_dim, (tuple, list, torch.Size)) else int(in_dim)
