"""A session's resume checkpoint: one atomic file with everything `train@` needs.

The per-net `_model.pt` / `_optim.pt` files are for users and `enjoy@`; this file also holds
the lr schedulers, decay schedules, clock, env statistics, RNG states and (opt-in) the
replay memory, so a killed run resumes from one consistent moment.
"""

from __future__ import annotations

import random
from pathlib import Path

import numpy as np
import torch

from slm_lab.lib import util
from slm_lab.lib.error import LabError

MAX_MEMORY_BYTES = 2 * 1024**3  # a bigger replay memory is not checkpointed (it says so)


def rng_state() -> dict:
    """torch, numpy and python RNG states as tensors and plain numbers (weights_only-safe)."""
    kind, keys, pos, has_gauss, gauss = np.random.get_state()
    version, internal, gauss_next = random.getstate()
    return {"torch": torch.get_rng_state(), "numpy": [kind, torch.from_numpy(keys.astype(np.int64)),
                                                      pos, has_gauss, gauss],
            "python": [version, list(internal), gauss_next]}


def set_rng_state(state: dict) -> None:
    torch.set_rng_state(state["torch"])
    kind, keys, pos, has_gauss, gauss = state["numpy"]
    np.random.set_state((kind, keys.numpy().astype(np.uint32), pos, has_gauss, gauss))
    version, internal, gauss_next = state["python"]
    random.setstate((version, tuple(internal), gauss_next))


def save(path: Path, session_state: dict, agent, env, with_memory: bool) -> None:
    state = {"session": session_state, "algorithm": agent.algorithm.state_dict(),
             "env": env.state_dict(), "rng": rng_state(), "memory": None}
    if with_memory:
        state["memory"] = _memory_state(agent.memory)
    util.atomic_torch_save(state, path)


def load(path: Path, mmap: bool = False) -> dict:
    """Read a checkpoint written by `save`; a missing or corrupt file is a LabError. `mmap` maps the
    tensors instead of reading them, for a look at the session state of a large checkpoint."""
    if not path.exists():
        raise LabError(f"no checkpoint to resume from: {path} does not exist")
    try:
        return torch.load(path, weights_only=True, mmap=mmap)
    except Exception as err:  # noqa: BLE001 - any unreadable file means the same to the user
        raise LabError(f"checkpoint {path} is corrupt or unreadable ({err.__class__.__name__}: {err})") from err


def restore(state: dict, agent, env) -> dict:
    """Put a loaded checkpoint back into the agent and env; returns the session's own state."""
    agent.algorithm.load_state_dict(state["algorithm"])
    env.load_state_dict(state["env"])
    if state["memory"] is not None:
        agent.memory.load_state_dict(state["memory"])
    set_rng_state(state["rng"])
    return state["session"]


def _memory_state(memory) -> dict | None:
    if not hasattr(memory, "state_dict"):
        return None  # on-policy memories restart their batch
    size = getattr(memory, "nbytes", 0)
    if size > MAX_MEMORY_BYTES:
        from slm_lab.lib import logger

        logger.get_logger(__name__).warning(
            f"replay memory of {size / 1024**3:.1f} GiB is over {MAX_MEMORY_BYTES / 1024**3:.0f} GiB: "
            "not checkpointed; a resumed run refills it")
        return None
    return memory.state_dict()
