"""Memory base: the abstract interface, MemorySpec's keys, and the contract every registered memory keeps."""

import numpy as np
import pytest
import torch
from pydantic import ValidationError

from slm_lab.agent.memory import MEMORIES, Memory, MemorySpec

from test.agent.memory.test_replay import fake_env

BATCH_KEYS = {"states", "actions", "rewards", "next_states", "terminateds", "truncateds", "dones"}


class ListMemory(Memory):
    """The least a memory defines: a list of transitions that counts vector steps."""

    unit = "step"

    def __init__(self, memory_spec, env):
        super().__init__(memory_spec, env)
        self.items = []

    def update(self, state, action, reward, next_state, terminated, truncated) -> None:
        self.items.append(reward)

    def sample(self) -> dict[str, torch.Tensor]:
        batch, self.items = {"rewards": torch.as_tensor(np.stack(self.items))}, []
        return batch

    @property
    def count(self) -> int:
        return len(self.items)


def test_memory_is_abstract():
    with pytest.raises(TypeError, match="abstract"):
        Memory(MemorySpec(name="Memory"), fake_env())

    class NoCount(Memory):
        def update(self, *args):
            pass

        def sample(self):
            return {}

    with pytest.raises(TypeError, match="count"):
        NoCount(MemorySpec(name="NoCount"), fake_env())


def test_a_memory_keeps_its_spec_and_env():
    spec, env = MemorySpec(name="ListMemory"), fake_env()
    memory = ListMemory(spec, env)
    assert memory.memory_spec is spec and memory.env is env and ListMemory.Spec is MemorySpec
    assert memory.num_envs == env.num_envs
    memory.update(None, None, np.ones(1), None, None, None)
    memory.update(None, None, np.ones(1), None, None, None)
    assert memory.count == 2 and memory.sample()["rewards"].shape == (2, 1) and memory.count == 0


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
    assert issubclass(cls.Spec, MemorySpec) and isinstance(cls.count, property)
    assert cls.unit in ("episode", "step", "frame")


@pytest.mark.parametrize("name", sorted(MEMORIES))
def test_registered_memory_stores_batches_and_samples_tensors(name):
    """Two vector steps of two envs, every episode ending: each memory counts them and samples them."""
    cls = MEMORIES[name]
    spec = cls.Spec.model_validate({"name": name, "batch_size": 2, "max_size": 16})
    memory = cls(spec, fake_env(num_envs=2))
    assert memory.count == 0
    done, not_done = np.ones(2, bool), np.zeros(2, bool)
    for t in range(2):
        state = np.full((2, 2), t, np.float32)
        memory.update(state, np.array([0, 1]), np.full(2, 3.0, np.float32), state + 1, done, not_done)
    assert memory.count == {"episode": 4, "step": 2, "frame": 4}[cls.unit]
    batch = memory.sample()
    assert BATCH_KEYS <= set(batch) and all(isinstance(v, torch.Tensor) for v in batch.values())
    assert (batch["rewards"] == 3.0).all() and batch["dones"].all()
    assert batch["states"].shape[-1] == 2 and batch["states"].shape[:-1] == batch["rewards"].shape
