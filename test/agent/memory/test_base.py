"""Memory base: the abstract interface, MemorySpec's keys, and the contract every registered memory keeps."""

from types import SimpleNamespace

import numpy as np
import pytest
import torch
from pydantic import ValidationError

from slm_lab.agent.memory import MEMORIES, Memory, MemorySpec

from test.agent.memory.test_replay import fake_env

BATCH_KEYS = {"states", "actions", "rewards", "next_states", "terminateds", "truncateds", "dones"}


class ListMemory(Memory):
    """The least a memory defines: a list of transitions, ready at two."""

    def __init__(self, memory_spec, algorithm_spec, env):
        super().__init__(memory_spec, algorithm_spec, env)
        self.items = []

    def update(self, state, action, reward, next_state, terminated, truncated) -> None:
        self.items.append(reward)

    def sample(self) -> dict[str, torch.Tensor]:
        batch, self.items = {"rewards": torch.as_tensor(np.stack(self.items))}, []
        return batch

    @property
    def ready(self) -> bool:
        return len(self.items) >= 2


def test_memory_is_abstract():
    with pytest.raises(TypeError, match="abstract"):
        Memory(MemorySpec(name="Memory"), None, fake_env())

    class NoReady(Memory):
        def update(self, *args):
            pass

        def sample(self):
            return {}

    with pytest.raises(TypeError, match="ready"):
        NoReady(MemorySpec(name="NoReady"), None, fake_env())


def test_a_memory_keeps_its_spec_and_env():
    spec, env = MemorySpec(name="ListMemory"), fake_env()
    memory = ListMemory(spec, SimpleNamespace(training_frequency=1), env)
    assert memory.memory_spec is spec and memory.env is env and ListMemory.Spec is MemorySpec
    memory.update(None, None, np.ones(1), None, None, None)
    assert not memory.ready
    memory.update(None, None, np.ones(1), None, None, None)
    assert memory.ready and memory.sample()["rewards"].shape == (2, 1) and not memory.ready


def test_memory_spec_needs_a_name_and_forbids_other_keys():
    with pytest.raises(ValidationError) as info:
        MemorySpec()
    assert [(e["type"], e["loc"]) for e in info.value.errors()] == [("missing", ("name",))]
    with pytest.raises(ValidationError) as info:
        MemorySpec(name="Replay", max_sizee=10)
    assert [(e["type"], e["loc"]) for e in info.value.errors()] == [("extra_forbidden", ("max_sizee",))]


@pytest.mark.parametrize("name", sorted(MEMORIES))
def test_registered_memory_implements_the_interface(name):
    cls = MEMORIES[name]
    assert cls.__name__ == name and issubclass(cls, Memory) and not cls.__abstractmethods__
    assert issubclass(cls.Spec, MemorySpec) and isinstance(cls.ready, property)


@pytest.mark.parametrize("name", sorted(MEMORIES))
def test_registered_memory_stores_batches_and_samples_tensors(name):
    """Two vector steps of two envs, every episode ending: each memory is ready and samples them."""
    cls = MEMORIES[name]
    spec = cls.Spec.model_validate({"name": name, "batch_size": 2, "max_size": 16})
    algorithm_spec = SimpleNamespace(training_frequency=2, training_start_step=0, gamma=0.99)
    memory = cls(spec, algorithm_spec, fake_env(num_envs=2))
    assert memory.ready is False
    done, not_done = np.ones(2, bool), np.zeros(2, bool)
    for t in range(2):
        state = np.full((2, 2), t, np.float32)
        memory.update(state, np.array([0, 1]), np.full(2, 3.0, np.float32), state + 1, done, not_done)
    assert memory.ready is True
    batch = memory.sample()
    assert BATCH_KEYS <= set(batch) and all(isinstance(v, torch.Tensor) for v in batch.values())
    assert (batch["rewards"] == 3.0).all() and batch["dones"].all()
    assert batch["states"].shape[-1] == 2 and batch["states"].shape[:-1] == batch["rewards"].shape
