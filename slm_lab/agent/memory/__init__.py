"""Memories, by the class name a spec's `memory.name` gives."""

from slm_lab.agent.memory.base import Memory, MemorySpec
from slm_lab.agent.memory.cross_entropy import OnPolicyCrossEntropy
from slm_lab.agent.memory.onpolicy import OnPolicyBatchReplay, OnPolicyReplay
from slm_lab.agent.memory.prioritized import PrioritizedReplay
from slm_lab.agent.memory.replay import Replay

MEMORIES: dict[str, type[Memory]] = {
    cls.__name__: cls for cls in (OnPolicyReplay, OnPolicyBatchReplay, OnPolicyCrossEntropy)}
MEMORIES.update({cls.__name__: cls for cls in (Replay, PrioritizedReplay)})
# the original lab's memories that later issues bring
PLANNED_MEMORIES = {"SILReplay", "SILPrioritizedReplay", "ImageReplay", "OnPolicyImageReplay"}

__all__ = ["MEMORIES", "PLANNED_MEMORIES", "Memory", "MemorySpec", "OnPolicyReplay", "OnPolicyBatchReplay",
           "OnPolicyCrossEntropy"]
