"""Small fake component registries, so spec tests do not depend on the agent packages' progress."""

from __future__ import annotations

import importlib

import pytest
from pydantic import ConfigDict

from slm_lab.spec.base import ScheduleSpec, SpecModel


class FakeAlgorithmSpec(SpecModel):
    name: str
    gamma: float = 0.99
    action_pdtype: str = "default"
    action_policy: str = "default"
    explore_var_spec: ScheduleSpec | None = None
    entropy_coef_spec: ScheduleSpec | None = None
    center_return: bool = False
    training_frequency: int = 1


class FakeMemorySpec(SpecModel):
    name: str


class FakeNetSpec(SpecModel):
    type: str
    hid_layers: list[int] = []
    hid_layers_activation: str = "relu"
    clip_grad_val: float | None = None
    loss_spec: dict = {}
    optim_spec: dict = {}
    lr_scheduler_spec: dict | None = None
    gpu: bool | str = False


def _cls(name: str, spec: type[SpecModel], net_names: tuple[str, ...] = ()) -> type:
    return type(name, (), {"Spec": spec, "net_names": net_names})


FAKE_REGISTRIES = {
    "slm_lab.agent.algorithm": ("ALGORITHMS", {"Random": _cls("Random", FakeAlgorithmSpec),
                                               "Reinforce": _cls("Reinforce", FakeAlgorithmSpec, ("net",))},
                                "PLANNED_ALGORITHMS", {"DQN", "PPO"}),
    "slm_lab.agent.memory": ("MEMORIES", {"OnPolicyReplay": _cls("OnPolicyReplay", FakeMemorySpec)},
                             "PLANNED_MEMORIES", {"Replay"}),
    "slm_lab.agent.net": ("NETS", {"MLPNet": _cls("MLPNet", FakeNetSpec)}, "PLANNED_NETS", {"ConvNet"}),
}


class PermissiveSpec(SpecModel):
    """Accepts any keys: stands in for a component class whose real Spec is not written yet."""

    model_config = ConfigDict(extra="allow")


# the original lab's class names, for a registry that does not exist yet
ORIGINAL_NAMES = {
    "NETS": ("MLPNet", "HydraMLPNet", "ConvNet", "DuelingConvNet", "DuelingMLPNet", "RecurrentNet",
             "TorchArcNet"),
}


@pytest.fixture
def permissive_registries(monkeypatch: pytest.MonkeyPatch) -> None:
    """Where a component package has no registry yet, one of permissive specs under the original names."""
    for module_name, (reg, _, planned_name, _) in FAKE_REGISTRIES.items():
        module = importlib.import_module(module_name)
        if not hasattr(module, reg):
            classes = {name: _cls(name, PermissiveSpec) for name in ORIGINAL_NAMES[reg]}
            monkeypatch.setattr(module, reg, classes, raising=False)
            monkeypatch.setattr(module, planned_name, set(), raising=False)


@pytest.fixture
def fake_registries(monkeypatch: pytest.MonkeyPatch) -> None:
    """Replace ALGORITHMS/MEMORIES/NETS and their PLANNED_* sets by small fakes."""
    for module_name, (reg, classes, planned_name, planned) in FAKE_REGISTRIES.items():
        module = importlib.import_module(module_name)
        monkeypatch.setattr(module, reg, classes, raising=False)
        monkeypatch.setattr(module, planned_name, planned, raising=False)
